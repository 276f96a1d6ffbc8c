"""Rig calibration: the camera model, the rig and its file format, targets, and calibration.

Shapes used throughout (``C`` cameras, ``F`` frames, ``N`` target points, ``M`` wand markers):

- ``(N, 3)`` target points in the target's own frame, mm;
- ``(C, F, N, 2)`` observations: pixels per camera, frame and point, NaN where unseen
  (OpenCV pixel convention: origin at the centre of the top-left pixel);
- ``(F, 4, 4)`` target poses ``world_from_target`` / ``ref_from_target``.

Modules: ``camera`` (Camera, DistortionModel), ``transform`` (RigidTransform,
fit_similarity, look_at), ``rig`` (Rig, RigMetadata), ``rigfile`` (read_rig, write_rig),
``board`` (Board), ``wand`` (Wand, read_wand, label_wand_points), ``triangulate`` (the
project's one triangulation: ViewGeometry, triangulate, triangulate_pixels), ``intrinsics``,
``extrinsics``, ``bundle`` (pycolmap bundle adjustment), ``world``, ``quality``,
``calibrate`` (calibrate_board, calibrate_wand), ``compare`` (align_rigs,
calibration_errors: one calibration against a reference rig) and ``cli`` (``jcor calibrate``).

This package imports nothing at import time beyond the standard library; every module imports
numpy, and OpenCV and pycolmap are imported inside the functions that need them.
"""
