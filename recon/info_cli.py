"""``jcor info FILE [--json] [--timestamps TABLE]``: what a trajectory, rig or capture holds.

Thin: :func:`recon.info.describe` decides what FILE is and describes it; this module prints
its text or its JSON. Nothing is written. NumPy and OpenCV are imported inside :func:`run`.
"""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "path",
        metavar="FILE",
        help="a trajectory (.c3d, .trc, .csv, ...), a rig file (.toml, .yaml, .json, .xml) or "
        "a capture folder",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the same as JSON (NaN and unknown as null)"
    )
    parser.add_argument(
        "--keep-prefix",
        action="store_true",
        help="keep subject prefixes in a trajectory's marker names (Matt:C7)",
    )
    parser.add_argument(
        "--timestamps",
        metavar="FILE",
        default=None,
        help="a capture's frame times: a timestamps table for all cameras (caliscope's "
        "timestamps.csv: sync_index,cam_id,frame_index,frame_time); without it the capture "
        "folder's timestamps.csv or <camera>.csv files are used, else a video's container times",
    )


def run(args: argparse.Namespace) -> int:
    import os
    import sys

    from jcor.fileio import json_text
    from recon.info import describe

    info = describe(args.path, keep_prefix=args.keep_prefix, timestamps=args.timestamps)
    text = json_text(info.to_dict()) if args.json else info.format() + "\n"
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:  # `jcor info t.c3d | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
