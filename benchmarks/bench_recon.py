"""Marker reconstruction: the 2D detection stage against OpenCV's SimpleBlobDetector,
the centroid accuracy by disc size, and the whole pipeline's frame-sets per second.

Three parts, one RESULTS.md section:

1. Detection speed: ``recon.detect.detect_blobs`` and ``cv2.SimpleBlobDetector`` on the same
   in-memory 1280×1024 8-bit images in the same run, one thread each
   (``cv2.setNumThreads(1)``), so images/s is per core. This is
   :func:`benchmarks.bench_detect_peers.run` (its images, settings and scoring).
2. Centroid accuracy by disc size: noise-free anti-aliased discs (exact area coverage) of each
   diameter at random subpixel centres on 1280×1024 frames; RMS, bias and maximum of the
   centroid error against the true centres.
3. The whole pipeline (``recon.pipeline.reconstruct``) on a synthetic four-camera capture,
   frames in memory and as a PNG folder (decoding included): :func:`benchmarks.bench_chain.run`.

The machine's cores may be shared with other work: every rate is the median of repeated runs
with half the range, and the load average (``os.getloadavg``) before and after is recorded.

    python -m benchmarks.bench_recon [--images 40] [--repeats 7] [--frames 120] [--quick]

Targets: detection ≥ 1,000 images/s per core and ≥ 6× SimpleBlobDetector; centroid
RMS ≤ 0.02 px on noise-free discs of 4-12 px; the whole pipeline ≥ 120 frame-sets/s on 2 cores
with frames in memory; 3D RMS ≤ 0.05 mm.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from benchmarks import bench_chain, bench_detect_peers
from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import fmt_ratio, one_cv2_thread

TITLE = "Reconstruction"
DIAMETERS_PX = (4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 14.0)
TARGET_RMS_PX = 0.02


def cpu_rates(n_images: int, n_markers: int, repeats: int, seed: int = 5) -> dict:
    """Images per CPU-second (``time.thread_time``) of jcor and SimpleBlobDetector.

    The same images as :func:`benchmarks.bench_detect_peers.run` (same seeds). On a shared
    machine the wall-clock rate also counts the time the process waited for a core; the
    CPU-time rate does not, so it is the closer estimate of one dedicated core (cache and
    memory contention from other jobs still slow it).
    """
    out = {}
    det = bench_detect_peers.simple_blob_detector()
    methods = {
        "jcor detect_blobs (weighted centroid)": lambda ims: bench_detect_peers.run_jcor(ims),
        "OpenCV SimpleBlobDetector": lambda ims: [det.detect(im) for im in ims],
    }
    for k, (case_name, case) in enumerate(bench_detect_peers.CASES.items()):
        images, _, _ = bench_detect_peers.make_images(n_images, n_markers, case, seed + k)
        res = {}
        for name, fn in methods.items():
            fn(images)
            rates = []
            for _ in range(max(int(repeats), 1)):
                t0 = time.thread_time()
                fn(images)
                rates.append(n_images / (time.thread_time() - t0))
            res[name] = {
                "images_per_cpu_s": float(np.median(rates)),
                "spread": 0.5 * (max(rates) - min(rates)),
                "rates": rates,
            }
        out[case_name] = res
    return out


def cpu_table(raw: dict) -> str:
    rows = []
    for case_name, res in raw.items():
        ref = res["jcor detect_blobs (weighted centroid)"]["images_per_cpu_s"]
        for name, m in res.items():
            rows.append(
                [
                    case_name,
                    name,
                    f"{m['images_per_cpu_s']:,.0f} ± {m['spread']:,.0f}",
                    fmt_ratio(ref / m["images_per_cpu_s"]),
                ]
            )
    return markdown_table(["case", "method", "images per CPU-second", "jcor ÷ this"], rows)


def accuracy_by_size(n_images: int, n_markers: int, seed: int = 11) -> list[dict]:
    """Centroid error of ``detect_blobs`` on noise-free discs, one row per diameter."""
    from recon.detect import detect_blobs
    from synth_render.fixtures.images import disc_image

    rng = np.random.default_rng(seed)
    w, h = bench_detect_peers.SIZE
    rows = []
    for d in DIAMETERS_PX:
        errs, found, total = [], 0, 0
        for _ in range(n_images):
            pts: list[np.ndarray] = []
            while len(pts) < n_markers:
                p = rng.uniform([20, 20], [w - 20, h - 20])
                if all(np.hypot(*(p - q)) >= 30 for q in pts):
                    pts.append(p)
            c = np.array(pts)
            img = disc_image(bench_detect_peers.SIZE, c, d / 2, value=230.0)
            det = detect_blobs(img).centroids
            total += len(c)
            if len(det) == 0:
                continue
            dist = np.linalg.norm(c[:, None] - det[None], axis=-1)
            j = dist.argmin(axis=1)
            ok = dist[np.arange(len(c)), j] <= 2.0
            found += int(ok.sum())
            errs.append(det[j[ok]] - c[ok])
        e = np.concatenate(errs) if errs else np.zeros((0, 2))
        r = np.linalg.norm(e, axis=1)
        rows.append(
            {
                "diameter_px": d,
                "markers": total,
                "recall": found / total,
                "rms_px": float(np.sqrt(np.mean(r**2))) if len(r) else float("nan"),
                "bias_px": e.mean(axis=0).tolist() if len(e) else [float("nan")] * 2,
                "max_px": float(r.max()) if len(r) else float("nan"),
            }
        )
    return rows


def run(
    n_images: int, n_markers: int, repeats: int, n_frames: int, chain_repeats: int, pipeline: bool
) -> dict:
    load_before = os.getloadavg()
    with one_cv2_thread():
        detect = bench_detect_peers.run(n_images, n_markers, repeats)
        cpu = cpu_rates(n_images, n_markers, repeats)
        accuracy = accuracy_by_size(max(2, n_images // 10), n_markers)
    chain = bench_chain.run(n_frames, chain_repeats) if pipeline else None
    return {
        "detect": detect,
        "detect_cpu_time": cpu,
        "accuracy": accuracy,
        "chain": chain,
        "load_average": {"before": list(load_before), "after": list(os.getloadavg())},
    }


def accuracy_table(rows: list[dict]) -> str:
    header = ["diameter px", "markers", "recall %", "RMS px", "bias x px", "bias y px", "max px"]
    return markdown_table(
        header,
        [
            [
                f"{r['diameter_px']:g}",
                str(r["markers"]),
                f"{100 * r['recall']:.1f}",
                f"{r['rms_px']:.4f}",
                f"{r['bias_px'][0]:+.4f}",
                f"{r['bias_px'][1]:+.4f}",
                f"{r['max_px']:.4f}",
            ]
            for r in rows
        ],
    )


def targets(raw: dict) -> list[dict]:
    """The reconstruction targets that this benchmark measures, met or missed, with the ratio."""
    out = bench_detect_peers.targets(raw["detect"])
    in_range = [r for r in raw["accuracy"] if 4.0 <= r["diameter_px"] <= 12.0]
    worst = max(r["rms_px"] for r in in_range)
    out.append(
        {
            "target": "centroid RMS ≤ 0.02 px at every disc size 4-12 px (noise-free)",
            "value": f"worst {worst:.4f} px",
            "met": worst <= TARGET_RMS_PX,
            "ratio": worst / TARGET_RMS_PX,
        }
    )
    if raw["chain"] is not None:
        out += bench_chain.targets(raw["chain"])
    return out


def targets_table(rows: list[dict]) -> str:
    return markdown_table(
        ["target", "measured", "met", "measured ÷ target"],
        [
            [t["target"], t["value"], "met" if t["met"] else "MISSED", fmt_ratio(t["ratio"])]
            for t in rows
        ],
    )


def _load_text(raw: dict) -> str:
    la = raw["load_average"]
    b, a = (", ".join(f"{x:.2f}" for x in la[k]) for k in ("before", "after"))
    return f"Load average (1, 5, 15 min) before: {b}; after: {a}."


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=40)
    ap.add_argument("--markers", type=int, default=20, help="discs per image")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--frames", type=int, default=120, help="frames of the pipeline capture")
    ap.add_argument("--chain-repeats", type=int, default=3)
    ap.add_argument("--no-pipeline", action="store_true", help="detection parts only")
    ap.add_argument("--quick", action="store_true", help="12 images, 3 repeats, 48 frames")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.images, args.repeats = min(args.images, 12), min(args.repeats, 3)
        args.frames, args.chain_repeats = min(args.frames, 48), min(args.chain_repeats, 2)
    raw = run(
        args.images,
        args.markers,
        args.repeats,
        args.frames,
        args.chain_repeats,
        not args.no_pipeline,
    )
    raw["machine"] = machine_info()
    raw["targets"] = targets(raw)
    parts = [
        f"`python -m benchmarks.bench_recon --images {args.images} --markers {args.markers} "
        f"--repeats {args.repeats} --frames {args.frames} --chain-repeats {args.chain_repeats}"
        f"{' --no-pipeline' if args.no_pipeline else ''}`.",
        machine_line(raw["machine"]) + " " + _load_text(raw),
        "### Targets\n\n" + targets_table(raw["targets"]),
        "### Detection: jcor against SimpleBlobDetector, same images, same run\n\n"
        f"1280×1024 8-bit images in memory, each with {args.markers} anti-aliased discs of "
        "4-12 px diameter (uniform) at random subpixel centres; one thread each. Images/s: "
        f"median of {args.repeats} runs ± half the range. SimpleBlobDetector settings: "
        "`benchmarks/bench_detect_peers.py`.\n\n" + bench_detect_peers.table(raw["detect"]),
        "The same images, timed in CPU time of the detecting thread (`time.thread_time`, "
        "median ± half the range): on shared cores the wall-clock rate above also "
        "counts the time spent waiting for a core; this one does not (the targets above are "
        "judged on wall-clock).\n\n" + cpu_table(raw["detect_cpu_time"]),
        "### Centroid accuracy by disc size (noise-free, weighted centroid)\n\n"
        + accuracy_table(raw["accuracy"]),
    ]
    if raw["chain"] is not None:
        parts.append(
            "### Whole pipeline, four cameras\n\n"
            f"`recon.pipeline.reconstruct` on a {args.frames}-frame capture of the paper's "
            "7-marker hand from four 1280×1024 cameras at ~1 m; frame-sets/s: median of "
            f"{args.chain_repeats} runs ± half the range (`benchmarks/bench_chain.py`).\n\n"
            + bench_chain.table(raw["chain"])
        )
    body = "\n\n".join(parts) + "\n"
    print(body)
    if not args.no_record:
        record("bench_recon", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
