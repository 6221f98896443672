"""Tileable fractal noise textures sampled at world coordinates (procedural texture on the fly).

Public API: NoiseBank(rng, n=6, size=512); bank.sample(i, x, y, scale_m) -> float32 array of the
same shape as x (zero mean, unit std), bilinear, wrapping. A power spectrum ~ 1/f^beta gives the
1/f-like statistics of natural terrain texture.
"""

from __future__ import annotations

import cv2
import numpy as np


def fractal_texture(rng: np.random.Generator, size: int, beta: float) -> np.ndarray:
    """(size, size) float32, periodic, zero mean, unit std, power spectrum ~ 1/f^beta."""
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    amp = f ** (-beta / 2.0)
    amp[0, 0] = 0.0
    spec = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    t = np.fft.irfft2(spec, s=(size, size)).astype(np.float32)
    t -= t.mean()
    t /= t.std() + 1e-12
    return t


class NoiseBank:
    """A few textures: index 0..n-1 with spectral slopes from `betas`."""

    def __init__(self, rng: np.random.Generator, size: int = 512, betas: tuple[float, ...] = (3.0, 2.0, 2.6, 1.6, 1.0, 0.4, 3.0)):
        self.size = size
        self.tex = [fractal_texture(rng, size, b) for b in betas]
        self.offsets = rng.uniform(0, size, size=(len(betas), 2))

    def sample(self, i: int, x: np.ndarray, y: np.ndarray, scale_m: float) -> np.ndarray:
        """Texture i at scene coords (x, y) in metres, one texel = scale_m metres."""
        shape = np.shape(x)
        n = self.size
        u = np.mod(np.asarray(x, np.float64).ravel() / scale_m + self.offsets[i, 0], n).astype(np.float32)
        v = np.mod(np.asarray(y, np.float64).ravel() / scale_m + self.offsets[i, 1], n).astype(np.float32)
        # cv2.remap maps must stay below 32767 per side: fold the points into rows of 4096.
        npt = u.size
        rows = -(-npt // 4096)
        uu = np.zeros(rows * 4096, np.float32)
        vv = np.zeros(rows * 4096, np.float32)
        uu[:npt], vv[:npt] = u, v
        out = cv2.remap(self.tex[i], uu.reshape(rows, 4096), vv.reshape(rows, 4096),
                        interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        return out.ravel()[:npt].reshape(shape)
