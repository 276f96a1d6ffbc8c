"""A contact sheet: one frame of every camera, tiled with the camera names."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def write_contact_sheet(
    capture: Path, cameras, out: Path, *, frame: int | None = None, tile_width_px: int = 640
) -> Path:
    """Tile frame ``frame`` (default: the middle one) of each camera folder of ``capture``."""
    import cv2

    from synth_render.capture import write_png

    tiles = []
    for name in cameras:
        files = sorted((Path(capture) / name).glob("*.png"))
        if not files:
            raise FileNotFoundError(f"{capture}/{name}: no frames to preview")
        f = files[len(files) // 2 if frame is None else min(frame, len(files) - 1)]
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        scale = tile_width_px / img.shape[1]
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        img = np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        cv2.putText(
            img,
            f"{name}  {f.name}",
            (8, 24),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.7,
            (0, 200, 255),
            2,
            cv2.LINE_AA,
        )
        tiles.append(img)
    cols = math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / cols)
    h, w = tiles[0].shape[:2]
    sheet = np.zeros((rows * h, cols * w, 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * h : r * h + t.shape[0], c * w : c * w + t.shape[1]] = t
    write_png(Path(out), sheet)
    return Path(out)
