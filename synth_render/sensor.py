"""The sensor: exposure, optical blur, noise and 8-bit quantisation of a rendered image.

Shapes: ``(H, W)`` float images in [0, 1] of full scale in, ``(H, W)`` uint8 out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class SensorOptions:
    """Attributes
    ----------
    exposure : float
        Gain applied before clipping (1 = the render's levels; > 1 saturates markers).
    blur_sigma_px : float
        Gaussian optical blur, px (0 = none).
    noise_sd : float
        Gaussian read noise, in 8-bit grey levels (0 = none).
    black_level : float
        Offset added to every pixel, grey levels.
    """

    exposure: float = 1.0
    blur_sigma_px: float = 0.0
    noise_sd: float = 0.0
    black_level: float = 0.0

    def __post_init__(self) -> None:
        for key in ("exposure", "blur_sigma_px", "noise_sd", "black_level"):
            v = float(getattr(self, key))
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{key}: must be finite and ≥ 0, got {getattr(self, key)}")
            object.__setattr__(self, key, v)
        if self.exposure <= 0:
            raise ValueError(f"exposure: must be > 0, got {self.exposure}")


def expose(image, options: SensorOptions, rng: np.random.Generator) -> np.ndarray:
    """The 8-bit frame ``(H, W)`` uint8 that the sensor records from ``image`` ``(H, W)``."""
    import cv2

    img = np.asarray(image, dtype=np.float32) * np.float32(255.0 * options.exposure)
    if options.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), options.blur_sigma_px)
    if options.black_level > 0:
        img = img + np.float32(options.black_level)
    if options.noise_sd > 0:
        img += np.float32(options.noise_sd) * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
