"""Make docs/method.md's figure of the wrist plane's bias per finger, with jcor's own code.

    python docs/figures/make_finger_plane_figure.py

Writes ``finger_planes_bias.png`` beside this script: every digit of the four-finger scene's
first trial (``synth_render/scenes/four_finger.toml``, exact marker tracks moving in the lab,
no rendering) estimated by ``jcor estimate``'s code in the finger's own flexion plane
(``--plane finger``) and in the wrist's x-y plane (``--plane wrist``), the error of each
|d_i| and |L_i| against the truth. It prints the table that docs/method.md shows.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

UNKNOWNS = ("|d1|", "|d2|", "|d3|", "|L1|", "|L2|", "|L3|")


def measure():
    """Per digit: (abduction deg, wrist-mode errors (6,), finger-mode errors (6,)), mm."""
    from estimate.fingers import estimate_fingers
    from estimate.trial import EstimateOptions
    from synth_render.scene import load_scene, scene_path
    from synth_render.validate import exact_trial

    traj, truth = exact_trial(load_scene(scene_path("four_finger")), 1)
    res = {m: estimate_fingers(traj, EstimateOptions(plane=m)) for m in ("wrist", "finger")}
    out = {}
    for d in sorted(res["finger"]):
        g = truth["digit_geometry"][str(d)]
        true = np.r_[g["d_mm"], g["L_mm"]]
        err = {m: np.r_[res[m][d].d_fit_mm, res[m][d].L_mm] - true for m in res}
        out[d] = (g["abduction_deg"], err["wrist"], err["finger"])
    return out


def draw(data, path: Path) -> Path:
    import matplotlib

    from estimate.fingers import DIGIT_NAMES

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 4.2), dpi=120)
    x = np.arange(len(UNKNOWNS))
    width = 0.2
    colours = {2: "C0", 3: "C2", 4: "C1", 5: "C3"}
    for k, (d, (abd, wrist, finger)) in enumerate(data.items()):
        name = DIGIT_NAMES[d].removesuffix(" finger")
        off = (k - 1.5) * width
        note = ": its plane is the wrist's, no error" if abd == 0 else ""
        angle = f"{abd:+g}°" if abd else "0°"
        ax.bar(
            x + off,
            wrist,
            width,
            color=colours[d],
            label=f"digit {d} ({name}, abduction {angle}) in the wrist plane{note}",
        )
        ax.plot(
            x + off,
            finger,
            "o",
            ms=4,
            mfc="white",
            mec="k",
            label="own flexion plane (every digit)" if k == 0 else None,
        )
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(x, UNKNOWNS)
    ax.set_ylabel("estimate − truth (mm)")
    ax.set_title(
        "The four-finger hand from exact markers: the wrist plane's projection against each "
        "finger's own plane",
        fontsize=9,
    )
    ax.grid(True, axis="y", lw=0.3)
    ax.legend(fontsize=7, loc="lower left", frameon=False)
    fig.text(
        0.5,
        0.01,
        "consistent model; the middle finger's MCP centre fixed in {w} (its MCP marker is the "
        "hand's MCP3); own-plane errors are below 1e-6 mm",
        ha="center",
        fontsize=7,
        color="0.3",
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    from jcor.fileio import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def main() -> int:
    data = measure()
    print(
        "| digit | abduction (°) | "
        + " | ".join(f"{u} wrist" for u in UNKNOWNS)
        + " | own plane, max |"
    )
    for d, (abd, wrist, finger) in data.items():
        cells = " | ".join(f"{v:+.3f}" for v in wrist)
        print(f"| {d} | {abd:+g} | {cells} | {np.abs(finger).max():.1e} |")
    print(draw(data, HERE / "finger_planes_bias.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
