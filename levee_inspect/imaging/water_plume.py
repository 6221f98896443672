"""Flight-level water plumes: groundwater or seep water entering a river, a pond or floodwater
from the bank, seen as a large, diffuse patch of water warmer (winter) or colder (summer) than
the water body's own level. The spot detector (DNA-Net on single frames) answers to compact
blobs of 0.01-1 m2; a plume is tens to hundreds of m2 with a gradient of a few grey levels per
metre, so it is found here on a flight-level mosaic instead (issue 16, docs/devils_river.md).

Public API
----------
PlumeConfig                                   the `plume` stage's settings (configs/base.yaml)
work_grid(bounds, cell_m) -> OrthoGrid        the coarse working grid over the ortho mosaic's bounds
ground_on_grid(dsm, grid) -> (z (rows, cols) float32, z_lo, z_hi, z_med)
    the DSM at the working grid's cell centres and the DSM's height range and median
sample_frames(grid, z, cam, frames, z_lo, z_hi, z_med, boresight_rotvec_deg=None) -> [FrameSamples]
    every frame (center_w, R_wc, image) through the thermal camera's own pose, with the ortho
    stage's boresight correction when it fitted one (the same poses as the mosaic), windowed to
    the grid cells it can see, sampled with sample_frame
sample_frame(grid, z, view, image, gsd_m) -> FrameSamples
    every grid cell the frame sees (inverse mapping as in geometry/ortho.py), with the frame's
    value there (box-averaged to the cell) and the off-nadir tan^2
level_offsets(samples, min_overlap=50, ridge=1e-3) -> (offsets (n,), info)
    per-frame additive offsets of non-radiometric frames, least squares over the median
    differences in the overlaps (mean offset 0)
compose(grid, samples, offsets=None) -> (values (rows, cols) float32 NaN = unseen, winner int32 -1)
    nadir-most mosaic of the (levelled) samples
local_std(values, cell_m, window_m) -> (rows, cols) float32
water_from_thermal(values, cell_m, cfg) -> (mask, info)
    the water body of a flight without LiDAR water evidence: the large smooth low-texture region
water_from_dem(z, values, cell_m, cfg) -> (mask, info)
    cells within cfg.dem_band_m of the DEM's low level, smooth and connected
water_from_lidar(water_cells) -> (mask, info)
    LiDAR water cells (voids, class 9, dark / sparse returns) resampled onto the grid, cleaned
select_water(cfg, rasters, surface, grid, z, values, covered) -> (mask, info)
    the water mask by cfg.water_source (rule 3; a source without evidence falls through to the
    next, said in info["tried_first"]), info with the water's level median and spread
find_plumes(values, water, cell_m, polarity, cfg) -> (labels int32, [dict])
    the plumes and their statistics (see find_plumes)
outline_cells(mask) -> (N, 2) float (row, col) of the component's simplified outer contour
frames_seen(cells, samples, winner) -> (frames [(index, share)], best index)
area_records(found, labels, grid, z, z_med, samples, winner, stems, crs_wkt, water_source, cfg, kind)
    -> [dict]  one plumes.json area record per plume of find_plumes (io/artifacts/plume.py):
    outline in the flight CRS and WGS84, point, statistics, frames, urgency

Rule (defaults in PlumeConfig):
  1. Working grid: the ortho mosaic's bounds at cell_m (10 cm: a plume of a few m2 is hundreds
     of cells, a 500 m levee stays under a few M cells). Each frame is box-averaged to the cell
     and mapped through its pose onto the DSM; the nadir-most frame wins a cell.
  2. Non-radiometric frames (relative units) drift in offset from frame to frame (AGC / flat-
     field corrections); the offsets are levelled first: o_i - o_j = median(v_i - v_j) over the
     cells both frames see, least squares with sum(o) = 0 (`level: auto` = only for relative
     flights; radiometric frames keep their deg C).
  3. Water: LiDAR water cells when the flight has them; else a DEM's low area when the
     surface is a DEM; else the thermal rule: local std over smooth_window_m below smooth_ratio x
     the median local std of the covered mosaic, closed over close_m, components of at least
     min_water_m2.
  4. Plume: the water's level is its local median (background_m window, water_background) and
     its spread 1.4826 x the MAD of the water about it; the water values are averaged over
     plume_smooth_m (water cells only); a plume is a connected set of water cells
     whose averaged excess (warm: value - level, cold: level - value) is above k_sigma x spread
     (and whose own 3 x 3 cell excess is too: the average's blur does not widen the outline),
     of at least min_area_m2, reaching within bank_m of the bank (covered land next to the water:
     a seep enters from the bank). Score = the integrated excess, sum of excess / spread x cell
     area (sigma m2); rank 1 = largest score.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.geometry.ortho import OrthoGrid


class PlumeConfig(StageConfig):
    enabled: bool = Field(True, description="find flight-level water plumes (off: the stage writes no area)")
    polarity: Literal["auto", "warm", "cold", "both"] = Field(
        "auto", description="auto: the polarity enhance used (its config, else the polarity stage's decision); "
                            "warm: plumes warmer than the water (winter), cold: colder (summer); both: either")
    cell_m: float = Field(0.10, gt=0.005, le=2.0, description="working grid cell (m), at least the mosaic cell")
    level: Literal["auto", "on", "off"] = Field(
        "auto", description="per-frame offset levelling; auto: only for non-radiometric (relative) flights")
    min_overlap_cells: int = Field(50, ge=5, description="levelling: frame pairs sharing fewer cells are ignored")
    water_source: Literal["auto", "lidar", "dem", "thermal"] = Field(
        "auto", description="auto: LiDAR water cells if any, else a DEM's low area, else the thermal rule")
    lidar_window_m: float = Field(5.0, gt=0, description="LiDAR water: window of the local median (as polarity)")
    lidar_ratio: float = Field(0.4, gt=0, lt=1, description="LiDAR water: intensity / returns below this x it")
    dem_band_m: float = Field(0.5, gt=0, description="DEM water: cells within this height of the DEM's 2nd percentile")
    smooth_window_m: float = Field(0.5, gt=0, description="thermal water: window of the local std (texture)")
    smooth_ratio: float = Field(0.35, gt=0, le=1, description="thermal water: local std below this x its median")
    close_m: float = Field(1.0, ge=0, description="water mask: closing (fills the plume's wisps and seams)")
    min_water_m2: float = Field(50.0, ge=0, description="water mask: smallest water body kept")
    background_m: float = Field(20.0, ge=0, description="plume: the water's level is its median over this window "
                                                        "(m; 0: one level for the whole water body)")
    plume_smooth_m: float = Field(1.0, gt=0, description="plume: mean of the water values over this window")
    k_sigma: float = Field(3.0, gt=0, description="plume: excess over the water level above k_sigma x its spread")
    min_area_m2: float = Field(5.0, gt=0, description="plume: smallest area")
    bank_m: float = Field(1.0, ge=0, description="plume: must reach within this distance of the bank")
    high_area_m2: float = Field(50.0, gt=0, description="urgency high from this area (m2), else medium")
    max_areas: int = Field(20, ge=1, description="most plume areas reported (by score)")


@dataclass
class FrameSamples:
    """One frame on the working grid: flat cell indices (sorted), values, off-nadir tan^2."""

    idx: np.ndarray
    val: np.ndarray
    tan2: np.ndarray


def work_grid(bounds, cell_m: float) -> OrthoGrid:
    return OrthoGrid.for_bounds(bounds, cell_m)


def ground_on_grid(dsm, grid: OrthoGrid) -> tuple[np.ndarray, float, float, float]:
    """(z: the DSM (a geometry.rasters.Raster) bilinear at the grid's cell centres, the DSM's
    lowest, highest and median finite height)."""
    from levee_inspect.geometry.ortho import resample_to_grid

    z = resample_to_grid(dsm, grid, "bilinear")
    st = dsm.finite_stats()
    z_lo, z_hi, z_med = float(st[0]), float(st[1]), float(st[2]) if len(st) > 2 else float(np.nanmedian(z))
    return z, z_lo, z_hi, z_med


def _no_samples() -> FrameSamples:
    return FrameSamples(np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.float32))


def sample_frames(grid: OrthoGrid, z: np.ndarray, cam, frames, z_lo: float, z_hi: float, z_med: float,
                  boresight_rotvec_deg=None, margin_m: float = 0.5) -> list[FrameSamples]:
    """One FrameSamples per frame of `frames`, an iterable of (center_w (3,), R_wc (3, 3), image)
    (read lazily: one image is held at a time). The pose is the thermal camera's own, R_wc @ R_b
    with R_b the ortho stage's boresight correction (rotation vector in degrees; None: none), so
    the cells are the ones the mosaic put the frame on; the frame is sampled inside the grid
    window it can see between z_lo and z_hi (geometry.ortho.frame_window, margin_m), with its
    ground sample distance at the DSM's median height z_med. A frame that sees no cell gets
    empty samples."""
    import cv2

    from levee_inspect.geometry.ortho import ThermalPoseView, frame_window
    from levee_inspect.geometry.pose import CameraPose

    rv = [0.0, 0.0, 0.0] if boresight_rotvec_deg is None else boresight_rotvec_deg
    R_b = cv2.Rodrigues(np.deg2rad(np.asarray(rv, float)))[0]
    out = []
    for center_w, R_wc, img in frames:
        view = ThermalPoseView(cam, CameraPose(np.asarray(center_w), np.asarray(R_wc) @ R_b))
        gsd = max(float(center_w[2]) - z_med, 0.1) / float(cam.fx)
        win = frame_window(view, cam, grid, z_lo, z_hi, margin_m)
        out.append(sample_frame(grid, z, view, img, gsd, win) if win is not None else _no_samples())
    return out


def _box_nan(image: np.ndarray, k: int) -> np.ndarray:
    """Box mean of a float image over k x k pixels, NaN pixels left out (NaN where all are)."""
    import cv2

    img = np.asarray(image, dtype=np.float32)
    if k <= 1:
        return img
    ok = np.isfinite(img).astype(np.float32)
    s = cv2.blur(np.where(ok > 0, img, 0).astype(np.float32), (k, k), borderType=cv2.BORDER_REPLICATE)
    n = cv2.blur(ok, (k, k), borderType=cv2.BORDER_REPLICATE)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.5, s / np.maximum(n, 1e-6), np.nan).astype(np.float32)


def sample_frame(grid: OrthoGrid, z: np.ndarray, view, image: np.ndarray, gsd_m: float,
                 window=None) -> FrameSamples:
    """The grid cells the frame sees (window: (r0, r1, c0, c1) or None = the whole grid)."""
    import cv2

    r0, r1, c0, c1 = window if window is not None else (0, grid.rows, 0, grid.cols)
    c = view.center_w
    zz = np.asarray(z[r0:r1, c0:c1], dtype=np.float32)
    dx = grid.x0 + (np.arange(c0, c1, dtype=np.float64) + 0.5) * grid.cell_m - c[0]
    dy = grid.y0 - (np.arange(r0, r1, dtype=np.float64) + 0.5) * grid.cell_m - c[1]
    dz = zz - np.float32(c[2])
    u, v, front = view.project_grid(dx, dy, dz)
    h, w = image.shape[:2]
    with np.errstate(invalid="ignore"):
        sel = front & (dz < 0) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    if not sel.any():
        return _no_samples()
    k = max(1, int(round(grid.cell_m / max(float(gsd_m), 1e-6))))
    src = _box_nan(image, k)
    val = cv2.remap(src, np.where(sel, u, -1).astype(np.float32), np.where(sel, v, -1).astype(np.float32),
                    interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
    tan2 = ((dx * dx)[None, :] + (dy * dy)[:, None]) / np.maximum(dz.astype(np.float64) ** 2, 1e-12)
    sel &= np.isfinite(val)
    rr, cc = np.nonzero(sel)
    idx = (rr + r0).astype(np.int64) * grid.cols + (cc + c0)
    return FrameSamples(idx, val[sel].astype(np.float32), tan2[sel].astype(np.float32))


def level_offsets(samples: list[FrameSamples], min_overlap: int = 50, ridge: float = 1e-3,
                  cols: int | None = None) -> tuple[np.ndarray, dict]:
    """Additive offset per frame so that overlapping frames agree: minimise
    sum_pairs n_ij (o_i - o_j - d_ij)^2 / sum n + ridge sum o_i^2 with d_ij = median(v_i - v_j)
    over the shared cells, and sum(o) = 0. Frames with no usable overlap keep offset 0.
    Subtract the offsets from the values (v - o_i)."""
    n = len(samples)
    rows, rhs, wts = [], [], []
    lo = [int(s.idx[0]) if len(s.idx) else 0 for s in samples]
    hi = [int(s.idx[-1]) if len(s.idx) else -1 for s in samples]
    # with the grid's width: each frame's column range too (a long levee: most pairs never meet)
    c_lo = [int((s.idx % cols).min()) if cols and len(s.idx) else 0 for s in samples]
    c_hi = [int((s.idx % cols).max()) if cols and len(s.idx) else -1 for s in samples]
    for i in range(n):
        for j in range(i + 1, n):
            if hi[i] < lo[j] or hi[j] < lo[i] or (cols and (c_hi[i] < c_lo[j] or c_hi[j] < c_lo[i])):
                continue
            com, ia, ib = np.intersect1d(samples[i].idx, samples[j].idx, assume_unique=True, return_indices=True)
            if len(com) < min_overlap:
                continue
            rows.append((i, j))
            rhs.append(float(np.median(samples[i].val[ia] - samples[j].val[ib])))
            wts.append(float(len(com)))
    info = {"pairs": len(rows), "frames": n}
    if not rows:
        info["offsets_range"] = [0.0, 0.0]
        return np.zeros(n), info
    wts_a = np.sqrt(np.asarray(wts) / np.sum(wts))
    A = np.zeros((len(rows) + n + 1, n))
    b = np.zeros(len(rows) + n + 1)
    for k, ((i, j), d, w) in enumerate(zip(rows, rhs, wts_a, strict=True)):
        A[k, i], A[k, j], b[k] = w, -w, w * d
    A[len(rows):len(rows) + n] = np.eye(n) * np.sqrt(ridge / n)
    A[-1] = 1.0
    o = np.linalg.lstsq(A, b, rcond=None)[0]
    o -= o.mean()
    res = np.array([o[i] - o[j] - d for (i, j), d in zip(rows, rhs, strict=True)])
    info.update(offsets_range=[float(o.min()), float(o.max())], residual_median=float(np.median(np.abs(res))),
                pair_difference_median=float(np.median(np.abs(rhs))))
    return o, info


def compose(grid: OrthoGrid, samples: list[FrameSamples], offsets=None) -> tuple[np.ndarray, np.ndarray]:
    """Nadir-most mosaic (values - the frame's offset) and the winning frame per cell."""
    n = grid.rows * grid.cols
    vals = np.full(n, np.nan, np.float32)
    best = np.full(n, np.inf, np.float32)
    win = np.full(n, -1, np.int32)
    for i, s in enumerate(samples):
        if not len(s.idx):
            continue
        take = s.tan2 < best[s.idx]
        ix = s.idx[take]
        vals[ix] = s.val[take] - (np.float32(offsets[i]) if offsets is not None else np.float32(0))
        best[ix] = s.tan2[take]
        win[ix] = i
    return vals.reshape(grid.shape), win.reshape(grid.shape)


def _odd(n: float) -> int:
    return max(1, int(round(n))) | 1


def _mean_nan(values: np.ndarray, mask: np.ndarray, k: int) -> np.ndarray:
    """Mean of values over k x k cells, only cells of mask counted (NaN where none)."""
    import cv2

    w = mask.astype(np.float32)
    s = cv2.blur(np.where(mask, np.nan_to_num(values), 0).astype(np.float32), (k, k), borderType=cv2.BORDER_CONSTANT)
    c = cv2.blur(w, (k, k), borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 1e-6, s / np.maximum(c, 1e-6), np.nan).astype(np.float32)


def local_std(values: np.ndarray, cell_m: float, window_m: float) -> np.ndarray:
    """Local standard deviation over window_m of the covered cells (NaN where uncovered)."""
    fin = np.isfinite(values)
    k = _odd(window_m / cell_m)
    m = _mean_nan(values, fin, k)
    m2 = _mean_nan(np.where(fin, values, 0) ** 2, fin, k)
    sd = np.sqrt(np.maximum(m2 - m.astype(np.float64) ** 2, 0)).astype(np.float32)
    return np.where(fin, sd, np.nan).astype(np.float32)


def _clean(mask: np.ndarray, covered: np.ndarray, cell_m: float, close_m: float, min_m2: float) -> np.ndarray:
    """Close over close_m (inside the covered cells), drop components under min_m2."""
    import cv2

    m = mask.astype(np.uint8)
    k = _odd(close_m / cell_m)
    if k > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    m &= covered.astype(np.uint8)
    n, lab, st, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = st[1:, cv2.CC_STAT_AREA] * cell_m * cell_m >= min_m2
    return keep[lab]


def water_from_thermal(values: np.ndarray, cell_m: float, cfg: PlumeConfig) -> tuple[np.ndarray, dict]:
    """Smooth low-texture region (module docstring, rule 3)."""
    fin = np.isfinite(values)
    sd = local_std(values, cell_m, cfg.smooth_window_m)
    if not fin.any():
        return np.zeros(values.shape, bool), {"source": "thermal", "water_m2": 0.0}
    med = float(np.median(sd[fin]))
    thr = cfg.smooth_ratio * med
    # the mosaic's own border (half a window) has a one-sided std: keep it out of the seed
    smooth = fin & (sd <= thr)
    water = _clean(smooth, fin, cell_m, cfg.close_m, cfg.min_water_m2)
    return water, {"source": "thermal", "texture_median": med, "texture_threshold": thr,
                   "water_m2": float(water.sum() * cell_m * cell_m)}


def water_from_dem(z: np.ndarray, values: np.ndarray, cell_m: float, cfg: PlumeConfig) -> tuple[np.ndarray, dict]:
    """DEM low area: within dem_band_m of the DEM's 2nd percentile under the covered cells."""
    fin = np.isfinite(values) & np.isfinite(z)
    if not fin.any():
        return np.zeros(values.shape, bool), {"source": "dem", "water_m2": 0.0}
    low = float(np.percentile(z[fin], 2))
    water = _clean(fin & (z <= low + cfg.dem_band_m), fin, cell_m, cfg.close_m, cfg.min_water_m2)
    return water, {"source": "dem", "dem_low_m": low, "dem_band_m": cfg.dem_band_m,
                   "water_m2": float(water.sum() * cell_m * cell_m)}


def water_from_lidar(water_cells: np.ndarray, covered: np.ndarray, cell_m: float,
                     cfg: PlumeConfig) -> tuple[np.ndarray, dict]:
    water = _clean(np.asarray(water_cells, bool) & covered, covered, cell_m, cfg.close_m, cfg.min_water_m2)
    return water, {"source": "lidar", "water_m2": float(water.sum() * cell_m * cell_m)}


def select_water(cfg: PlumeConfig, rasters: dict, surface: str, grid: OrthoGrid, z: np.ndarray,
                 values: np.ndarray, covered: np.ndarray) -> tuple[np.ndarray, dict]:
    """The water mask by cfg.water_source (rule 3). auto: the LiDAR water cells (rasters: the lidar
    stage's dsm_m, intensity, count, void ... rasters, read as imaging.polarity.water_raster does)
    when the surface is "lidar", else a DEM's low area when it is "dem", else the thermal rule; a
    source without evidence falls through to the next, recorded in info["tried_first"]. With at
    least 10 covered water cells, info also has the water's level_median and spread (water_stats)."""
    water, info = _water(cfg, rasters, surface, grid, z, values, covered)
    if (water & covered).sum() >= 10:
        _d, _b, lvl, spr = water_stats(values, water & covered, grid.cell_m, cfg)
        info.update(level_median=lvl, spread=spr, level="local median over plume.background_m")
    return water, info


def _water(c: PlumeConfig, rasters, surface, grid, z, values, covered):
    from levee_inspect.geometry.ortho import resample_to_grid
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.imaging.polarity import water_raster

    g = rasters["dsm_m"]
    src = c.water_source
    tried = []
    if src in ("auto", "lidar") and surface == "lidar":
        wl = water_raster(rasters, c.lidar_window_m, c.lidar_ratio).astype(np.float32)
        on = resample_to_grid(Raster(wl, g.x0, g.y0, g.cell_m, g.crs), grid, "nearest") > 0.5
        water, info = water_from_lidar(on, covered, grid.cell_m, c)
        if water.any() or src == "lidar":
            return water, info
        tried.append(f"lidar: {float((on & covered).sum()) * grid.cell_m ** 2:.1f} m2 of LiDAR water cells in "
                     f"view, no body of {c.min_water_m2:g} m2")
    if src in ("auto", "dem") and surface == "dem":
        water, info = water_from_dem(z, values, grid.cell_m, c)
        if water.any() or src == "dem":
            return water, info
        tried.append("dem: no low area")
    water, info = water_from_thermal(values, grid.cell_m, c)
    if tried:
        info["tried_first"] = tried
    return water, info


def water_background(values: np.ndarray, water: np.ndarray, cell_m: float, window_m: float,
                     block_m: float = 2.0) -> np.ndarray:
    """The water's local level: the median of the water cells in block_m blocks, then the median of
    those over window_m (blocks with under 10 % water left out; gaps filled from the nearest
    block), bilinear back onto the grid. Follows slow gradients along a river (and what levelling
    leaves of the frames' drift) while a plume narrower than window_m stays above it."""
    import cv2
    from scipy.ndimage import distance_transform_edt, generic_filter

    b = max(1, int(round(block_m / cell_m)))
    rows, cols = values.shape
    nr, nc = -(-rows // b), -(-cols // b)
    pad = np.full((nr * b, nc * b), np.nan, np.float32)
    pad[:rows, :cols] = np.where(water, values, np.nan)
    blocks = pad.reshape(nr, b, nc, b).transpose(0, 2, 1, 3).reshape(nr, nc, b * b)
    share = np.isfinite(blocks).mean(axis=2)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.where(share >= 0.1, np.nanmedian(blocks, axis=2), np.nan)
            k = _odd(window_m / (b * cell_m))
            med = generic_filter(med, np.nanmedian, size=k, mode="nearest")
    bad = ~np.isfinite(med)
    if bad.all():
        return np.full(values.shape, float(np.nanmedian(np.where(water, values, np.nan))), np.float32)
    if bad.any():
        idx = distance_transform_edt(bad, return_distances=False, return_indices=True)
        med = med[tuple(idx)]
    up = cv2.resize(med.astype(np.float32), (nc * b, nr * b), interpolation=cv2.INTER_LINEAR)
    return up[:rows, :cols]


def water_stats(values: np.ndarray, water: np.ndarray, cell_m: float, cfg: PlumeConfig):
    """(deviation from the water's level (rows, cols), the local level or None, the water's median,
    its spread = 1.4826 x the MAD of the water's deviations)."""
    wv = values[water].astype(np.float64)
    level = float(np.median(wv))
    bg = water_background(values, water, cell_m, cfg.background_m) if cfg.background_m > 0 else None
    dev = values - bg if bg is not None else values - level
    dw = dev[water].astype(np.float64)
    spread = float(1.4826 * np.median(np.abs(dw - np.median(dw))))
    if spread <= 0:
        spread = float(np.std(dw)) or 1e-6
    return dev, bg, level, spread


def find_plumes(values: np.ndarray, water: np.ndarray, cell_m: float, polarity: str,
                cfg: PlumeConfig) -> tuple[np.ndarray, list[dict]]:
    """Label image (0 = none, k = the k-th plume by score) and per plume: sign, area_m2, n_cells,
    contrast (mean value - the water's level, the flight's units), peak (95th percentile of the
    signed excess, signed back), excess_sigma (mean excess / spread), score (sigma m2),
    bank_m (distance from the plume to the bank), cell (row, col) of its point (the cell of
    the plume nearest its centroid), level, spread."""
    import cv2

    fin = np.isfinite(values)
    water = water & fin
    labels = np.zeros(values.shape, np.int32)
    if water.sum() < 10:
        return labels, []
    dev, bg, level, spread = water_stats(values, water, cell_m, cfg)
    sm = _mean_nan(dev, water, _odd(cfg.plume_smooth_m / cell_m))
    fine_v = _mean_nan(dev, water, 3)
    land = fin & ~water
    # distance (m) of every cell to the nearest land cell (the bank); no land -> infinite
    if land.any():
        dist = cv2.distanceTransform((~land).astype(np.uint8), cv2.DIST_L2, 5) * cell_m
    else:
        dist = np.full(values.shape, np.inf, np.float32)
    signs = {"warm": [1], "cold": [-1], "both": [1, -1]}[polarity]
    found = []
    for sgn in signs:
        with np.errstate(invalid="ignore"):
            ex = sgn * sm / spread
            fine = sgn * fine_v / spread
            cand = (water & (ex > cfg.k_sigma)).astype(np.uint8)
        n, lab, st, cen = cv2.connectedComponentsWithStats(cand, connectivity=8)
        for i in range(1, n):
            if st[i, cv2.CC_STAT_AREA] * cell_m * cell_m < cfg.min_area_m2:
                continue
            # the plume_smooth_m average widens a sharp edge by up to half a window: the rim whose
            # own (3 x 3 cell) excess is below k is trimmed off
            m = (lab == i) & (fine > cfg.k_sigma)
            if m.sum() * cell_m * cell_m < cfg.min_area_m2:
                continue
            bank = float(dist[m].min())
            if bank > cfg.bank_m:
                continue
            rr, cc = np.nonzero(m)
            k = int(np.argmin((rr - rr.mean()) ** 2 + (cc - cc.mean()) ** 2))
            raw = sgn * dev[m].astype(np.float64)
            found.append({"mask": m, "sign": "warm" if sgn > 0 else "cold", "n_cells": int(m.sum()),
                          "area_m2": float(m.sum() * cell_m * cell_m),
                          "contrast": float(sgn * raw.mean()), "peak": float(sgn * np.percentile(raw, 95)),
                          "excess_sigma": float(np.nanmean(ex[m])),
                          "score": float(np.nansum(ex[m]) * cell_m * cell_m), "bank_m": bank,
                          "cell": (int(rr[k]), int(cc[k])),
                          "level": float(np.mean(bg[m])) if bg is not None else level, "spread": spread})
    found.sort(key=lambda d: -d["score"])
    found = found[:cfg.max_areas]
    for k, d in enumerate(found, start=1):
        labels[d.pop("mask")] = k
    return labels, found


def outline_cells(mask: np.ndarray) -> np.ndarray:
    """(N, 2) (row, col) cell coordinates (corners at .0 / cell centres at +0.5 are the caller's
    convention: here cell centres) of the outer contour of the mask's largest component,
    simplified to within one cell."""
    import cv2

    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cs:
        return np.zeros((0, 2))
    c = max(cs, key=cv2.contourArea)
    c = cv2.approxPolyDP(c, 1.0, True).reshape(-1, 2)
    return np.c_[c[:, 1], c[:, 0]].astype(float)


def frames_seen(cells: np.ndarray, samples: list[FrameSamples], winner: np.ndarray,
                min_share: float = 0.05) -> tuple[list[tuple[int, float]], int]:
    """Frames that see at least min_share of the cells (flat indices), with their share, most first;
    and the frame that wins most of the cells in the mosaic (-1 if none)."""
    cells = np.unique(np.asarray(cells, np.int64))
    out = []
    for i, s in enumerate(samples):
        if not len(s.idx) or not len(cells):
            continue
        share = float(np.isin(cells, s.idx, assume_unique=True).mean())
        if share >= min_share:
            out.append((i, share))
    out.sort(key=lambda t: -t[1])
    w = winner.ravel()[cells]
    w = w[w >= 0]
    best = int(np.bincount(w).argmax()) if len(w) else -1
    return out, best


def area_records(found: list[dict], labels: np.ndarray, grid: OrthoGrid, z: np.ndarray, z_med: float,
                 samples: list[FrameSamples], winner: np.ndarray, stems: list[str], crs_wkt: str,
                 water_source: str, cfg: PlumeConfig, kind: str) -> list[dict]:
    """One area record per plume of find_plumes (labels k = found[k - 1]), the plumes.json schema
    of io/artifacts/plume.py: its point (the plume's cell, at the grid's height there, z_med where
    that is NaN) and simplified outline in the flight CRS and in WGS84 (the ring closed), its
    statistics rounded, the frames that see it (stems: the names of samples' frames, in order)
    and the one winning most of it, water_source, urgency high from cfg.high_area_m2."""
    from levee_inspect.geometry.georef import to_wgs84

    areas = []
    for k, d in enumerate(found, start=1):
        m = labels == k
        seen, best = frames_seen(np.flatnonzero(m), samples, winner)
        rc = outline_cells(m)
        ring_xy = grid.xy_of(rc[:, 0], rc[:, 1]) if len(rc) else np.zeros((0, 2))
        pt = grid.xy_of(*d["cell"])
        zc = float(z[d["cell"]]) if np.isfinite(z[d["cell"]]) else z_med
        lon, lat, _ = to_wgs84(crs_wkt, np.c_[np.r_[pt[None], ring_xy], np.zeros(len(ring_xy) + 1)])
        ring_ll = [[float(a), float(b)] for a, b in zip(lon[1:], lat[1:], strict=True)]
        if ring_ll:
            ring_ll.append(list(ring_ll[0]))
        areas.append({
            "rank": k, "area_id": f"plume_{k:02d}", "kind": kind, "sign": d["sign"],
            "center_w": [float(pt[0]), float(pt[1]), zc], "lon_deg": float(lon[0]), "lat_deg": float(lat[0]),
            "outline_w": [[float(x), float(y)] for x, y in ring_xy], "outline_lonlat": ring_ll,
            "area_m2": round(d["area_m2"], 3), "contrast": round(d["contrast"], 3),
            "peak_contrast": round(d["peak"], 3), "level": round(d["level"], 3),
            "spread": round(d["spread"], 4), "excess_sigma": round(d["excess_sigma"], 3),
            "score": round(d["score"], 3), "bank_m": round(d["bank_m"], 3),
            "frames": [stems[i] for i, _s in seen], "frame_shares": [round(s, 3) for _i, s in seen],
            "best_frame": stems[best] if best >= 0 else "", "water_source": water_source,
            "urgency": "high" if d["area_m2"] >= cfg.high_area_m2 else "medium"})
    return areas


def plume_chip(values: np.ndarray, labels: np.ndarray, k: int, px: int = 192, margin: float = 0.5,
               box: tuple[slice, slice] | None = None) -> np.ndarray | None:
    """(px, px', 3) uint8 BGR chip of plume k on the working mosaic: inferno over the crop's
    1st..99th percentile (dark = cold), the plume's outline in cyan, unseen cells grey.
    box: label k's bounding box (scipy.ndimage.find_objects(labels)[k - 1], found once for every
    plume of a grid); None: searched here, one pass over the grid."""
    import cv2

    if box is None:
        rr, cc = np.nonzero(labels == k)
        if not len(rr):
            return None
        box = (slice(int(rr.min()), int(rr.max()) + 1), slice(int(cc.min()), int(cc.max()) + 1))
    rs, cs_ = box
    h, w = rs.stop - rs.start, cs_.stop - cs_.start
    m = int(round(margin * max(h, w)))
    r0, r1 = max(rs.start - m, 0), min(rs.stop + m, values.shape[0])
    c0, c1 = max(cs_.start - m, 0), min(cs_.stop + m, values.shape[1])
    v = values[r0:r1, c0:c1]
    fin = np.isfinite(v)
    if not fin.any():
        return None
    lo, hi = np.percentile(v[fin], [1.0, 99.0])
    g = np.clip((np.nan_to_num(v, nan=lo) - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)
    img = cv2.applyColorMap(g, cv2.COLORMAP_INFERNO)
    img[~fin] = (200, 200, 200)
    s = px / float(max(img.shape[:2]))
    img = cv2.resize(img, (max(1, int(round(img.shape[1] * s))), max(1, int(round(img.shape[0] * s)))),
                     interpolation=cv2.INTER_NEAREST if s > 1 else cv2.INTER_AREA)
    msk = cv2.resize((labels[r0:r1, c0:c1] == k).astype(np.uint8), (img.shape[1], img.shape[0]),
                     interpolation=cv2.INTER_NEAREST)
    cs, _ = cv2.findContours(msk, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, cs, -1, (255, 255, 0), 2, cv2.LINE_AA)
    return img
