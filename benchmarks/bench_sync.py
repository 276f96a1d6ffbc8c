"""Cameras that are not synchronised: ``jcor validate`` on the unsynced scene, with the time
offsets measured and corrected, against the same scene rendered in sync, in the same run.

The scene is ``synth_render/scenes/unsynced.toml``: four 640×512 cameras exposing 0, +0.4,
−1.3 and +2.7 frames after the first at 120 Hz, a brisk 240-frame wand, quick flexions. Runs:

- **in sync (reference)**: ``Scene.in_sync()`` (the same scene and seed, every camera at the
  first camera's instants) through the chain of cameras in sync: board calibration, wand
  with the intrinsics held, the world from the board's frame 0;
- **in sync, unsynchronised chain**: the same render through the chain below
  (``--sync measure``), which shows what the chain itself changes;
- **unsynced, corrected**: board intrinsics per camera, the wand calibration with the offsets
  measured as a step (``calib.sync.calibrate_synchronised``), the world from the static
  board, the trials reconstructed with the offsets applied;
- **unsynced, uncorrected**: the same captures with the wand calibrated as if in sync and the
  trials' frames paired by number; and the corrected rig with its offsets not applied to
  the trials.

Columns: the worst recovered offset's error (frames), the wand calibration's worst camera
against the truth rig (rotation °, position mm), the worst trial's 3D marker RMS (mm), the
``consistent`` model's max |d| and |L| errors and the worst joint's centre RMS (mm).

    python -m benchmarks.bench_sync [--trials 3] [--figure docs/figures/sync_curves.png]

Targets: every offset within 0.05 frame; corrected, the calibration pose error, the 3D marker
RMS and the joint-centre errors within 1.5× those of the scene rendered in sync.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.record import machine_info, machine_line, markdown_table, record

TITLE = "Cameras that are not synchronised: jcor validate, corrected and not"
TARGET_OFFSET_FRAMES = 0.05
TARGET_RATIO = 1.5
FIGURE = Path(__file__).resolve().parent.parent / "docs" / "figures" / "sync_curves.png"

REFERENCE = "in sync (reference)"
SAME_CHAIN = "in sync, unsynchronised chain"
CORRECTED = "unsynced, corrected"
#: the figures the 1.5× target compares, with their units
COMPARED = (
    ("rotation_deg", "calibration rotation", "°"),
    ("position_mm", "calibration position", "mm"),
    ("marker_rms_mm", "3D markers RMS", "mm"),
    ("d_mm", "max |d| error", "mm"),
    ("L_mm", "max |L| error", "mm"),
    ("centre_rms_mm", "joint-centre RMS", "mm"),
)


def _row(v, trials=None, cameras=None) -> dict:
    from synth_render.validation_report import joint_errors

    trials = v.trials if trials is None else trials
    cameras = v.cameras if cameras is None else cameras
    return {
        "offset_error_frames": None
        if v.timing is None
        else max(abs(e) for e in v.timing.offset_error_frames),
        "rotation_deg": max(c.rotation_deg for c in cameras),
        "position_mm": max(c.position_mm for c in cameras),
        "marker_rms_mm": max(tr.marker_rms_mm for tr in trials),
        **joint_errors(trials),
    }


def run(n_trials: int, figure: Path | None) -> dict:
    from calib.sync import plot_sync_curves
    from synth_render.scene import load_scene, scene_path
    from synth_render.validate import TimeSync, ValidationOptions, run_validation

    scene = load_scene(scene_path("unsynced"))
    out: dict = {"scene": "unsynced", "trials": n_trials, "rows": {}, "seconds": {}}
    with tempfile.TemporaryDirectory(prefix="jcor-bench-sync-") as tmp:
        runs = (
            (REFERENCE, scene.in_sync(), TimeSync.AUTO),
            (SAME_CHAIN, scene.in_sync(), TimeSync.MEASURE),
            (CORRECTED, scene, TimeSync.AUTO),
        )
        for k, (label, sc, sync) in enumerate(runs):
            t0 = time.perf_counter()
            v = run_validation(
                sc, Path(tmp) / str(k), ValidationOptions(n_trials=n_trials, sync=sync)
            )
            out["seconds"][label] = time.perf_counter() - t0
            out["rows"][label] = _row(v)
            if label != CORRECTED:
                continue
            t = v.timing
            out["offsets"] = {
                "names": list(t.names),
                "true_frames": t.true_offset_frames,
                "measured_frames": t.offset_frames,
                "sd_frames": t.sd_frames,
            }
            out["rms_px"] = {"corrected": v.calibration_rms_px, "uncorrected": t.uncorrected_rms_px}
            for j, u in enumerate(t.uncorrected):
                cams = t.uncorrected_cameras if j == 0 else v.cameras
                row = _row(v, u.trials, cams)
                row["offset_error_frames"] = None
                out["rows"][f"unsynced, uncorrected: {u.label}"] = row
            if figure is not None:
                plot_sync_curves(
                    t.sync,
                    figure,
                    title="The unsynced scene's wand: residual against each camera's time "
                    f"offset ({t.rate_hz:g} Hz, relative to {t.names[0]})",
                )
                out["figure"] = str(figure)
    return out


HEADER = [
    "run",
    "offset error max (frames)",
    "calibration rotation (°)",
    "calibration position (mm)",
    "3D markers RMS (mm)",
    "max |d| error (mm)",
    "max |L| error (mm)",
    "joint-centre RMS (mm)",
]


def _f(v, nd=3) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def table(raw: dict) -> str:
    rows = [
        [label] + [_f(m["offset_error_frames"], 4)] + [_f(m[k]) for k, _, _ in COMPARED]
        for label, m in raw["rows"].items()
    ]
    return markdown_table(HEADER, rows)


def offsets_table(raw: dict) -> str:
    o = raw["offsets"]
    rows = [
        [n, f"{t:+.3f}", f"{m:+.4f} ± {s:.4f}", f"{m - t:+.4f}"]
        for n, t, m, s in zip(
            o["names"], o["true_frames"], o["measured_frames"], o["sd_frames"], strict=True
        )
    ]
    return markdown_table(["camera", "true (frames)", "measured (frames)", "error (frames)"], rows)


def targets(raw: dict) -> list[dict]:
    rows = raw["rows"]
    worst = rows[CORRECTED]["offset_error_frames"]
    out = [
        {
            "target": f"time offsets recovered within {TARGET_OFFSET_FRAMES:g} frame",
            "value": f"{worst:.4f} frames",
            "met": worst <= TARGET_OFFSET_FRAMES,
            "ratio": worst / TARGET_OFFSET_FRAMES,
        }
    ]
    for key, what, unit in COMPARED:
        ref, got = rows[REFERENCE][key], rows[CORRECTED][key]
        ratio = got / ref if ref > 0 else float("inf")
        out.append(
            {
                "target": f"corrected {what} within {TARGET_RATIO:g}× of the scene in sync",
                "value": f"{got:.3f} {unit} (in sync {ref:.3f} {unit}, {ratio:.2f}×)",
                "met": ratio <= TARGET_RATIO,
                "ratio": ratio / TARGET_RATIO,
            }
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one trial")
    ap.add_argument(
        "--figure",
        type=Path,
        default=None,
        help=f"where to draw the wand's residual curves (default when recording: {FIGURE})",
    )
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.trials = 1
    figure = args.figure or (None if args.no_record else FIGURE)
    raw = run(args.trials, figure)
    raw["machine"] = machine_info()
    raw["targets"] = targets(raw)
    tab = table(raw)
    print(offsets_table(raw))
    print()
    print(tab)
    tgt = markdown_table(
        ["target", "measured", "met?"],
        [[t["target"], t["value"], "met" if t["met"] else "**missed**"] for t in raw["targets"]],
    )
    secs = ", ".join(f"{k} {s:.0f} s" for k, s in raw["seconds"].items())
    body = (
        f"`python -m benchmarks.bench_sync --trials {args.trials}`: `jcor validate` on the "
        "unsynced scene (four 640×512 cameras at 120 Hz exposing 0, +0.4, −1.3 and +2.7 "
        f"frames after the first; a 240-frame wand; {args.trials} trials of 120 frames), "
        "against the same scene rendered in sync (`Scene.in_sync()`, the same seed) in the "
        "same run. Calibration: the worst camera against the truth rig after the gauge "
        "alignment; 3D markers: the worst trial, in the calibrated world; joint centres: the "
        "`consistent` model over the trials. The second row is the scene in sync through the "
        "chain of unsynchronised cameras (`--sync measure`: intrinsics per camera, the sync "
        "step, every intrinsic refined from the wand, the world from the static board), which "
        "separates what the chain changes from what the offsets cost. "
        "Reprojection RMS of the wand calibration: "
        f"{raw['rms_px']['corrected']:.3f} px corrected, {raw['rms_px']['uncorrected']:.3f} px "
        f"without the sync step. Run times: {secs}.\n\n"
        f"{machine_line(raw['machine'])}\n\n"
        f"{offsets_table(raw)}\n\n{tab}\n\n{tgt}\n"
    )
    if raw.get("figure"):
        body += "\nResidual curves of the wand step: `docs/figures/sync_curves.png`.\n"
    print()
    print(tgt)
    if not args.no_record:
        record("bench_sync", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
