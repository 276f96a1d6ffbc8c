"""``jcor calibrate``: calibrate a camera rig from a capture of a board or a wand.

Only argparse is imported at module level; numpy, OpenCV, pycolmap and recon's blob detector
are imported inside :func:`run`.
"""

from __future__ import annotations

import argparse

EXAMPLES = """\
examples:
  jcor calibrate capture/ --board charuco:7x5:40:30:DICT_5X5_100 -o rig.toml --report calib/
  jcor calibrate capture/ --board charuco:7x5:40:30 --origin board --up z -o rig.toml
  jcor calibrate wand_capture/ --wand linear3 --intrinsics rig.toml -o rig_wand.toml

CAPTURE holds one folder of frames (or one video <camera>.<ext>) per camera; frames are
matched by index. --wand takes a wand TOML file or a built-in name (linear3, tee5, lframe4).
"""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EXAMPLES
    parser.add_argument("capture", metavar="CAPTURE", help="capture folder")
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--board",
        metavar="SPEC",
        help="charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT] or chessboard:COLSxROWS:SQUARE_MM",
    )
    target.add_argument("--wand", metavar="WAND", help="wand TOML file or built-in wand name")
    parser.add_argument(
        "--intrinsics",
        metavar="RIG",
        help="rig file with known intrinsics (needed for a wand; optional for a board)",
    )
    parser.add_argument("-o", "--output", required=True, metavar="RIG", help="rig file to write")
    parser.add_argument("--report", metavar="DIR", help="write report.txt/json and coverage PNGs")
    parser.add_argument(
        "--origin",
        choices=["first-camera", "board", "wand"],
        default="first-camera",
        help="world frame: first camera, a board on the floor, or a static non-collinear wand",
    )
    parser.add_argument(
        "--origin-frame",
        type=int,
        metavar="N",
        help="frame (index) whose target pose defines the world (default: the most-seen one)",
    )
    parser.add_argument(
        "--origin-capture",
        metavar="DIR",
        help="a capture of a static L-frame (or T-wand) on the floor: its first frame sets the "
        "world frame (after the calibration, whatever the target)",
    )
    parser.add_argument(
        "--origin-target",
        metavar="WAND",
        default="lframe4",
        help="the static target's wand TOML or built-in name (default: lframe4)",
    )
    parser.add_argument("--up", choices=["y", "z"], default="z", help="world up axis")
    parser.add_argument(
        "--model",
        choices=["opencv", "rational", "fisheye"],
        default="opencv",
        help="distortion model for board intrinsics",
    )
    parser.add_argument("--fix-k3", action="store_true", help="hold k3 = 0 (board intrinsics)")
    parser.add_argument(
        "--refine-intrinsics",
        action="store_true",
        help="wand: refine focal length and distortion in the bundle adjustment",
    )
    parser.add_argument(
        "--loss", choices=["huber", "cauchy", "soft_l1", "trivial"], default="huber"
    )
    parser.add_argument(
        "--loss-scale", type=float, default=1.5, metavar="PX", help="robust loss scale, px"
    )
    parser.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th frame")
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar (e.g. in scripts)"
    )


def _camera_names(capture_root, intrinsics_rig) -> list[str]:
    from pathlib import Path

    from jcor.errors import InputFileError

    if intrinsics_rig is not None:
        return list(intrinsics_rig.names)
    from recon.frames import IMAGE_SUFFIXES, VIDEO_SUFFIXES

    root = Path(capture_root)
    if not root.is_dir():
        raise InputFileError(f"capture folder {root} does not exist or is not a folder")
    names = set()
    for p in root.iterdir():
        if p.is_dir() and any(q.suffix.lower() in IMAGE_SUFFIXES for q in p.iterdir()):
            names.add(p.name)
        elif p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES:
            names.add(p.stem)
    if not names:
        raise InputFileError(f"capture {root}: no camera folders of images or camera videos found")
    return sorted(names)


def read_detections(capture, detect, every: int = 1, progress: bool = True):
    """Run ``detect(camera_index, image) -> array`` on every used frame of a capture.

    Parameters
    ----------
    capture : recon.frames.Capture
    detect : callable (int, image) -> array
        E.g. ``lambda c, img: board.detect(img)`` or ``detect_blobs(img).centroids``.
    every : int
        Use every N-th frame.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    detections : list (C) of list (F') of array or None
        None for frames that could not be read.
    sizes : list (C) of (int, int)
        Image (width, height) per camera.
    skipped : list of recon.frames.SkippedFrame

    Raises
    ------
    InputFileError
        When the frames of one camera differ in size (naming the camera and the frame), or a
        camera has no readable frame.
    """
    import logging

    from tqdm import tqdm

    from jcor.errors import InputFileError

    log = logging.getLogger("calib.cli")
    frames = list(range(0, capture.n_frames, max(1, every)))
    out: list[list] = []
    sizes: list[tuple[int, int]] = []
    skipped = []
    total = len(frames) * len(capture.streams)
    with tqdm(total=total, disable=not progress, unit="frame", desc="detecting") as bar:
        for c, stream in enumerate(capture.streams):
            per = []
            size = None
            first_frame = None
            wanted = set(frames)
            for k, image, skip in stream.iter_frames(0, capture.n_frames):
                if k not in wanted:
                    continue
                bar.update(1)
                if skip is not None:
                    skipped.append(skip)
                    per.append(None)
                    continue
                wh = (int(image.shape[1]), int(image.shape[0]))
                if size is None:
                    size, first_frame = wh, k
                elif wh != size:
                    raise InputFileError(
                        f"camera {stream.name}: frame {k} is {wh[0]}x{wh[1]} px but frame "
                        f"{first_frame} is {size[0]}x{size[1]}; one camera's frames must all "
                        "have one size"
                    )
                per.append(detect(c, image))
            if size is None:
                raise InputFileError(f"camera {stream.name}: no readable frame")
            out.append(per)
            sizes.append(size)
    if skipped:
        log.warning("skipped %d unreadable frame(s); the first: %s", len(skipped), skipped[0])
    return out, sizes, skipped


_read_detections = read_detections  # the name synth_render.validate imports


def board_observations(capture, board, every: int = 1, progress: bool = True):
    """Board corners per camera and frame: ``(C, F, N, 2)`` pixels (NaN unseen), and sizes."""
    import numpy as np

    dets, sizes, _ = read_detections(capture, lambda c, img: board.detect(img), every, progress)
    nan = np.full((board.n_corners, 2), np.nan)
    return np.array([[nan if d is None else d for d in per] for per in dets]), sizes


def wand_observations(capture, wand, cameras, every: int = 1, progress: bool = True):
    """Wand markers per camera and frame, ``(C, F, M, 2)`` in wand order, and image sizes.

    Blobs come from recon's detector (imported here: calib itself never imports recon); the
    image sizes must match ``cameras``' intrinsics.
    """
    import numpy as np

    from calib.wand import label_wand_points
    from jcor.errors import JcorError

    try:
        from recon.detect import detect_blobs
    except ImportError as exc:
        raise JcorError(
            f"wand detection needs recon.detect.detect_blobs, which this build lacks ({exc})"
        ) from None
    dets, sizes, _ = read_detections(
        capture, lambda c, img: detect_blobs(img).centroids, every, progress
    )
    for c, cam in enumerate(cameras):
        if tuple(cam.size) != tuple(sizes[c]):
            raise JcorError(
                f"camera {cam.name}: frames are {sizes[c][0]}x{sizes[c][1]} px but the "
                f"intrinsics are for {cam.size[0]}x{cam.size[1]}"
            )
    blobs = [[np.zeros((0, 2)) if d is None else d for d in per] for per in dets]
    return label_wand_points(blobs, wand, cameras), sizes


def run(args: argparse.Namespace) -> int:
    import logging

    from calib.board import Board
    from calib.bundle import BundleOptions
    from calib.calibrate import CalibrationOptions, calibrate_board, calibrate_wand
    from calib.quality import write_report
    from calib.rigfile import read_rig, write_rig
    from jcor.errors import JcorError

    log = logging.getLogger("calib.cli")
    progress = not args.no_progress
    intrinsics = read_rig(args.intrinsics) if args.intrinsics else None
    names = _camera_names(args.capture, intrinsics)
    try:
        from recon.frames import open_capture
    except ImportError as exc:
        raise JcorError(f"reading a capture needs recon.frames ({exc})") from None
    capture = open_capture(args.capture, names)
    log.info("capture %s: cameras %s, %d frames", args.capture, ", ".join(names), capture.n_frames)
    every = max(1, int(args.every))
    origin_frame = args.origin_frame
    if origin_frame is not None:
        if origin_frame % every:
            raise JcorError(
                f"--origin-frame {origin_frame} is not among the frames used with --every {every}"
            )
        origin_frame //= every
    opts_common = dict(origin=args.origin, origin_frame=origin_frame, up=args.up, model=args.model)
    if args.board:
        try:
            board = Board.parse(args.board)
        except ValueError as exc:
            raise JcorError(f"--board: {exc}") from None
        obs, sizes = board_observations(capture, board, every, progress)
        options = CalibrationOptions(
            fix_k3=args.fix_k3,
            bundle=BundleOptions(loss=args.loss, loss_scale_px=args.loss_scale),
            **opts_common,
        )
        result = calibrate_board(board, obs, sizes, names, intrinsics=intrinsics, options=options)
    else:
        if intrinsics is None:
            raise JcorError(
                "a wand calibration needs intrinsics: --intrinsics RIG.toml (from a board "
                "calibration or a saved rig)"
            )
        wand = _load_wand(args.wand)
        obs, sizes = wand_observations(capture, wand, intrinsics.cameras, every, progress)
        refine = args.refine_intrinsics
        options = CalibrationOptions(
            bundle=BundleOptions(
                refine_focal=refine,
                refine_principal_point=False,
                refine_distortion=refine,
                loss=args.loss,
                loss_scale_px=args.loss_scale,
            ),
            **opts_common,
        )
        result = calibrate_wand(wand, obs, intrinsics, options=options)
    rig = result.rig
    if args.origin_capture:
        rig = _static_origin(args, rig)
    write_rig(args.output, rig)
    log.info("wrote %s", args.output)
    if args.report:
        write_report(args.report, result.report, obs, sizes)
        log.info("wrote the report to %s", args.report)
    print(result.report.to_text())
    return 0


def _load_wand(spec: str):
    from pathlib import Path

    from calib.wand import builtin_wand_path, read_wand

    p = Path(spec)
    return read_wand(p if p.suffix == ".toml" else builtin_wand_path(spec))


def _static_origin(args: argparse.Namespace, rig):
    """Move ``rig`` into the frame of the static target in ``--origin-capture``'s first frame."""
    import logging

    import numpy as np

    from calib.rig import WorldFrame
    from calib.wand import identify_wand
    from calib.world import locate_static_target, reframe
    from jcor.errors import JcorError

    if args.origin not in ("first-camera", "wand"):
        raise JcorError(f"--origin-capture sets the world itself; drop --origin {args.origin}")
    target = _load_wand(args.origin_target)
    try:
        from recon.detect import detect_blobs
        from recon.frames import open_capture
    except ImportError as exc:
        raise JcorError(f"--origin-capture needs recon's blob detector ({exc})") from None
    capture = open_capture(args.origin_capture, list(rig.names))
    dets, _, _ = read_detections(
        capture, lambda c, img: detect_blobs(img).centroids, max(1, capture.n_frames), False
    )
    px = np.stack(
        [
            identify_wand(np.zeros((0, 2)) if per[0] is None else per[0], target, cam)
            for per, cam in zip(dets, rig.cameras, strict=True)
        ]
    )
    seen = [cam.name for cam, p in zip(rig.cameras, px, strict=True) if np.isfinite(p).all()]
    logging.getLogger("calib.cli").info(
        "static target %s identified by %s", target.name, ", ".join(seen) or "no camera"
    )
    world_from_target = locate_static_target(rig.cameras, target, px)
    return reframe(rig, world_from_target, WorldFrame.WAND, args.up)
