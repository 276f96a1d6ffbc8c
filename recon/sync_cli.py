"""``jcor sync CAPTURE --rig rig.toml``: measure the cameras' time offsets from moving markers.

The capture's marker blobs (any moving markers: a wand capture or a trial) are detected
(:func:`recon.capture_detect.detect_capture`), linked into 2D tracks per camera
(:func:`recon.timing.blob_tracks`), and :func:`calib.sync.estimate_offsets` measures each
camera's offset relative to the first, with its uncertainty. The offsets (s), their
uncertainties and the frame rate are written into the rig file (``-o`` writes them to another
file instead; every other value of the rig is written back as read), the residual curves to a
PNG figure beside it, and a table is printed. Offsets already in the rig are replaced.
Heavy imports happen inside :func:`run`.
"""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    from calib.sync import SyncOptions
    from jcor.options import add_option
    from recon.cli import add_detection_arguments, add_timestamps_argument
    from recon.options import ReconOptions

    parser.add_argument(
        "capture",
        metavar="CAPTURE",
        help="capture folder of moving markers (a wand capture or a trial): one image folder "
        "or video per camera",
    )
    parser.add_argument(
        "--rig", required=True, help="calibrated rig file; the offsets are written into it"
    )
    parser.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="RIG",
        help="write the rig with its offsets here instead (.toml; required when the rig is not "
        "TOML)",
    )
    parser.add_argument(
        "--figure",
        default=None,
        metavar="PNG",
        help="the residual-against-offset curves (default: <rig stem>.sync.png beside the rig "
        "written)",
    )
    add_timestamps_argument(parser)
    add_option(
        parser,
        "--rate",
        ReconOptions,
        "rate_hz",
        type=float,
        metavar="HZ",
        help="frame rate in Hz (default: the rig's, the video's, or 120 for images)",
    )
    add_option(
        parser,
        "--max-offset",
        SyncOptions,
        "max_offset_frames",
        type=float,
        metavar="FRAMES",
        help="search offsets of up to this many frames either way",
    )
    add_option(
        parser,
        "--blob-step",
        ReconOptions,
        "blob_step_px",
        type=float,
        metavar="PX",
        help="largest move of a blob between consecutive frames, px (links blobs into tracks)",
    )
    add_detection_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from calib.rigfile import read_rig, write_rig
    from calib.sync import SyncOptions, estimate_offsets, plot_sync_curves
    from jcor.errors import JcorError
    from jcor.outputs import OutputSet
    from recon.capture_detect import detect_capture
    from recon.detect import DetectOptions
    from recon.frames import open_capture
    from recon.observations import camera_names
    from recon.options import ReconOptions
    from recon.timing import blob_tracks, capture_times, frame_rate_hz, time_base

    rig_path = Path(args.rig)
    out = Path(args.output) if args.output is not None else rig_path
    if out.suffix.lower() != ".toml":
        raise JcorError(
            f"{out}: the rig with its time offsets is written as TOML; give -o RIG.toml"
            + ("" if args.output is not None else " (the rig given is not a TOML file)")
        )
    figure = Path(args.figure) if args.figure else out.with_name(out.stem + ".sync.png")
    inputs = [args.capture, args.timestamps] + ([args.rig] if out != rig_path else [])
    outputs = OutputSet("jcor sync", inputs=inputs)
    outputs.file("-o", out, suffixes=(".toml",))
    outputs.file("--figure", figure, suffixes=(".png",))
    outputs.check()
    names = camera_names(args.capture)
    rig = read_rig(rig_path)
    used = [n for n in rig.names if n in names]
    missing = [n for n in rig.names if n not in names]
    if len(used) < 2:
        raise JcorError(
            f"capture {args.capture}: holds {len(used)} of the rig's cameras ({', '.join(used)}"
            f"{'; ' if used else ''}the rig has {', '.join(rig.names)}); time offsets need two"
        )
    if missing:
        raise JcorError(
            f"capture {args.capture}: no footage of camera(s) {', '.join(missing)} of the rig; "
            "the offsets of every camera are measured together (film them all)"
        )
    cap = open_capture(args.capture, rig.names, timestamps=args.timestamps)
    rate = args.rate_hz or rig.metadata.frame_rate_hz or frame_rate_hz(cap) or 120.0
    opt = ReconOptions(
        detect=DetectOptions(threshold=args.threshold, fit=args.fit),
        workers=args.workers,
        progress=not args.no_progress,
        blob_step_px=args.blob_step_px,
    )
    blobs, _ = detect_capture(cap, rig, opt)
    tracks = blob_tracks(blobs, max_step_px=opt.blob_step_px)
    base = capture_times(cap, rate)  # the cameras' own account, without the rig's offsets
    result = estimate_offsets(
        [rig.camera(n) for n in cap.names],
        tracks,
        list(base),
        rate,
        SyncOptions(max_offset_frames=args.max_offset_frames),
    )
    with outputs:
        write_rig(out, result.applied_to(rig, time_base(cap)))
        plot_sync_curves(result, figure)
    print(result.format())
    print(f"wrote {out} (time offsets) and {figure} (residual curves)")
    return 0
