"""jcor: from camera footage of reflective markers to finger joint centres of rotation.

This package is the base layer that every other jcor package may import. It holds only
what they all share and depends on nothing of theirs:

- :mod:`jcor.cli`: the ``jcor`` console command, a thin dispatcher to the subcommands;
- :mod:`jcor.shapes`: the one array-shape checker;
- :mod:`jcor.fileio`: atomic, verified writes (temporary file, then rename), the one TOML
  reader (:func:`~jcor.fileio.read_toml`) and the one strict JSON writer
  (:func:`~jcor.fileio.write_json`);
- :mod:`jcor.outputs`: a run's outputs as one set: checked against its inputs before the work,
  staged, and renamed together at the end (:class:`~jcor.outputs.OutputSet`);
- :mod:`jcor.names`: the one check for names from input files that become file names;
- :mod:`jcor.options`: command-line arguments derived from the options dataclasses, with the
  value ranges the dataclasses declare;
- :mod:`jcor.errors`: :class:`JcorError`, the error a user sees as a message, not a traceback.

Shape glossary (used in every docstring of the project)::

    (N, 3)     points in mm, OpenCV camera axes or the world frame
    (N, 2)     pixels or normalised image coordinates
    (C, N, 2)  per-camera observations, NaN where a camera does not see a point
    (T, M, 3)  marker tracks: T frames, M markers, mm, NaN in gaps
"""

__version__ = "0.1.0"
