"""The sensor: exposure, optical blur, noise and 8-bit quantisation of a rendered image.

Shapes: ``(H, W)`` float images in [0, 1] of full scale in, ``(H, W)`` uint8 out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The most renders a frame's exposure may average.
MAX_EXPOSURE_SAMPLES = 64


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
    exposure_s : float
        How long the shutter is open, s (0 = an instant). Moving bodies are blurred: each
        frame is the mean of ``exposure_samples`` renders spread evenly over the exposure,
        which is centred on the frame's instant. At most one frame interval (the scene
        checks it against the frame rate).
    exposure_samples : int
        Renders averaged per frame when ``exposure_s`` > 0 (1 to 64); each stands for an
        equal share of the exposure, taken at the middle of its share.
    """

    exposure: float = 1.0
    blur_sigma_px: float = 0.0
    noise_sd: float = 0.0
    black_level: float = 0.0
    exposure_s: float = 0.0
    exposure_samples: int = 5

    def __post_init__(self) -> None:
        for key in ("exposure", "blur_sigma_px", "noise_sd", "black_level"):
            v = float(getattr(self, key))
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{key}: must be finite and ≥ 0, got {getattr(self, key)}")
            object.__setattr__(self, key, v)
        if self.exposure <= 0:
            raise ValueError(f"exposure: must be > 0, got {self.exposure}")
        v = float(self.exposure_s)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"exposure_s: must be finite and ≥ 0, got {self.exposure_s}")
        object.__setattr__(self, "exposure_s", v)
        n = self.exposure_samples
        if isinstance(n, bool) or int(n) != n or not 1 <= n <= MAX_EXPOSURE_SAMPLES:
            raise ValueError(
                f"exposure_samples: must be a whole number in 1..{MAX_EXPOSURE_SAMPLES}, got {n}"
            )
        object.__setattr__(self, "exposure_samples", int(n))

    @property
    def samples(self) -> int:
        """Renders per frame: ``exposure_samples`` with an exposure, 1 for an instant."""
        return self.exposure_samples if self.exposure_s > 0 else 1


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
