"""Dense, modality-robust thermal -> RGB registration (issue 17).

Thermal and visible images do not share intensities, and an edge that is bright-over-dark in one is often
dark-over-bright in the other; they share the *orientation* of their edges. The images are compared through
CFOG-style channels (channel features of orientated gradients, Ye et al. 2019): the absolute value of the
gradient projected on `n_orient` directions over 180 deg (the absolute value survives the contrast reversal),
smoothed across space and across orientation, normalised per pixel. Registration is a dense least-squares fit
of a warp on those channels, coarse to fine, with a robust (Cauchy) loss.

Two modes, one entry point:

- **with a prior** (the rig's calibrated thermal->RGB homography): the RGB is resampled into the thermal frame
  through the prior (reduced first, against aliasing), warp and rectification borders are masked, a small range
  around it is searched (about +-1 deg, +-3 % scale, +-4 % shift: translation by masked FFT correlation, the
  rest on a grid), then refined. The correction is **accepted only when the evidence supports it**: its gain
  in channel correlation over the prior >= `min_gain`, and either the correlation at the solution >= `min_corr`
  or, above the floor `min_corr_distinct`, the alignment is distinct from its shifted neighbours (its peak
  ratio <= `max_peak_ratio`: scenes that correlate little across the two bands, such as night-time ones,
  still show one clear peak), all
  thresholds measured on train pairs (docs/registration.md); otherwise the prior is kept and the pair flagged
  low-confidence.
- **without a prior** (identity, or a nominal scale for images of different size): the wide generic search,
  coarse at ~160 px (rotation +-7 deg x scale 0.88-1.12, translation by masked FFT correlation), the top 3
  candidates refined at 240/320, the best at 480/640.

Refinement: inverse-compositional Gauss-Newton on the channels (the thermal channels are the template, so
their gradients and Jacobians are computed once per level), Cauchy weights by IRLS, and model selection at the
last levels among similarity (4 dof), affine (6) and a homography (8) whose perspective terms carry a ridge
that pulls them toward those of the start (the prior, or none). The chosen model is the one with the lowest
robust cost after a per-parameter penalty (`model_penalty`).

Public API
----------
cfog_channels(gray, n_orient=9, sigma=1.0, eps_frac=0.1) -> (h, w, n_orient) float32
border_mask(gray, thresh=3, grow_px=2) -> (h, w) bool, False on black warp/rectification borders
register_dense(thermal, rgb, prior_H=None, ...) -> DenseResult
    H (3, 3) thermal px -> px of `rgb` as given; accepted; confidence ("high" | "low"); model; corr (channel
    correlation at the solution); corr_prior; gain; residual (robust per-pixel channel residual);
    correction_px (mean corner shift from the prior, thermal px); peak_ratio (the best shifted alignment's
    correlation over the solution's: 1 = not distinct) and peak_z; reasons; seconds; .to_dict() for run.json
register_dense_pooled(pairs, prior_H=None, consensus_px=2.0, ...) -> PooledResult
    several (thermal, rgb) pairs of one rig: each registered, the accepted ones grouped by consensus (mean
    corner distance, thermal px), one least-squares fit of the agreeing corrections; the prior when none
    agrees
synthetic_modality_image(gray, rng) -> uint8: a synthetic-modality image made from a visible one (the control)
corner_error(H_est, H_true, width, height) -> mean corner error, thermal px

Conventions: pixel (x, y) = (column, row), origin at the centre of the top-left pixel (as OpenCV); H maps
homogeneous thermal (x, y, 1) to RGB (x, y, 1).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

from levee_inspect.geometry.alignment import apply_h, frame_corners

MODELS = ("similarity", "affine", "homography")
_NPARAM = {"similarity": 4, "affine": 6, "homography": 8}

# Fixed parameters. Gate thresholds measured on the `train` pairs only (docs/registration.md).
MIN_CORR = 0.25
MIN_GAIN = 0.01
# A correction whose correlation is below MIN_CORR (but at least MIN_CORR_DISTINCT) is still accepted when its
# alignment is distinct: the best shifted alignment (more than 3 px away at the 240 px level) reaches at most
# MAX_PEAK_RATIO of its correlation.
MIN_CORR_DISTINCT = 0.15
MAX_PEAK_RATIO = 0.90


# ------------------------------------------------------------------------------------------------
# images and channels
# ------------------------------------------------------------------------------------------------
def _to_gray_f32(img: np.ndarray) -> np.ndarray:
    """Grey float32 in [0, 1]: BGR is converted, 8-bit divided by 255, anything else stretched 1-99 %."""
    a = np.asarray(img)
    if a.ndim == 3:
        if a.shape[2] == 1:
            a = a[:, :, 0]
        else:
            a = cv2.cvtColor(a if a.dtype == np.uint8 else a.astype(np.float32), cv2.COLOR_BGR2GRAY)
    if a.ndim != 2:
        raise ValueError(f"expected a 2-D grey or 3-channel BGR image, got shape {np.shape(img)}")
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    a = a.astype(np.float32)
    fin = np.isfinite(a)
    if not fin.any():
        raise ValueError("image has no finite pixel")
    lo, hi = np.percentile(a[fin], [1.0, 99.0])
    out = (a - lo) / max(float(hi - lo), 1e-6)
    out[~fin] = 0.0
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def border_mask(gray: np.ndarray, thresh: float = 3.0, grow_px: int = 2) -> np.ndarray:
    """(h, w) bool, False on black borders: pixels <= thresh (8-bit scale) connected to the image edge, grown
    by grow_px (warp and rectification borders; a dark region that touches the edge carries no texture)."""
    g = np.asarray(gray)
    g8 = g if g.dtype == np.uint8 else np.clip(_to_gray_f32(g) * 255.0, 0, 255).astype(np.uint8)
    if g8.ndim == 3:
        g8 = cv2.cvtColor(g8, cv2.COLOR_BGR2GRAY)
    dark = (g8 <= thresh).astype(np.uint8)
    if not dark.any():
        return np.ones(g8.shape, bool)
    n, lab = cv2.connectedComponents(dark, connectivity=4)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    edge = edge[edge > 0]
    bad = np.isin(lab, edge)
    if grow_px > 0 and bad.any():
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow_px + 1, 2 * grow_px + 1))
        bad = cv2.dilate(bad.astype(np.uint8), k) > 0
    return ~bad


def cfog_channels(gray: np.ndarray, n_orient: int = 9, sigma: float = 1.0, eps_frac: float = 0.1,
                  pre_sigma: float = 0.7) -> np.ndarray:
    """CFOG-style channels (h, w, n_orient) float32: |gradient . (cos t_k, sin t_k)| for t_k = k pi / n,
    smoothed by a Gaussian of `sigma` px and by [1, 2, 1] / 4 across neighbouring orientations (circular:
    0 and 180 deg are one orientation), then divided by the per-pixel L2 norm plus eps_frac x its image
    mean (flat regions stay small instead of amplifying noise)."""
    g = _to_gray_f32(gray)
    if pre_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), pre_sigma)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    th = np.arange(n_orient) * (math.pi / n_orient)
    # planar (one contiguous 2-D array per orientation) until the final merge: much faster than strided
    # operations on an (h, w, n) stack
    p = [np.abs(gx * np.float32(math.cos(t)) + gy * np.float32(math.sin(t))) for t in th]
    n = n_orient
    p = [0.5 * p[k] + 0.25 * (p[k - 1] + p[(k + 1) % n]) for k in range(n)]
    if sigma > 0:
        p = [cv2.GaussianBlur(x, (0, 0), sigma) for x in p]
    nrm2 = p[0] * p[0]
    for x in p[1:]:
        nrm2 += x * x
    nrm = np.sqrt(nrm2)
    inv = 1.0 / (nrm + (eps_frac * float(nrm.mean()) + 1e-8))
    return cv2.merge([x * inv for x in p])


def _smooth_orient(ch: np.ndarray) -> np.ndarray:
    """[1, 2, 1] / 4 across orientation channels, circular (0 and 180 deg are one orientation)."""
    out = ch * 0.5
    out[:, :, 1:] += 0.25 * ch[:, :, :-1]
    out[:, :, 0] += 0.25 * ch[:, :, -1]
    out[:, :, :-1] += 0.25 * ch[:, :, 1:]
    out[:, :, -1] += 0.25 * ch[:, :, 0]
    return out


def _shift_orient(ch: np.ndarray, bins: float) -> np.ndarray:
    """Channels of the image rotated so that channel k takes the value of channel k + bins (fractional,
    circular): the orientation channels of a rotated image, from the unrotated one."""
    n = ch.shape[2]
    k0 = int(math.floor(bins))
    f = bins - k0
    idx = (np.arange(n) + k0) % n
    a = ch[:, :, idx]
    if f < 1e-6:
        return a
    return (1.0 - f) * a + f * ch[:, :, (idx + 1) % n]


def synthetic_modality_image(gray: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """A synthetic-modality image made from a visible one (the registration control): inverted polarity,
    a gamma, a blurred 'heat' component, optical blur and sensor noise. uint8, same size."""
    rng = rng or np.random.default_rng(0)
    g = _to_gray_f32(gray)
    heat = cv2.GaussianBlur(g, (0, 0), 6.0)
    f = 0.65 * (1.0 - g) ** 0.7 + 0.35 * heat
    f = cv2.GaussianBlur(f, (0, 0), 1.2)
    f = f + rng.normal(0.0, 0.015, f.shape).astype(np.float32)
    f = (f - f.min()) / max(float(f.max() - f.min()), 1e-6)
    return np.clip(f * 255.0, 0, 255).astype(np.uint8)


# ------------------------------------------------------------------------------------------------
# geometry helpers
# ------------------------------------------------------------------------------------------------
def corner_error(H_est: np.ndarray, H_true: np.ndarray, width: int, height: int) -> float:
    """Mean distance (thermal px) of the 4 thermal corners and H_true^-1 H_est applied to them."""
    c = frame_corners(width, height)
    return float(np.linalg.norm(apply_h(np.linalg.inv(H_true) @ H_est, c) - c, axis=1).mean())


def _norm_matrix(w: int, h: int) -> np.ndarray:
    """Full-res thermal px -> normalised coordinates (centre 0, unit = half the long side)."""
    s = (max(w, h) - 1) / 2.0
    return np.array([[1 / s, 0, -(w - 1) / 2 / s], [0, 1 / s, -(h - 1) / 2 / s], [0, 0, 1.0]])


def _scale_matrix(w: int, h: int, wl: int, hl: int) -> np.ndarray:
    """Full-res px -> level px of cv2.resize to (wl, hl) (pixel centres)."""
    sx, sy = wl / w, hl / h
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])


def _similarity_n(rot_deg: float, scale: float, tx: float = 0.0, ty: float = 0.0) -> np.ndarray:
    a = math.radians(rot_deg)
    c, s = scale * math.cos(a), scale * math.sin(a)
    return np.array([[c, -s, tx], [s, c, ty], [0, 0, 1.0]])


def _local_scale(M: np.ndarray, x: float, y: float) -> float:
    """sqrt |det| of the Jacobian of homography M at (x, y): output px per input px."""
    M = np.asarray(M, np.float64)
    d = M[2, 0] * x + M[2, 1] * y + M[2, 2]
    u = (M[0, 0] * x + M[0, 1] * y + M[0, 2]) / d
    v = (M[1, 0] * x + M[1, 1] * y + M[1, 2]) / d
    J = np.array([[M[0, 0] - u * M[2, 0], M[0, 1] - u * M[2, 1]], [M[1, 0] - v * M[2, 0], M[1, 1] - v * M[2, 1]]]) / d
    return float(math.sqrt(abs(np.linalg.det(J))))


def _project_model(G: np.ndarray, model: str) -> np.ndarray:
    """Closest member of `model` to the (normalised-coordinate) warp G (first-order)."""
    G = G / G[2, 2]
    if model == "homography":
        return G.copy()
    A = G.copy()
    A[2] = [0, 0, 1.0]
    if model == "affine":
        return A
    a = 0.5 * (A[0, 0] + A[1, 1])
    b = 0.5 * (A[1, 0] - A[0, 1])
    return np.array([[a, -b, A[0, 2]], [b, a, A[1, 2]], [0, 0, 1.0]])


def _delta_matrix(dp: np.ndarray, model: str) -> np.ndarray:
    if model == "similarity":
        tx, ty, a, b = dp
        return np.array([[1 + a, -b, tx], [b, 1 + a, ty], [0, 0, 1.0]])
    if model == "affine":
        tx, ty, a11, a12, a21, a22 = dp
        return np.array([[1 + a11, a12, tx], [a21, 1 + a22, ty], [0, 0, 1.0]])
    tx, ty, a11, a12, a21, a22, p1, p2 = dp
    return np.array([[1 + a11, a12, tx], [a21, 1 + a22, ty], [p1, p2, 1.0]])


# ------------------------------------------------------------------------------------------------
# the pair at one resolution
# ------------------------------------------------------------------------------------------------
class _Pair:
    """The thermal image (channels per level, cached) and the RGB image (reduced copies, cached), with their
    valid masks; resamples the RGB into a thermal level frame through a full-res homography."""

    def __init__(self, thermal, rgb, thermal_mask, rgb_mask, n_orient, sigma, eps_frac):
        self.t = _to_gray_f32(thermal)
        self.r = _to_gray_f32(rgb)
        self.h, self.w = self.t.shape
        self.rh, self.rw = self.r.shape
        tm = border_mask(thermal) if thermal_mask is None else np.asarray(thermal_mask, bool)
        rm = border_mask(rgb) if rgb_mask is None else np.asarray(rgb_mask, bool)
        if tm.shape != self.t.shape or rm.shape != self.r.shape:
            raise ValueError("a mask does not have the shape of its image")
        self.tm = tm.astype(np.float32)
        self.rm = rm.astype(np.float32)
        self.kw = dict(n_orient=n_orient, sigma=sigma, eps_frac=eps_frac)
        self.N = _norm_matrix(self.w, self.h)
        self._lv: dict = {}
        self._red: dict = {}

    def level(self, long_side: int) -> dict:
        """Thermal channels at a level whose long side is `long_side` px (at most the native size)."""
        f = min(1.0, long_side / max(self.w, self.h))
        wl, hl = max(8, round(self.w * f)), max(8, round(self.h * f))
        key = (wl, hl)
        if key not in self._lv:
            if (wl, hl) == (self.w, self.h):
                t, m = self.t, self.tm
            else:
                t = cv2.resize(self.t, (wl, hl), interpolation=cv2.INTER_AREA)
                m = cv2.resize(self.tm, (wl, hl), interpolation=cv2.INTER_AREA)
            ch = cfog_channels(t, **self.kw)
            er = int(math.ceil(2 * self.kw["sigma"] + 2))
            mk = cv2.erode((m > 0.999).astype(np.uint8), np.ones((2 * er + 1, 2 * er + 1), np.uint8)) > 0
            S = _scale_matrix(self.w, self.h, wl, hl)
            NL = self.N @ np.linalg.inv(S)  # level px -> normalised
            self._lv[key] = {"wl": wl, "hl": hl, "S": S, "NL": NL, "ch": ch, "mask": mk, "erode": er}
        return self._lv[key]

    def _reduced(self, factor: float):
        """RGB (and its mask) reduced by `factor` <= 1 with INTER_AREA, factor quantised to 2 % steps."""
        q = 1.0 if factor >= 0.98 else max(0.02, round(factor / 0.02) * 0.02)
        if q not in self._red:
            if q == 1.0:
                self._red[q] = (self.r, self.rm, np.eye(3))
            else:
                wr, hr = max(8, round(self.rw * q)), max(8, round(self.rh * q))
                self._red[q] = (cv2.resize(self.r, (wr, hr), interpolation=cv2.INTER_AREA),
                                cv2.resize(self.rm, (wr, hr), interpolation=cv2.INTER_AREA),
                                _scale_matrix(self.rw, self.rh, wr, hr))
        return self._red[q]

    def resample(self, H_full: np.ndarray, lv: dict, pad: int = 0):
        """RGB grey and valid mask resampled into the level frame (grown by `pad` px on each side) through
        H_full (thermal full-res px -> RGB px). Returns (grey (hl+2p, wl+2p), mask bool)."""
        wl, hl = lv["wl"], lv["hl"]
        T_pad = np.array([[1, 0, -pad], [0, 1, -pad], [0, 0, 1.0]])  # canvas px -> level px
        M = H_full @ np.linalg.inv(lv["S"]) @ T_pad  # canvas px -> RGB px
        sc = _local_scale(M, wl / 2 + pad, hl / 2 + pad)  # RGB px per canvas px
        img, msk, D = self._reduced(1.0 / sc if sc > 1.0 else 1.0)
        Md = D @ M
        size = (wl + 2 * pad, hl + 2 * pad)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        g = cv2.warpPerspective(img, Md, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
        m = cv2.warpPerspective(msk, Md, size, flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return g, m > 0.999


def _channels_and_mask(g: np.ndarray, m: np.ndarray, kw: dict, erode: int):
    ch = cfog_channels(g, **kw)
    mk = cv2.erode(m.astype(np.uint8), np.ones((2 * erode + 1, 2 * erode + 1), np.uint8)) > 0
    return ch, mk


def _ncc(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> float:
    """Correlation of two channel stacks over mask m: channels centred on their means over m, then one
    normalised inner product of the flattened stacks (every second pixel of images above 200k px)."""
    if a.shape[0] * a.shape[1] > 200_000:
        a, b, m = a[::2, ::2], b[::2, ::2], m[::2, ::2]
    if m.sum() < 50:
        return 0.0
    x = a[m]
    y = b[m]
    x = x - x.mean(0, dtype=np.float64).astype(np.float32)
    y = y - y.mean(0, dtype=np.float64).astype(np.float32)
    d = math.sqrt(float(np.vdot(x, x)) * float(np.vdot(y, y)))
    return float(np.vdot(x, y) / d) if d > 0 else 0.0


# ------------------------------------------------------------------------------------------------
# coarse search: grid of rotation x scale, translation by masked FFT correlation
# ------------------------------------------------------------------------------------------------
class _ShiftScorer:
    """Masked FFT correlation of the thermal channels of one level with the RGB channels resampled through
    H_base onto a padded canvas: for a (rotation, scale) about the image centre, a map of scores over every
    integer shift of +-pad level px.

    The RGB is resampled once, onto a canvas wide enough for every rotation up to `rmax_deg`, scale up to
    `smax` and shift; each (rotation, scale) warps that channel stack (an affine warp of the channels, whose
    orientation axis is shifted by the rotation). A score is the correlation normalised by the overlap and by
    the RGB channel energy inside it; shifts whose overlap is below `min_overlap` of the thermal mask are -inf."""

    def __init__(self, pair: _Pair, H_base: np.ndarray, long_side: int, shift_frac: float, rmax_deg: float,
                 smax: float, min_overlap: float = 0.5):
        from scipy import fft as sfft

        self.sfft = sfft
        self.pair = pair
        self.lv = lv = pair.level(long_side)
        wl, hl = lv["wl"], lv["hl"]
        self.pad = pad = int(math.ceil(shift_frac * max(wl, hl))) + 2
        rmax = math.radians(rmax_deg)
        half = 0.5 * math.hypot(wl, hl)
        self.pad0 = pad + int(math.ceil(half * (smax * (1 + rmax) - 1) + 0.5 * max(wl, hl) * (smax - 1))) + 4
        mT = lv["mask"].astype(np.float32)
        self.cnt = cnt = float(mT.sum())
        self.ok = cnt >= 50
        if not self.ok:
            return
        mu = (lv["ch"] * mT[:, :, None]).sum((0, 1)) / cnt
        Tz = (lv["ch"] - mu) * mT[:, :, None]
        self.Hc, self.Wc = hl + 2 * pad, wl + 2 * pad
        self.shape = (sfft.next_fast_len(self.Hc, real=True), sfft.next_fast_len(self.Wc, real=True))
        self.FT = np.conj(sfft.rfft2(np.moveaxis(Tz, 2, 0), s=self.shape, workers=1))
        self.FM = np.conj(sfft.rfft2(mT, s=self.shape, workers=1))
        self.Tn2 = float((Tz * Tz).sum())
        g0, m0 = pair.resample(H_base, lv, self.pad0)
        self.C0, M0 = _channels_and_mask(g0, m0, pair.kw, lv["erode"])
        self.M0 = M0.astype(np.float32)
        self.min_overlap = min_overlap

    def affine(self, G: np.ndarray) -> np.ndarray:
        """2x3 map from canvas px to the resampled-RGB canvas px for the normalised similarity G."""
        Tp = lambda p: np.array([[1, 0, p], [0, 1, p], [0, 0, 1.0]])  # noqa: E731
        NL = self.lv["NL"]
        return (Tp(self.pad0) @ np.linalg.inv(NL) @ G @ NL @ Tp(-self.pad))[:2]

    def scores(self, rot: float, sc: float) -> np.ndarray | None:
        """(2 pad + 1, 2 pad + 1) scores; entry (pad + dy, pad + dx) is thermal level px x against resampled RGB
        level px x + (dx, dy). None when the rotated RGB covers too little."""
        if not self.ok:
            return None
        sfft, shape, n = self.sfft, self.shape, self.pair.kw["n_orient"]
        A = self.affine(_similarity_n(float(rot), float(sc)))
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        ch = cv2.warpAffine(self.C0, A, (self.Wc, self.Hc), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        mf = (cv2.warpAffine(self.M0, A, (self.Wc, self.Hc), flags=flags, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=0) > 0.999).astype(np.float32)
        ch = _shift_orient(ch, float(rot) / (180.0 / n))
        nr = float(mf.sum())
        if nr < 50:
            return None
        W = 2 * self.pad + 1
        muR = (ch * mf[:, :, None]).sum((0, 1)) / nr
        Rz = (ch - muR) * mf[:, :, None]
        FR = sfft.rfft2(np.moveaxis(Rz, 2, 0), s=shape, workers=1)
        num = sfft.irfft2((self.FT * FR).sum(0), s=shape, workers=1)[:W, :W]
        ov = sfft.irfft2(self.FM * sfft.rfft2(mf, s=shape, workers=1), s=shape, workers=1)[:W, :W]
        e2 = sfft.irfft2(self.FM * sfft.rfft2((Rz * Rz).sum(2), s=shape, workers=1), s=shape, workers=1)[:W, :W]
        ok = ov >= self.min_overlap * self.cnt
        return np.where(ok, num / np.sqrt(np.maximum(e2, 1e-9) * self.Tn2 * np.maximum(ov, 1.0) / self.cnt), -np.inf)


def _peak_evidence(pair: _Pair, H: np.ndarray, long_side: int = 240, shift_frac: float = 0.06,
                  exclude_px: int = 3) -> dict:
    """How distinct the alignment at H is from its shifted neighbours, scale-free across scenes.

    The correlation map over every integer shift of +-`shift_frac` of the long side at a `long_side` level:
    `peak` is the best score within 1 level px of H; `second` the best score farther than `exclude_px`;
    `z` = (peak - median) / (1.4826 MAD) of the scores outside the exclusion disc; `ratio` = second / peak
    (1: a shifted alignment fits as well, no evidence for this one)."""
    sc = _ShiftScorer(pair, H, long_side, shift_frac, 0.0, 1.0)
    S = sc.scores(0.0, 1.0)
    nan = {"peak": math.nan, "second": math.nan, "z": math.nan, "ratio": math.nan}
    if S is None:
        return nan
    p = sc.pad
    yy, xx = np.mgrid[-p:p + 1, -p:p + 1]
    r2 = xx * xx + yy * yy
    fin = np.isfinite(S)
    near = fin & (r2 <= 2)
    far = fin & (r2 > exclude_px * exclude_px)
    if not near.any() or far.sum() < 20:
        return nan
    peak = float(S[near].max())
    out = S[far]
    med = float(np.median(out))
    mad = 1.4826 * float(np.median(np.abs(out - med)))
    second = float(out.max())
    return {"peak": peak, "second": second, "z": (peak - med) / mad if mad > 0 else math.inf,
            "ratio": second / peak if peak > 0 else math.inf}


def _coarse_search(pair: _Pair, H_base: np.ndarray, rots, scales, shift_frac: float, long_side: int,
                   top_k: int, min_overlap: float = 0.5) -> list[tuple[float, np.ndarray]]:
    """Candidates (score, G), G a normalised-coordinate similarity with H = H_base N^-1 G N, best first:
    for each (rotation, scale) of the grid, the translation at the peak of the `_ShiftScorer` map."""
    sc_ = _ShiftScorer(pair, H_base, long_side, shift_frac, max(abs(float(r)) for r in rots), float(max(scales)),
                       min_overlap)
    if not sc_.ok:
        return []
    pad, NL = sc_.pad, sc_.lv["NL"]
    wl, hl = sc_.lv["wl"], sc_.lv["hl"]
    NLi = np.linalg.inv(NL)
    W = 2 * pad + 1
    cands = []
    for rot in rots:
        for sc in scales:
            score = sc_.scores(float(rot), float(sc))
            if score is None:
                continue
            iy, ix = np.unravel_index(int(np.argmax(score)), score.shape)
            best = float(score[iy, ix])
            if not np.isfinite(best):
                continue
            dx = dy = 0.0  # sub-pixel peak by a parabola through the neighbours
            if 0 < ix < W - 1 and np.isfinite(score[iy, ix - 1]) and np.isfinite(score[iy, ix + 1]):
                den = score[iy, ix - 1] - 2 * best + score[iy, ix + 1]
                dx = 0.5 * (score[iy, ix - 1] - score[iy, ix + 1]) / den if den < 0 else 0.0
            if 0 < iy < W - 1 and np.isfinite(score[iy - 1, ix]) and np.isfinite(score[iy + 1, ix]):
                den = score[iy - 1, ix] - 2 * best + score[iy + 1, ix]
                dy = 0.5 * (score[iy - 1, ix] - score[iy + 1, ix]) / den if den < 0 else 0.0
            # thermal level px x matches canvas px x + t + pad, i.e. level px x + t of the resampled RGB
            Tl = np.array([[1, 0, ix - pad + dx], [0, 1, iy - pad + dy], [0, 0, 1.0]])
            cands.append((best, _similarity_n(float(rot), float(sc)) @ NL @ Tl @ NLi))
    cands.sort(key=lambda c: -c[0])
    out: list[tuple[float, np.ndarray]] = []
    cpts = frame_corners(wl, hl)
    for s_, G in cands:
        # non-maximum suppression: a candidate is new if its corners differ from every kept one by > 3 px
        q = apply_h(NLi @ G @ NL, cpts)
        if all(np.linalg.norm(q - apply_h(NLi @ G2 @ NL, cpts), axis=1).mean() > 3.0 for _, G2 in out):
            out.append((s_, G))
        if len(out) >= top_k:
            break
    return out


# ------------------------------------------------------------------------------------------------
# refinement: inverse-compositional Gauss-Newton with Cauchy IRLS
# ------------------------------------------------------------------------------------------------
def _template(lv: dict, max_samples: int, rng_seed: int = 0) -> dict:
    """Sample points of the thermal level and their steepest-descent images (cached in lv)."""
    key = ("tpl", max_samples)
    if key in lv:
        return lv[key]
    ch, mk = lv["ch"], lv["mask"]
    gx = cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    energy = (gx * gx + gy * gy).sum(2)
    ys, xs = np.nonzero(mk)
    if len(xs) > max_samples:
        # keep the more informative half of the pixels, then a seeded subsample of them
        e = energy[ys, xs]
        thr = np.partition(e, len(e) // 2)[len(e) // 2]
        sel = np.flatnonzero(e >= thr)
        if len(sel) > max_samples:
            keep = np.random.default_rng(rng_seed).random(len(sel)) < max_samples / len(sel)
            sel = sel[keep]
        ys, xs = ys[sel], xs[sel]
    NL = lv["NL"]
    k = 1.0 / NL[0, 0]  # level px per normalised unit
    u = NL[0, 0] * xs + NL[0, 2]
    v = NL[1, 1] * ys + NL[1, 2]
    T = ch[ys, xs]  # (N, C)
    Gx = gx[ys, xs] * k
    Gy = gy[ys, xs] * k
    one, zero = np.ones_like(u), np.zeros_like(u)
    Ju = np.stack([one, zero, u, v, zero, zero, -u * u, -u * v], 1)  # homography order
    Jv = np.stack([zero, one, zero, zero, u, v, -u * v, -v * v], 1)
    SD = Gx[:, :, None] * Ju[:, None, :].astype(np.float32) + Gy[:, :, None] * Jv[:, None, :].astype(np.float32)
    # similarity (tx, ty, a, b): du = tx + a u - b v ; dv = ty + b u + a v
    Su = np.stack([one, zero, u, -v], 1)
    Sv = np.stack([zero, one, v, u], 1)
    SDs = Gx[:, :, None] * Su[:, None, :].astype(np.float32) + Gy[:, :, None] * Sv[:, None, :].astype(np.float32)
    sds = {"homography": SD, "affine": np.ascontiguousarray(SD[:, :, :6]), "similarity": SDs}
    # per-pixel Gauss-Newton Hessians sum_c SD_c SD_c^T: the weighted normal matrix is one tensordot
    hess = {m: np.einsum("ncp,ncq->npq", x, x, optimize=True).reshape(len(u), -1) for m, x in sds.items()}
    out = {"xs": xs, "ys": ys, "u": u, "v": v, "T": T, "SD": sds, "Q": hess}
    lv[key] = out
    return out


def _ic_refine(lv: dict, R: np.ndarray, Rm: np.ndarray, tpl: dict, model: str, G_base_n: np.ndarray,
               persp_ref: np.ndarray, ridge: float, iters: int, tol_px: float):
    """Estimate D (normalised coords) with R(N_L^-1 D u) ~ T(u), R resampled through G_base.
    Returns (D, robust cost, median residual, n valid)."""
    NL = lv["NL"]
    NLi = np.linalg.inv(NL)
    u, v, T = tpl["u"], tpl["v"], tpl["T"]
    SD = tpl["SD"][model]
    P = SD.shape[2]
    SDf = SD.reshape(-1, P)
    Q = tpl["Q"][model]
    k = 1.0 / NL[0, 0]
    D = np.eye(3)
    uv1 = np.stack([u, v, np.ones_like(u)], 0)
    cost, med, nval = math.inf, math.inf, 0
    sig2 = None
    for _ in range(iters):
        q = NLi @ D @ uv1
        mx = (q[0] / q[2]).astype(np.float32)[None]
        my = (q[1] / q[2]).astype(np.float32)[None]
        Iw = cv2.remap(R, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0]
        vm = cv2.remap(Rm, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0] > 0.999
        nval = int(vm.sum())
        if nval < 3 * P + 20:
            return D, math.inf, math.inf, nval
        e = Iw - T  # (N, C)
        r2 = (e * e).sum(1)
        if sig2 is None:
            sig2 = max(float(np.median(r2[vm])), 1e-8)
        w = (vm / (1.0 + r2 / sig2)).astype(np.float32)
        cost = float((np.log1p(r2[vm] / sig2)).mean())
        med = float(np.sqrt(np.median(r2[vm])))
        sw = float(w.sum())
        A = (w @ Q).reshape(P, P) / sw
        b = SDf.T @ (e * w[:, None]).reshape(-1) / sw
        if model == "homography" and ridge > 0:
            G_tot = G_base_n @ D
            G_tot = G_tot / G_tot[2, 2]
            p_tot = G_tot[2, :2] - persp_ref
            # ridge relative to the data curvature of the perspective terms (level-independent)
            lam = ridge * float(np.mean(np.diag(A)[6:]))
            A[6:, 6:] += lam * np.eye(2)
            b[6:] += lam * p_tot
        try:
            dp = np.linalg.solve(A.astype(np.float64) + 1e-9 * np.eye(P), b.astype(np.float64))
        except np.linalg.LinAlgError:
            return D, math.inf, math.inf, nval
        Dd = _delta_matrix(dp, model)
        D = D @ np.linalg.inv(Dd)
        D = D / D[2, 2]
        step = np.abs(dp[:2]).max() * k + (np.abs(dp[2:6]).max() * k if P > 4 else np.abs(dp[2:4]).max() * k)
        if step < tol_px:
            break
    return D, cost, med, nval


@dataclass
class DenseResult:
    H: np.ndarray
    accepted: bool
    confidence: str
    model: str
    mode: str
    corr: float
    corr_prior: float | None
    gain: float | None
    residual: float | None
    correction_px: float
    peak_ratio: float | None = None
    peak_z: float | None = None
    reasons: list = field(default_factory=list)
    seconds: float = 0.0
    H_prior: np.ndarray | None = None
    H_candidate: np.ndarray | None = None
    models: dict = field(default_factory=dict)

    def step_record(self) -> dict:
        """The fields a calibration step records for this result (extrinsics.json `steps`)."""
        return {k: getattr(self, k) for k in ("accepted", "confidence", "model", "corr", "gain", "peak_ratio",
                                              "correction_px", "residual", "reasons")}

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("H", "H_prior", "H_candidate"):
            d[k] = None if getattr(self, k) is None else np.asarray(getattr(self, k)).tolist()
        return d


def _refine_levels(pair: _Pair, H_base: np.ndarray, G0: np.ndarray, levels, model: str, persp_ref: np.ndarray,
                   ridge: float, max_samples: int, iters: int) -> tuple[np.ndarray, float, float]:
    """Refine G (normalised coords, H = H_base N^-1 G N) through `levels` with one model.
    Returns (G, robust cost at the last level, median residual)."""
    Ninv = np.linalg.inv(pair.N)
    G = _project_model(G0, model) if model != "homography" else G0.copy()
    cost = med = math.inf
    for ls in levels:
        lv = pair.level(ls)
        g, m = pair.resample(H_base @ Ninv @ G @ pair.N, lv)
        R, Rm = _channels_and_mask(g, m, pair.kw, lv["erode"])
        tpl = _template(lv, max_samples)
        D, cost, med, _ = _ic_refine(lv, R, Rm.astype(np.float32), tpl, model, G, persp_ref, ridge, iters, 0.01)
        if not np.isfinite(cost):
            return G, math.inf, math.inf
        G = G @ D
        G = G / G[2, 2]
    return G, cost, med


def _score(pair: _Pair, H: np.ndarray, long_side: int) -> float:
    lv = pair.level(long_side)
    g, m = pair.resample(H, lv)
    R, Rm = _channels_and_mask(g, m, pair.kw, lv["erode"])
    return _ncc(lv["ch"], R, lv["mask"] & Rm)


def _final_costs(pair: _Pair, H_base: np.ndarray, Gs: dict, long_side: int, max_samples: int) -> dict:
    """Robust cost of each model's solution on one common set of samples with one common scale."""
    lv = pair.level(long_side)
    tpl = _template(lv, max_samples)
    Ninv = np.linalg.inv(pair.N)
    uv1 = np.stack([tpl["u"], tpl["v"], np.ones_like(tpl["u"])], 0)
    # resample once through the homography solution; the other models are evaluated by remapping
    errs = {}
    ref = next(iter(Gs.values()))
    g, m = pair.resample(H_base @ Ninv @ ref @ pair.N, lv)
    R, Rm = _channels_and_mask(g, m, pair.kw, lv["erode"])
    NLi = np.linalg.inv(lv["NL"])
    valid = None
    for name, G in Gs.items():
        D = np.linalg.inv(ref) @ G
        q = NLi @ D @ uv1
        mx = (q[0] / q[2]).astype(np.float32)[None]
        my = (q[1] / q[2]).astype(np.float32)[None]
        Iw = cv2.remap(R, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0]
        vm = cv2.remap(Rm.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderValue=0)[0] > 0.999
        valid = vm if valid is None else valid & vm
        errs[name] = ((Iw - tpl["T"]) ** 2).sum(1)
    if valid is None or valid.sum() < 50:
        return {n: math.inf for n in Gs}
    sig2 = max(float(np.median(errs[next(iter(errs))][valid])), 1e-8)
    return {n: float(np.log1p(e[valid] / sig2).mean()) for n, e in errs.items()}


def register_dense(thermal: np.ndarray, rgb: np.ndarray, prior_H: np.ndarray | None = None, *,
                   nominal_scale: float | None = None, thermal_mask: np.ndarray | None = None,
                   rgb_mask: np.ndarray | None = None, models: tuple[str, ...] = MODELS,
                   model_penalty: float = 0.004, ridge: float = 0.01,
                   min_corr: float = MIN_CORR, min_gain: float = MIN_GAIN,
                   min_corr_distinct: float = MIN_CORR_DISTINCT, max_peak_ratio: float = MAX_PEAK_RATIO,
                   prior_range: tuple[float, float, float] = (1.0, 0.03, 0.04),
                   generic_range: tuple[float, float, float] = (7.0, 0.12, 0.12),
                   coarse_px: int = 160, levels: tuple[int, ...] = (240, 320, 480, 640), top_k: int = 3,
                   max_samples: int = 12000, iters: int = 12, n_orient: int = 9, sigma: float = 1.0,
                   eps_frac: float = 0.1) -> DenseResult:
    """Register a thermal frame to an RGB image on CFOG channels.

    thermal: (h, w) grey (uint8, or radiometric: stretched 1-99 %); rgb: (H, W, 3) BGR or grey, any size.
    prior_H: (3, 3) thermal px -> rgb px (the rig's calibrated homography, already for this RGB's size); None:
    the wide generic search from `nominal_scale` (RGB px per thermal px, default: the ratio of the image
    widths) about the image centres. thermal_mask / rgb_mask: optional valid-pixel masks (default: black
    borders found by `border_mask`). prior_range: (deg, scale fraction, shift fraction of the long side)
    searched around a prior; generic_range: the same without one.
    The correction is accepted when corr >= min_corr, or corr >= min_corr_distinct and its peak ratio (the
    best correlation more than 3 px away at the 240 px level, over the solution's) <= max_peak_ratio,
    and, with a prior, corr - corr_prior >= min_gain; otherwise H is the prior (with a prior) and confidence
    "low"."""
    t0 = time.perf_counter()
    for m in models:
        if m not in MODELS:
            raise ValueError(f"unknown model {m!r}; allowed: {', '.join(MODELS)}")
    pair = _Pair(thermal, rgb, thermal_mask, rgb_mask, n_orient, sigma, eps_frac)
    w, h = pair.w, pair.h
    levels = tuple(sorted({min(ls, max(w, h)) for ls in levels}))
    coarse_px = min(coarse_px, max(w, h))
    has_prior = prior_H is not None
    if has_prior:
        H_base = np.asarray(prior_H, np.float64)
        if H_base.shape != (3, 3) or not np.all(np.isfinite(H_base)):
            raise ValueError("prior_H must be a finite 3x3 matrix")
        H_base = H_base / H_base[2, 2]
        deg, sfrac, shift = prior_range
        rots = np.linspace(-deg, deg, 5) if deg > 0 else [0.0]
        scales = np.exp(np.linspace(math.log(1 - sfrac), math.log(1 + sfrac), 5)) if sfrac > 0 else [1.0]
        search_px = max(coarse_px, min(240, max(w, h)))
    else:
        f = nominal_scale if nominal_scale is not None else pair.rw / w
        cxr, cyr = (pair.rw - 1) / 2, (pair.rh - 1) / 2
        H_base = np.array([[f, 0, cxr - f * (w - 1) / 2], [0, f, cyr - f * (h - 1) / 2], [0, 0, 1.0]])
        deg, sfrac, shift = generic_range
        rots = np.arange(-deg, deg + 1e-9, 1.4)
        scales = np.exp(np.linspace(math.log(1 - sfrac), math.log(1 + sfrac), 7))
        search_px = coarse_px
    Ninv = np.linalg.inv(pair.N)
    to_H = lambda G: (H_base @ Ninv @ G @ pair.N) / (H_base @ Ninv @ G @ pair.N)[2, 2]  # noqa: E731
    cands = _coarse_search(pair, H_base, rots, scales, shift, search_px, top_k)
    if has_prior:
        cands = [(math.nan, np.eye(3))] + cands  # the prior itself is always a candidate
    if not cands:
        cands = [(math.nan, np.eye(3))]
    persp_ref = np.zeros(2)
    # candidates through the coarse levels (affine), the best by channel correlation goes on
    coarse_levels = [ls for ls in levels if ls <= 320] or [levels[0]]
    fine_levels = [ls for ls in levels if ls > 320]
    best = None
    for _s, G0 in cands:
        G, cost, _ = _refine_levels(pair, H_base, G0, coarse_levels, "affine", persp_ref, ridge, max_samples, iters)
        if not np.isfinite(cost):
            continue
        c = _score(pair, to_H(G), coarse_levels[-1])
        if best is None or c > best[0]:
            best = (c, G)
    reasons: list[str] = []
    H_prior_out = H_base if has_prior else None
    last = levels[-1]
    corr_prior = _score(pair, H_base, last) if has_prior else None
    if best is None:
        H = H_base
        res = DenseResult(H=H, accepted=False, confidence="low", model="none", mode="prior" if has_prior else "generic",
                          corr=corr_prior or 0.0, corr_prior=corr_prior, gain=0.0 if has_prior else None,
                          residual=None, correction_px=0.0, reasons=["no candidate could be refined"],
                          seconds=time.perf_counter() - t0, H_prior=H_prior_out)
        return res
    Gc = best[1]
    sols, costs, meds = {}, {}, {}
    for m in models:
        G, cost, med = _refine_levels(pair, H_base, Gc, fine_levels or [last], m, persp_ref, ridge, max_samples, iters)
        if np.isfinite(cost):
            sols[m], meds[m] = G, med
    if not sols:
        reasons.append("refinement diverged")
        H, model, med, corr = H_base, "none", math.inf, corr_prior or 0.0
    else:
        costs = _final_costs(pair, H_base, sols, last, max_samples)
        pen = {m: costs[m] * (1.0 + model_penalty * _NPARAM[m]) for m in sols}
        model = min(pen, key=pen.get)
        H = to_H(sols[model])
        med = meds[model]
        corr = _score(pair, H, last)
    gain = (corr - corr_prior) if has_prior else None
    # corner shift of the correction in thermal px (through the prior's inverse, in the thermal frame)
    corr_px = corner_error(H, H_base, w, h) if has_prior else 0.0
    accepted = model != "none"
    ev = _peak_evidence(pair, H) if accepted else {"ratio": math.nan, "z": math.nan}
    if accepted and corr < min_corr and (corr < min_corr_distinct or not ev["ratio"] <= max_peak_ratio):
        accepted = False
        reasons.append(f"channel correlation {corr:.3f} < {min_corr:g}, and not a distinct peak (corr >= "
                       f"{min_corr_distinct:g} with peak ratio {ev['ratio']:.3f} <= {max_peak_ratio:g})")
    if accepted and has_prior and gain < min_gain:
        accepted = False
        reasons.append(f"gain over the prior {gain:+.3f} < {min_gain:g}")
    H_out = H if (accepted or not has_prior) else H_base
    return DenseResult(H=H_out / H_out[2, 2], accepted=bool(accepted), confidence="high" if accepted else "low",
                       model=model, mode="prior" if has_prior else "generic", corr=float(corr),
                       corr_prior=None if corr_prior is None else float(corr_prior),
                       gain=None if gain is None else float(gain),
                       residual=float(med) if np.isfinite(med) else None,
                       correction_px=float(corr_px),
                       peak_ratio=float(ev["ratio"]) if np.isfinite(ev["ratio"]) else None,
                       peak_z=float(ev["z"]) if np.isfinite(ev["z"]) else None,
                       reasons=reasons, seconds=time.perf_counter() - t0,
                       H_prior=H_prior_out, H_candidate=H / H[2, 2],
                       models={m: {"cost": float(costs.get(m, math.inf))} for m in sols})


# ------------------------------------------------------------------------------------------------
# several pairs of one rig
# ------------------------------------------------------------------------------------------------
@dataclass
class PooledResult:
    H: np.ndarray
    accepted: bool
    confidence: str
    n_used: int
    used: list
    residual_px: float | None
    pairs: list
    reasons: list = field(default_factory=list)
    H_prior: np.ndarray | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["H"] = np.asarray(self.H).tolist()
        d["H_prior"] = None if self.H_prior is None else np.asarray(self.H_prior).tolist()
        return d


def _fit_h_to_maps(Hs: list[np.ndarray], w: int, h: int, n: int = 8) -> np.ndarray:
    """One least-squares homography through the maps of a grid of thermal points by every H of Hs."""
    g = np.stack(np.meshgrid(np.linspace(0, w - 1, n), np.linspace(0, h - 1, n)), -1).reshape(-1, 2)
    src = np.concatenate([g] * len(Hs))
    dst = np.concatenate([apply_h(H, g) for H in Hs])
    H, _ = cv2.findHomography(src, dst, 0)
    if H is None:
        raise ValueError("degenerate pooled fit")
    return H / H[2, 2]


def register_dense_pooled(pairs, prior_H=None, consensus_px: float = 2.0, **kw) -> PooledResult:
    """Register several (thermal, rgb) pairs of one rig (same thermal size, same RGB size) and pool them.

    Each pair goes through register_dense with the same keywords; prior_H is one (3, 3) prior for every pair
    or a list with one prior per pair (e.g. the nominal mount through each pair's poses). The accepted pairs are grouped by
    consensus: the largest group whose transforms lie within consensus_px (mean corner distance, thermal px)
    of one member (ties: the higher mean correlation); one least-squares homography through the transforms
    of that group. With no accepted pair the prior is kept (confidence "low"); without a prior either, the
    single result with the highest correlation is returned, flagged low. residual_px: median corner distance
    of the group's transforms from the pooled one."""
    if not pairs:
        raise ValueError("no pairs to register")
    priors = list(prior_H) if isinstance(prior_H, (list, tuple)) else [prior_H] * len(pairs)
    if len(priors) != len(pairs):
        raise ValueError(f"{len(priors)} priors for {len(pairs)} pairs")
    results = [register_dense(t, r, prior_H=p, **kw) for (t, r), p in zip(pairs, priors, strict=True)]
    h, w = _to_gray_f32(pairs[0][0]).shape
    recs = [{"accepted": r.accepted, "model": r.model, "corr": r.corr, "gain": r.gain,
             "correction_px": r.correction_px, "reasons": list(r.reasons), "seconds": r.seconds} for r in results]
    acc = [i for i, r in enumerate(results) if r.accepted]
    reasons: list[str] = []
    prior = None
    if priors[0] is not None:
        # the rig's prior for the pooled result: the (normalised) mean of the pair priors
        prior = np.mean([np.asarray(p, np.float64) / p[2][2] for p in priors], axis=0)
    if not acc:
        reasons.append("no pair passed the acceptance gate")
        if prior is not None:
            return PooledResult(H=prior, accepted=False, confidence="low", n_used=0, used=[], residual_px=None,
                                pairs=recs, reasons=reasons + ["rig prior kept"], H_prior=prior)
        best = max(range(len(results)), key=lambda i: results[i].corr)
        return PooledResult(H=results[best].H, accepted=False, confidence="low", n_used=0, used=[],
                            residual_px=None, pairs=recs, reasons=reasons + [f"best single pair {best}"],
                            H_prior=None)
    Hs = {i: results[i].H for i in acc}
    d = {i: {j: corner_error(Hs[j], Hs[i], w, h) for j in acc} for i in acc}
    support = {i: [j for j in acc if d[i][j] <= consensus_px] for i in acc}
    centre = max(acc, key=lambda i: (len(support[i]), np.mean([results[j].corr for j in support[i]])))
    group = support[centre]
    if len(group) < len(acc):
        reasons.append(f"consensus dropped {len(acc) - len(group)} pair(s) farther than {consensus_px:g} px")
    H = _fit_h_to_maps([Hs[j] for j in group], w, h)
    res = [corner_error(Hs[j], H, w, h) for j in group]
    for j in acc:
        recs[j]["pooled_dev_px"] = corner_error(Hs[j], H, w, h)
        recs[j]["in_consensus"] = j in group
    single = len(group) == 1 and len(pairs) > 1
    if single:
        reasons.append("only one pair supports the pooled transform")
    return PooledResult(H=H, accepted=True, confidence="low" if single else "high", n_used=len(group), used=group,
                        residual_px=float(np.median(res)), pairs=recs, reasons=reasons, H_prior=prior)
