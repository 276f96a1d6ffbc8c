"""Rendering speed: four-camera frames per second for 1280×1024 cameras, with and without
skin, against baselines in the same run (a fresh renderer per frame, no distortion remap,
supersampling off/on, cropped window vs full-frame raster), plus the full path to PNG files.

    python -m benchmarks.bench_render [--frames 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record
from synth_render.capture import render_frames
from synth_render.render import RigRenderer
from synth_render.rig_generator import make_rig
from synth_render.scene import Scene, scene_from_dict
from synth_render.trial import simulate_trial, trial_bodies


def _setup(scene: Scene, n_frames: int):
    body = scene.hand.body()
    s = np.random.default_rng(scene.seed).spawn(2)
    tr = simulate_trial(body, scene.motion, scene.rigid, s[0], s[1])
    bodies = trial_bodies(
        body,
        tr,
        skin=scene.hand.skin,
        subdivisions=scene.render.sphere_subdivisions,
        marker_level=scene.render.marker_level,
        skin_level=scene.render.skin_level,
    )
    # frames spread over the trial, so flexed and extended poses both count
    idx = np.linspace(0, tr.n_frames - 1, n_frames).astype(int)
    bodies = [dataclasses.replace(b, poses=b.poses[idx]) for b in bodies]
    return make_rig(scene.rig), bodies


def fps_reused(scene: Scene, n_frames: int) -> float:
    rig, bodies = _setup(scene, n_frames)
    with RigRenderer(rig, bodies, scene.render) as r:
        r.render_frame(0)  # warm-up: shader compilation, buffers
        t0 = time.perf_counter()
        for t in range(n_frames):
            r.render_frame(t)
        return n_frames / (time.perf_counter() - t0)


def setup_s(scene: Scene, n_frames: int) -> float:
    """Seconds to build a renderer: context, meshes, distortion maps (reported as 1/s)."""
    rig, bodies = _setup(scene, n_frames)
    t0 = time.perf_counter()
    with RigRenderer(rig, bodies, scene.render):
        return 1.0 / (time.perf_counter() - t0)


def fps_fresh(scene: Scene, n_frames: int) -> float:
    """Baseline: a new context, scene and distortion maps for every frame."""
    rig, bodies = _setup(scene, n_frames)
    t0 = time.perf_counter()
    for t in range(n_frames):
        one = [dataclasses.replace(b, poses=b.poses[t : t + 1]) for b in bodies]
        with RigRenderer(rig, one, scene.render) as r:
            r.render_frame(0)
    return n_frames / (time.perf_counter() - t0)


def fps_to_png(scene: Scene, n_frames: int) -> float:
    rig, bodies = _setup(scene, n_frames)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        render_frames(rig, bodies, scene, Path(tmp) / "trial", np.random.default_rng(0))
        return n_frames / (time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    base = {"rig": {"width_px": 1280, "height_px": 1024}, "sensor": {"noise_sd": 1.0}}

    def scene(skin: bool, ss: int, distortion: bool = True, crop: bool = True) -> Scene:
        doc = {**base, "hand": {"skin": skin}, "render": {"supersample": ss, "crop": crop}}
        if not distortion:
            doc["rig"] = {**base["rig"], "distortion": [0.0] * 5}
        return scene_from_dict(doc)

    # (label, skin, supersample, distortion, crop, function)
    cases = [
        ("reused renderer, cropped (default)", "no", 2, True, True, fps_reused),
        ("reused renderer, cropped (default)", "yes", 2, True, True, fps_reused),
        ("baseline: full-frame raster", "no", 2, True, False, fps_reused),
        ("baseline: full-frame raster", "yes", 2, True, False, fps_reused),
        ("reused renderer, cropped", "no", 1, True, True, fps_reused),
        ("reused renderer, cropped", "yes", 1, True, True, fps_reused),
        ("baseline: full-frame raster", "no", 1, True, False, fps_reused),
        ("cropped, no distortion remap", "no", 2, False, True, fps_reused),
        ("baseline: fresh renderer per frame", "no", 2, True, True, fps_fresh),
        ("renderer setup (context, meshes, maps): 1/s", "no", 2, True, True, setup_s),
        ("full path to PNG (noise, encode, write)", "no", 2, True, True, fps_to_png),
        ("full path to PNG (noise, encode, write)", "yes", 2, True, True, fps_to_png),
    ]
    rows, raw = [], []
    for label, skin, ss, dist, crop, fn in cases:
        sc = scene(skin == "yes", ss, dist, crop)
        runs = [fn(sc, args.frames) for _ in range(args.repeats)]
        med = statistics.median(runs)
        spread = (max(runs) - min(runs)) / 2
        rows.append(
            [
                label,
                skin,
                str(ss),
                "yes" if dist else "no",
                "yes" if crop else "no",
                f"{med:.2f} ± {spread:.2f}",
                f"{1000 / med:.0f}",
            ]
        )
        raw.append(
            {
                "case": label,
                "skin": skin,
                "supersample": ss,
                "distortion": dist,
                "crop": crop,
                "fps_runs": runs,
                "fps_median": med,
            }
        )
        print(
            f"{label:42s} skin={skin:3s} ss={ss} dist={dist!s:5s} crop={crop!s:5s} {med:6.2f} fps"
        )
    info = machine_info()
    table = markdown_table(
        ["case", "skin", "supersample", "distortion", "crop", "4-camera frames/s", "ms/frame"],
        rows,
    )
    body = (
        f"`python -m benchmarks.bench_render --frames {args.frames} --repeats {args.repeats}`: "
        "four 1280×1024 cameras, the paper's hand (7 markers), frames spread over a "
        "flexion cycle; one frame = all four views. Median of the repeats ± half the range. "
        "'cropped' rasterises only each view's window around the bodies (same pixels); "
        "the PNG rows include building the renderer and distortion maps (about 3 s). "
        "Measured while other work shared the 2 cores.\n\n"
        f"{machine_line(info)} Renderer: Mesa llvmpipe via EGL.\n\n{table}\n"
    )
    record("bench_render", "Rendering", body, {"machine": info, "cases": raw})
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
