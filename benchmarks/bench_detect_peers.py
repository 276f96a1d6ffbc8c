"""Marker detection: jcor's ``recon.detect.detect_blobs`` against OpenCV's
``SimpleBlobDetector`` on the same synthetic 1280×1024 8-bit images, in one run.

Each image holds anti-aliased discs with exact area coverage
(``synth_render.fixtures.images.disc_image``), 4-12 px across, at random subpixel centres, at least
30 px apart. Two cases: noise-free on a black background (the detection accuracy target), and
sensor noise (σ = 2 grey levels) on a grey-20 background. A detection matches a true centre
when it lies within 2 px; the centroid error is measured on matches. Both detectors run on one
thread (``cv2.setNumThreads(1)``), so images/s is per core.

SimpleBlobDetector is set up the way a lab's own script would be for bright markers:
``blobColor=255``, thresholds 20-220 in steps of 10, area 3-5000 px, inertia ratio ≥ 0.5,
no circularity or convexity filter (both reject 4 px discs).

    python -m benchmarks.bench_detect_peers [--images 40] [--markers 20] [--repeats 5]

Targets: centroid RMS ≤ 0.02 px on noise-free discs of 4-12 px; ≥ 1,000 images/s per
core and ≥ 6× SimpleBlobDetector.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import fmt_ratio, one_cv2_thread, timed

TITLE = "Marker detection against OpenCV SimpleBlobDetector"
SIZE = (1280, 1024)
TARGET_RMS_PX = 0.02
TARGET_IMAGES_PER_S = 1000.0
TARGET_SPEEDUP = 6.0
CASES = {
    "noise-free": {"background": 0.0, "noise": 0.0},
    "noise σ=2, background 20": {"background": 20.0, "noise": 2.0},
}


def make_images(n_images: int, n_markers: int, case: dict, seed: int):
    """(images, centres (n_images, M, 2), diameters (n_images, M)) with known truth."""
    from synth_render.fixtures.images import disc_image

    rng = np.random.default_rng(seed)
    w, h = SIZE
    images, centres, diams = [], [], []
    for _ in range(n_images):
        pts: list[np.ndarray] = []
        while len(pts) < n_markers:
            p = rng.uniform([20, 20], [w - 20, h - 20])
            if all(np.hypot(*(p - q)) >= 30 for q in pts):
                pts.append(p)
        c = np.array(pts)
        d = rng.uniform(4.0, 12.0, n_markers)
        images.append(
            disc_image(
                SIZE,
                c,
                d / 2,
                value=230.0,
                background=case["background"],
                noise_sigma=case["noise"],
                rng=rng,
            )
        )
        centres.append(c)
        diams.append(d)
    return images, np.array(centres), np.array(diams)


def simple_blob_detector():
    import cv2

    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor, p.blobColor = True, 255
    p.minThreshold, p.maxThreshold, p.thresholdStep = 20, 220, 10
    p.filterByArea, p.minArea, p.maxArea = True, 3, 5000
    p.filterByCircularity = False
    p.filterByConvexity = False
    p.filterByInertia, p.minInertiaRatio = True, 0.5
    p.minDistBetweenBlobs = 5
    return cv2.SimpleBlobDetector_create(p)


def run_opencv(images):
    det = simple_blob_detector()
    return [np.array([k.pt for k in det.detect(img)], float).reshape(-1, 2) for img in images]


def run_jcor(images, fit: str = "weighted"):
    from recon.detect import DetectOptions, detect_blobs

    opt = DetectOptions(fit=fit)
    return [detect_blobs(img, opt).centroids for img in images]


def score(found, centres, diams, tol_px: float = 2.0) -> dict:
    """Match each true centre to its nearest detection within ``tol_px``."""
    errs, dsel, fp, missed = [], [], 0, 0
    for det, c, d in zip(found, centres, diams, strict=True):
        if len(det) == 0:
            missed += len(c)
            continue
        dist = np.linalg.norm(c[:, None] - det[None], axis=-1)
        j = dist.argmin(axis=1)
        ok = dist[np.arange(len(c)), j] <= tol_px
        missed += int((~ok).sum())
        fp += len(det) - len(set(j[ok].tolist()))
        errs.append(det[j[ok]] - c[ok])
        dsel.append(d[ok])
    e = np.concatenate(errs) if errs else np.zeros((0, 2))
    dd = np.concatenate(dsel) if dsel else np.zeros(0)
    r = np.linalg.norm(e, axis=1)
    total = centres.shape[0] * centres.shape[1]

    def rms(m):
        return float(np.sqrt(np.mean(r[m] ** 2))) if m.any() else float("nan")

    return {
        "recall": 1.0 - missed / total,
        "false_positives_per_image": fp / len(found),
        "rms_px": rms(np.ones(len(r), bool)),
        "rms_px_4_6": rms(dd < 6),
        "rms_px_6_9": rms((dd >= 6) & (dd < 9)),
        "rms_px_9_12": rms(dd >= 9),
        "max_px": float(r.max()) if len(r) else float("nan"),
        "bias_px": e.mean(axis=0).tolist() if len(e) else [float("nan")] * 2,
    }


def run(n_images: int, n_markers: int, repeats: int, seed: int = 5) -> dict:
    """Both detectors on the same images of every case, OpenCV on one thread."""
    with one_cv2_thread():
        return _run(n_images, n_markers, repeats, seed)


def _run(n_images: int, n_markers: int, repeats: int, seed: int) -> dict:
    out = {"images": n_images, "markers_per_image": n_markers, "repeats": repeats, "cases": {}}
    methods = [
        ("jcor detect_blobs (weighted centroid)", lambda ims: run_jcor(ims, "weighted")),
        ("jcor detect_blobs (circle fit)", lambda ims: run_jcor(ims, "circle")),
        ("OpenCV SimpleBlobDetector", run_opencv),
    ]
    for k, (case_name, case) in enumerate(CASES.items()):
        images, centres, diams = make_images(n_images, n_markers, case, seed + k)
        res = {}
        for name, fn in methods:
            t, found = timed(fn, images, repeats=repeats)
            rate, spread = t.rate(n_images)
            res[name] = {
                "runs_s": list(t.runs_s),
                "images_per_s": rate,
                "images_per_s_spread": spread,
                **score(found, centres, diams),
            }
        out["cases"][case_name] = res
    return out


HEADER = [
    "case",
    "method",
    "images/s (1 core)",
    "jcor ÷ this",
    "recall %",
    "false pos./image",
    "RMS px",
    "RMS 4-6 px",
    "RMS 6-9 px",
    "RMS 9-12 px",
    "max px",
]


def table(raw: dict) -> str:
    rows = []
    for case_name, res in raw["cases"].items():
        ref = res["jcor detect_blobs (weighted centroid)"]["images_per_s"]
        for name, m in res.items():
            rows.append(
                [
                    case_name,
                    name,
                    f"{m['images_per_s']:,.0f} ± {m['images_per_s_spread']:,.0f}",
                    fmt_ratio(ref / m["images_per_s"]),
                    f"{100 * m['recall']:.1f}",
                    f"{m['false_positives_per_image']:.2f}",
                    f"{m['rms_px']:.4f}",
                    f"{m['rms_px_4_6']:.4f}",
                    f"{m['rms_px_6_9']:.4f}",
                    f"{m['rms_px_9_12']:.4f}",
                    f"{m['max_px']:.3f}",
                ]
            )
    return markdown_table(HEADER, rows)


def targets(raw: dict) -> list[dict]:
    """The detection targets, each met or missed, with the ratio to the target."""
    clean = raw["cases"]["noise-free"]
    j = clean["jcor detect_blobs (weighted centroid)"]
    cv = clean["OpenCV SimpleBlobDetector"]
    speedup = j["images_per_s"] / cv["images_per_s"]
    return [
        {
            "target": "centroid RMS ≤ 0.02 px (noise-free discs, 4-12 px)",
            "value": f"{j['rms_px']:.4f} px",
            "met": j["rms_px"] <= TARGET_RMS_PX,
            "ratio": j["rms_px"] / TARGET_RMS_PX,
        },
        {
            "target": "detection ≥ 1,000 images/s per core",
            "value": f"{j['images_per_s']:,.0f} images/s",
            "met": j["images_per_s"] >= TARGET_IMAGES_PER_S,
            "ratio": j["images_per_s"] / TARGET_IMAGES_PER_S,
        },
        {
            "target": "detection ≥ 6× SimpleBlobDetector",
            "value": f"{speedup:.1f}×",
            "met": speedup >= TARGET_SPEEDUP,
            "ratio": speedup / TARGET_SPEEDUP,
        },
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=40)
    ap.add_argument("--markers", type=int, default=20, help="discs per image")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="12 images, 3 repeats")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.images, args.repeats = min(args.images, 12), min(args.repeats, 3)
    raw = run(args.images, args.markers, args.repeats)
    raw["machine"] = machine_info()
    raw["targets"] = targets(raw)
    tab = table(raw)
    print(tab)
    body = (
        f"`python -m benchmarks.bench_detect_peers --images {args.images} --markers "
        f"{args.markers} --repeats {args.repeats}`: 1280×1024 8-bit images, each with "
        f"{args.markers} anti-aliased discs of 4-12 px diameter (uniform) at random subpixel "
        "centres, the same images for both detectors; one thread each. Images/s: median of "
        "the repeats ± half the range. RMS: centroid error against the true centres, all "
        "sizes and by diameter. SimpleBlobDetector settings are in the module docstring.\n\n"
        f"{machine_line(raw['machine'])}\n\n{tab}\n"
    )
    if not args.no_record:
        record("bench_detect_peers", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
