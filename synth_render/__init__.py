"""Synthetic captures with known truth, and the validation of the whole chain against it.

A scene file describes a rig, a hand and its motion; jcor renders what the cameras would see
(pyrender, headless on EGL) and writes the truth beside the images, so that calibration,
reconstruction and the joint-centre estimate can each be compared with the answer.

Data flow::

    scene TOML  ──scene──►  Scene (rig, hand, motion, sensor, capture settings)
        ──rig_generator──►  true Rig: C cameras on a ring around the volume
        ──finger, hand, motion, trial──►  (T, 3) joint angles, (T, M, 3) mm marker tracks,
                                          (T, 4, 3) mm joint centres, (T, 4, 4) body poses
        ──targets──►  (T, 4, 4) poses of the ChArUco board and the wand
        ──shutter──►  (C, T, S) instants each camera's frames show (time offsets, exposure)
        ──render (distortion, glcamera)──►  (H, W) float images in [0, 1] per camera
        ──sensor──►  (H, W) uint8 images (exposure, blur, noise)
        ──capture──►  capture folder on disk, with rig.toml, wand.toml and the truth
        ──validate (calib, recon, estimate, truth_compare)──►  errors per stage
        ──validation_report──►  report.md, validation.json, figures

Modules, in that order:

- :mod:`synth_render.scene`: the scene file, as TOML with defaults;
- :mod:`synth_render.rig_generator`: a synthetic camera rig on a ring;
- :mod:`synth_render.finger`: planar finger kinematics with known joint centres;
- :mod:`synth_render.hand`: that finger placed in a 3D hand with its hand markers;
- :mod:`synth_render.motion`: flexion-extension trials and a rigid hand motion;
- :mod:`synth_render.trial`: a hand trial with its truth and the bodies the renderer draws;
- :mod:`synth_render.targets`: the calibration targets (board, wand, static frame);
- :mod:`synth_render.visibility`: which camera sees which marker (the expected gaps);
- :mod:`synth_render.shutter`: when each camera exposes (per-camera time offsets, exposure);
- :mod:`synth_render.render`: offscreen rendering of bodies seen by a rig, with
  :mod:`synth_render.distortion` (lens distortion by remapping) and
  :mod:`synth_render.glcamera` (OpenCV to OpenGL camera axes);
- :mod:`synth_render.sensor`: exposure, optical blur, noise and 8-bit quantisation;
- :mod:`synth_render.capture`: a whole capture rendered to disk, with
  :mod:`synth_render.preview` (a contact sheet of the cameras);
- :mod:`synth_render.fixtures`: synthetic truth without rendering (rigs, 2D observations,
  disc images, hand and trial tracks), for tests and benchmarks;
- :mod:`synth_render.truth_compare`: each stage of the chain against the truth;
- :mod:`synth_render.validate`: render → calibrate → reconstruct → estimate, against truth;
- :mod:`synth_render.validation_report`: the validation written up;
- :mod:`synth_render.cli`, :mod:`synth_render.validate_cli`, :mod:`synth_render.demo_cli`:
  ``jcor render``, ``jcor validate`` and ``jcor demo``.

Shapes used throughout (``C`` cameras, ``T`` frames, ``M`` markers): ``(T, M, 3)`` marker
tracks in mm (world frame, or the wrist frame {w} where named); ``(T, 3)`` joint angles in
degrees (DIP, PIP, MCP); ``(T, 4, 3)`` joint centres TIP, DIP, PIP, MCP in mm; ``(T, 4, 4)``
poses ``world_from_body`` (``(C, T, 4, 4)`` per camera, ``(C, T, S, 4, 4)`` per exposure
sample); ``(C, T, S)`` instants in fractional frames; ``(H, W)`` images; ``(T, C, M)``
visibility.
"""
