"""The full reconstruction chain: frame-sets per second of ``recon.pipeline.reconstruct`` on a
synthetic four-camera capture, against real time (120 Hz, four cameras).

The capture: the paper's 7-marker right hand flexing and drifting ~1 m from four 1280×1024
cameras (with lens distortion), drawn as anti-aliased discs by ``synth_render.fixtures``
(exact area coverage, no renderer), 8-bit. Three cases: the
frames in memory (``Capture.from_arrays``) with 2 workers and with 1, and the same frames as
PNG files in a temporary capture folder (decoding included). Each run is the whole of
``reconstruct``: detection, undistortion, matching and triangulation, tracking, labelling and
gap filling. The detection stage alone is timed as well (``detect_capture``), to show where
the time goes. The 3D error is against the true marker centres.

    python -m benchmarks.bench_chain [--frames 240] [--repeats 3]

Target: faster than real time (120 frame-sets/s) on 2 cores with frames in memory;
3D RMS error ≤ 0.05 mm.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import timed

TITLE = "Full reconstruction chain against real time"
REAL_TIME_HZ = 120.0
TARGET_RMS_MM = 0.05
SIZE = (1280, 1024)
F_PX = 1800.0


def make_capture(n_frames: int):
    """(rig, marker set, (T, M, 3) truth mm, camera -> list of uint8 images)."""
    from recon.markerset import default_markerset
    from synth_render.fixtures.hands import hand_motion
    from synth_render.fixtures.images import disc_frames
    from synth_render.fixtures.rigs import four_camera_rig

    rig = four_camera_rig(size=SIZE, f_px=F_PX)
    ms = default_markerset()
    X = hand_motion(ms, n_frames)
    return rig, ms, X, disc_frames(rig, X, ms.diameters_mm)


def _reconstruct(capture, rig, ms, workers: int):
    from recon.pipeline import ReconOptions, reconstruct

    return reconstruct(capture, rig, ms, ReconOptions(progress=False, workers=workers))


def _detect(capture, rig, workers: int):
    from recon.capture_detect import detect_capture
    from recon.frames import Capture, open_capture
    from recon.options import ReconOptions

    if not isinstance(capture, Capture):
        capture = open_capture(capture, rig.names)
    return detect_capture(capture, rig, ReconOptions(progress=False, workers=workers))


def run(n_frames: int, repeats: int) -> dict:
    import cv2

    from recon.frames import Capture
    from synth_render.fixtures.images import write_capture

    rig, ms, X, frames = make_capture(n_frames)
    out = {"frames": n_frames, "cameras": len(rig.cameras), "repeats": repeats, "cases": {}}

    def add(name, capture, workers):
        cv2.setNumThreads(1)
        t, res = timed(_reconstruct, capture, rig, ms, workers, repeats=repeats, warmup=1)
        td, _ = timed(_detect, capture, rig, workers, repeats=repeats, warmup=0)
        err = np.linalg.norm(res.measured.positions - X, axis=-1)
        ok = np.isfinite(err)
        rate, spread = t.rate(n_frames)
        drate, _ = td.rate(n_frames)
        out["cases"][name] = {
            "workers": workers,
            "runs_s": list(t.runs_s),
            "detect_runs_s": list(td.runs_s),
            "frame_sets_per_s": rate,
            "frame_sets_per_s_spread": spread,
            "detect_frame_sets_per_s": drate,
            "real_time_ratio": rate / REAL_TIME_HZ,
            "rms_mm": float(np.sqrt(np.mean(err[ok] ** 2))),
            "max_mm": float(err[ok].max()),
            "measured_fraction": float(ok.mean()),
        }

    add("frames in memory, 2 workers", Capture.from_arrays(frames), 2)
    add("frames in memory, 1 worker", Capture.from_arrays(frames), 1)
    with tempfile.TemporaryDirectory(prefix="jcor-bench-") as tmp:
        folder = write_capture(Path(tmp) / "capture", frames)
        add("PNG folder (decoding included), 2 workers", folder, 2)
    return out


HEADER = [
    "case",
    "frame-sets/s",
    "× real time (120 Hz)",
    "detection alone, frame-sets/s",
    "3D RMS mm",
    "3D max mm",
    "measured %",
]


def table(raw: dict) -> str:
    rows = [
        [
            name,
            f"{m['frame_sets_per_s']:.1f} ± {m['frame_sets_per_s_spread']:.1f}",
            f"{m['real_time_ratio']:.2f}×",
            f"{m['detect_frame_sets_per_s']:.1f}",
            f"{m['rms_mm']:.4f}",
            f"{m['max_mm']:.4f}",
            f"{100 * m['measured_fraction']:.1f}",
        ]
        for name, m in raw["cases"].items()
    ]
    return markdown_table(HEADER, rows)


def targets(raw: dict) -> list[dict]:
    m = raw["cases"]["frames in memory, 2 workers"]
    return [
        {
            "target": "whole pipeline ≥ 120 frame-sets/s on 2 cores, frames in memory",
            "value": f"{m['frame_sets_per_s']:.1f} frame-sets/s",
            "met": m["frame_sets_per_s"] >= REAL_TIME_HZ,
            "ratio": m["real_time_ratio"],
        },
        {
            "target": "3D RMS error ≤ 0.05 mm (four cameras at ~1 m)",
            "value": f"{m['rms_mm']:.4f} mm",
            "met": m["rms_mm"] <= TARGET_RMS_MM,
            "ratio": m["rms_mm"] / TARGET_RMS_MM,
        },
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="48 frames, 2 repeats")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.frames, args.repeats = min(args.frames, 48), min(args.repeats, 2)
    raw = run(args.frames, args.repeats)
    raw["machine"] = machine_info()
    raw["targets"] = targets(raw)
    tab = table(raw)
    print(tab)
    body = (
        f"`python -m benchmarks.bench_chain --frames {args.frames} --repeats {args.repeats}`: "
        f"the whole of `recon.pipeline.reconstruct` on a {args.frames}-frame capture of the "
        "paper's 7-marker hand from four 1280×1024 cameras at ~1 m (with distortion), discs "
        "drawn analytically (8-bit). Frame-sets/s: median of the repeats ± half the range; "
        "one frame-set = the four cameras' images of one instant. Real time = 120 Hz.\n\n"
        f"{machine_line(raw['machine'])}\n\n{tab}\n"
    )
    if not args.no_record:
        record("bench_chain", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
