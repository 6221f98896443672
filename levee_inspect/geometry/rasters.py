"""Georeferenced rasters from LiDAR: DSM, DTM, mean intensity, return count (voids).

Public API
----------
Raster(values (rows, cols), x0 (west edge, m), y0 (north edge, m), cell_m, crs=None)
    .shape, .bounds -> (xmin, ymin, xmax, ymax), .cell_of(xy (N, 2)) -> (rows, cols) int (may be
    out of range), .xy_of(rows, cols) -> (N, 2) cell centres, .inside(xy) -> bool,
    .sample(xy (N, 2), method="bilinear"|"nearest") -> (N,) float64 (NaN outside / on NaN cells),
    .save_npz(path) / Raster.load_npz(path)
grid_for_bounds(bounds, cell_m) -> (x0, y0, rows, cols)
LidarRasters: dsm_m, dtm_m, intensity_mean, count, ground_count, water_count (all Raster; count
    values int32), dtm_source ("ground_class" | "morphological"), n_points
rasterize_lidar(chunks, bounds, cell_m, crs=None, ground_classes=(2,), water_classes=(9,),
                outliers=False, dtm_window_m=10.0, dtm_fill_m=5.0) -> LidarRasters
fill_sampling_gaps(raster, count, expected_density=None, min_expected=4.0, min_support=0.25)
    -> (filled Raster, void (rows, cols) bool)

Grid: row 0 is the northern row; cell (r, c) covers x in [x0 + c*cell, x0 + (c+1)*cell) and
y in (y0 - (r+1)*cell, y0 - r*cell]. World = the flight's projected CRS (ENU, metres).

Per-cell products (all float32 unless said): dsm_m = highest return z; intensity_mean = mean of
intensity_norm (0..1), NaN where no return; count = returns per cell (int32): 0 is a void, which over
a levee in flood is evidence of water (water mostly returns nothing), not missing data;
dtm_m = mean z of ground-class returns where present, holes up to dtm_fill_m filled from the
nearest ground cell; if the data has no ground class at all, a morphological estimate (grey
opening of the per-cell minimum z with a dtm_window_m window, which removes objects narrower
than the window). Accumulation is vectorised per chunk on the chunk's own occupied cells
(np.unique + np.bincount / np.maximum.at), so temporaries scale with the chunk, not the grid;
the grid itself costs about 28 bytes per cell.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_UNSET = object()


@dataclass
class Raster:
    values: np.ndarray
    x0: float
    y0: float
    cell_m: float
    crs: object = None
    # finite_stats() memo: (min, max, median), None (no finite cell) or _UNSET (not computed)
    _stats: object = field(default=_UNSET, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape[:2]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        rows, cols = self.shape
        return (self.x0, self.y0 - rows * self.cell_m, self.x0 + cols * self.cell_m, self.y0)

    def with_values(self, values: np.ndarray) -> Raster:
        return Raster(values, self.x0, self.y0, self.cell_m, self.crs)

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        cols = np.floor((xy[:, 0] - self.x0) / self.cell_m).astype(np.int64)
        rows = np.floor((self.y0 - xy[:, 1]) / self.cell_m).astype(np.int64)
        return rows, cols

    def xy_of(self, rows, cols) -> np.ndarray:
        rows = np.asarray(rows, dtype=np.float64)
        cols = np.asarray(cols, dtype=np.float64)
        return np.stack([self.x0 + (cols + 0.5) * self.cell_m, self.y0 - (rows + 0.5) * self.cell_m], axis=-1)

    def inside(self, xy: np.ndarray) -> np.ndarray:
        r, c = self.cell_of(xy)
        rows, cols = self.shape
        return (r >= 0) & (r < rows) & (c >= 0) & (c < cols)

    def sample(self, xy: np.ndarray, method: str = "bilinear") -> np.ndarray:
        """Values at world points (N, 2); NaN outside the grid. Bilinear between cell centres
        is NaN as soon as one of the four cells is NaN (a hole stays a hole)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        # gather first, convert the gathered values only: converting the whole grid (a
        # memory-mapped float32 DSM of millions of cells) per call dominated ray casting
        v = self.values
        rows, cols = self.shape
        if method == "nearest":
            r, c = self.cell_of(xy)
            ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            out = np.full(len(xy), np.nan)
            out[ok] = v[r[ok], c[ok]]
            return out
        if method != "bilinear":
            raise ValueError(f"unknown sampling method {method!r}")
        fc = (xy[:, 0] - self.x0) / self.cell_m - 0.5
        fr = (self.y0 - xy[:, 1]) / self.cell_m - 0.5
        # Clamp to the outermost centres so the half cell at the border is still sampled.
        ok = (fc >= -0.5) & (fc <= cols - 0.5) & (fr >= -0.5) & (fr <= rows - 0.5)  # False for NaN points
        # a NaN point (a ray that left the DSM in an earlier iteration) must not become an index
        fc = np.clip(np.where(ok, fc, 0.0), 0.0, cols - 1.0)
        fr = np.clip(np.where(ok, fr, 0.0), 0.0, rows - 1.0)
        c0 = np.minimum(np.floor(fc).astype(np.int64), max(cols - 2, 0))
        r0 = np.minimum(np.floor(fr).astype(np.int64), max(rows - 2, 0))
        c1 = np.minimum(c0 + 1, cols - 1)
        r1 = np.minimum(r0 + 1, rows - 1)
        ac = fc - c0
        ar = fr - r0
        f64 = np.float64
        out = (
            v[r0, c0].astype(f64) * (1 - ac) * (1 - ar)
            + v[r0, c1].astype(f64) * ac * (1 - ar)
            + v[r1, c0].astype(f64) * (1 - ac) * ar
            + v[r1, c1].astype(f64) * ac * ar
        )
        out[~ok] = np.nan
        return out

    def finite_stats(self) -> tuple[float, float, float] | None:
        """(min, max, median) of the finite cells, None if there are none. Computed once per
        Raster (ray casting asks for the DSM's height range on every call); the median is
        taken over every 7th cell each way. Do not modify `values` in place afterwards."""
        if self._stats is _UNSET:
            v = np.asarray(self.values)
            fin = v[np.isfinite(v)]
            if fin.size == 0:
                self._stats = None
            else:
                sub = np.asarray(v[::7, ::7])
                sub = sub[np.isfinite(sub)]
                med = float(np.median(sub)) if sub.size else float(np.median(fin))
                self._stats = (float(fin.min()), float(fin.max()), med)
        return self._stats

    def remember_stats(self, stats) -> None:
        """Give finite_stats() a known (min, max, median) (e.g. stored with a memory-mapped
        raster) so it is not recomputed over the whole grid; None = no finite cell."""
        self._stats = None if stats is None else tuple(float(v) for v in stats)

    def save_npz(self, path: str | Path) -> None:
        crs_wkt = "" if self.crs is None else self.crs.to_wkt()
        np.savez_compressed(
            path, values=self.values, x0=self.x0, y0=self.y0, cell_m=self.cell_m, crs_wkt=crs_wkt
        )

    @classmethod
    def load_npz(cls, path: str | Path) -> Raster:
        from pyproj import CRS

        with np.load(path, allow_pickle=False) as d:
            wkt = str(d["crs_wkt"])
            return cls(
                d["values"],
                float(d["x0"]),
                float(d["y0"]),
                float(d["cell_m"]),
                CRS.from_wkt(wkt) if wkt else None,
            )


def grid_for_bounds(bounds, cell_m: float) -> tuple[float, float, int, int]:
    """(x0, y0, rows, cols) of a grid covering bounds (xmin, ymin, xmax, ymax), snapped to cell_m."""
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    if not (xmax > xmin and ymax > ymin and cell_m > 0):
        raise ValueError(f"bad bounds {bounds} or cell size {cell_m}")
    x0 = np.floor(xmin / cell_m) * cell_m
    y0 = np.ceil(ymax / cell_m) * cell_m
    cols = int(np.ceil((xmax - x0) / cell_m - 1e-9))
    rows = int(np.ceil((y0 - ymin) / cell_m - 1e-9))
    return float(x0), float(y0), max(rows, 1), max(cols, 1)


@dataclass
class LidarRasters:
    dsm_m: Raster
    dtm_m: Raster
    intensity_mean: Raster
    count: Raster
    ground_count: Raster
    water_count: Raster
    dtm_source: str
    n_points: int

    def void_fraction(self) -> float:
        return float(np.mean(self.count.values == 0))


def rasterize_lidar(
    chunks: Iterable,
    bounds,
    cell_m: float,
    crs=None,
    ground_classes: tuple[int, ...] = (2,),
    water_classes: tuple[int, ...] = (9,),
    outliers: bool = False,
    dtm_window_m: float = 10.0,
    dtm_fill_m: float = 5.0,
) -> LidarRasters:
    """Accumulate LidarChunks (levee_inspect.io.lidar) onto a grid over bounds (xmin, ymin, xmax,
    ymax) with cells of cell_m metres. Points outside bounds are ignored. outliers=True drops
    statistical outliers per chunk with open3d first."""
    x0, y0, rows, cols = grid_for_bounds(bounds, cell_m)
    n_cells = rows * cols
    dsm = np.full(n_cells, -np.inf, dtype=np.float32)
    zmin = np.full(n_cells, np.inf, dtype=np.float32)
    count = np.zeros(n_cells, dtype=np.int32)
    isum = np.zeros(n_cells, dtype=np.float32)
    gsum = np.zeros(n_cells, dtype=np.float32)
    gcount = np.zeros(n_cells, dtype=np.int32)
    wcount = np.zeros(n_cells, dtype=np.int32)
    gcls = np.array(ground_classes, dtype=np.uint8)
    wcls = np.array(water_classes, dtype=np.uint8)
    n_points = 0
    for ch in chunks:
        x, y, z = ch.x, ch.y, ch.z
        keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
        if outliers and len(x):
            from levee_inspect.geometry.pointcloud import remove_outliers

            keep &= remove_outliers(x, y, z)
        # closed grid: a point exactly on the east / south edge goes into the last cell
        keep &= (x >= x0) & (x <= x0 + cols * cell_m) & (y <= y0) & (y >= y0 - rows * cell_m)
        c = np.clip(np.floor((x - x0) / cell_m).astype(np.int64), 0, cols - 1)
        r = np.clip(np.floor((y0 - y) / cell_m).astype(np.int64), 0, rows - 1)
        if not keep.any():
            continue
        flat = (r * cols + c)[keep]
        zk = z[keep].astype(np.float32)
        ik = ch.intensity_norm[keep]
        ck = ch.classification[keep]
        n_points += len(flat)
        # Work on this chunk's occupied cells only: temporaries scale with the chunk.
        uniq, inv = np.unique(flat, return_inverse=True)
        m = len(uniq)
        count[uniq] += np.bincount(inv, minlength=m).astype(np.int32)
        isum[uniq] += np.bincount(inv, weights=ik, minlength=m).astype(np.float32)
        loc_max = np.full(m, -np.inf, dtype=np.float32)
        np.maximum.at(loc_max, inv, zk)
        dsm[uniq] = np.maximum(dsm[uniq], loc_max)
        loc_min = np.full(m, np.inf, dtype=np.float32)
        np.minimum.at(loc_min, inv, zk)
        zmin[uniq] = np.minimum(zmin[uniq], loc_min)
        g = np.isin(ck, gcls)
        if g.any():
            gcount[uniq] += np.bincount(inv[g], minlength=m).astype(np.int32)
            gsum[uniq] += np.bincount(inv[g], weights=zk[g], minlength=m).astype(np.float32)
        w = np.isin(ck, wcls)
        if w.any():
            wcount[uniq] += np.bincount(inv[w], minlength=m).astype(np.int32)
        # release the chunk before the iterator builds the next one (bounded memory)
        del ch, x, y, z, keep, flat, zk, ik, ck, uniq, inv, g, w, c, r

    shape = (rows, cols)
    empty = count == 0
    dsm[empty] = np.nan
    zmin[empty] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        imean = np.where(empty, np.nan, isum / np.maximum(count, 1)).astype(np.float32)
        gmean = np.where(gcount > 0, gsum / np.maximum(gcount, 1), np.nan).astype(np.float32)
    if (gcount > 0).any():
        dtm = _fill_nearest(gmean.reshape(shape), max_dist_cells=dtm_fill_m / cell_m)
        source = "ground_class"
    else:
        dtm = _morphological_ground(
            zmin.reshape(shape), window_cells=max(3, int(round(dtm_window_m / cell_m)))
        )
        source = "morphological"

    def R(a):
        return Raster(a.reshape(shape), x0, y0, cell_m, crs)

    return LidarRasters(
        dsm_m=R(dsm),
        dtm_m=R(dtm.astype(np.float32)),
        intensity_mean=R(imean),
        count=R(count),
        ground_count=R(gcount),
        water_count=R(wcount),
        dtm_source=source,
        n_points=n_points,
    )


def _fill_nearest(a: np.ndarray, max_dist_cells: float) -> np.ndarray:
    from scipy import ndimage

    nan = ~np.isfinite(a)
    if not nan.any() or nan.all():
        return a.copy()
    dist, (ri, ci) = ndimage.distance_transform_edt(nan, return_indices=True)
    out = a[ri, ci]
    out[dist > max_dist_cells] = np.nan
    return out


def _morphological_ground(zmin: np.ndarray, window_cells: int) -> np.ndarray:
    """Grey opening (erosion then dilation) of the lowest return per cell: objects narrower
    than the window (trees, posts, vehicles) are removed, terrain wider than it is kept."""
    from scipy import ndimage

    finite = np.isfinite(zmin)
    if not finite.any():
        return zmin.copy()
    # Holes must not act as pits (-inf) or peaks: give them the nearest real value first.
    filled = _fill_nearest(zmin, max_dist_cells=np.inf)
    opened = ndimage.grey_opening(filled, size=(window_cells, window_cells))
    return np.minimum(opened, filled)


def _estimate_density(cnt: np.ndarray, cell_m: float) -> float:
    """Returns per m2 where the sensor saw something (see fill_sampling_gaps)."""
    rows, cols = cnt.shape
    k = 1
    while True:
        pr, pc = (-rows) % k, (-cols) % k
        a = np.pad(cnt, ((0, pr), (0, pc)))
        blocks = a.reshape(a.shape[0] // k, k, a.shape[1] // k, k).sum(axis=(1, 3))
        occ = blocks[blocks > 0]
        med = float(np.median(occ)) if occ.size else 0.0
        if med >= 10 or k * cell_m >= 50.0 or k >= max(rows, cols):
            return med / (k * cell_m) ** 2
        k *= 2


def fill_sampling_gaps(
    raster: Raster,
    count: Raster | np.ndarray,
    expected_density: float | None = None,
    min_expected: float = 4.0,
    min_support: float = 0.25,
) -> tuple[Raster, np.ndarray]:
    """Fill cells that are empty only because of sampling density, keep true voids.

    Rule: let d be the expected return density (returns per m2; default estimated from the data:
    the median return count of the occupied blocks of a coarser grid whose blocks are doubled
    until that median reaches 10 returns, over the block area; robust to edges and voids). Each empty
    cell looks at a square window just large enough to expect `min_expected` returns
    (side = sqrt(min_expected / d), at least 3 cells). If the window holds at least
    `min_support` x the returns expected there, the cell is a sampling gap and gets the
    count-weighted mean of the window's values; otherwise it is a true void (a large empty area:
    water, or no coverage) and stays NaN. Returns (filled raster, void mask (rows, cols) bool)."""
    from scipy import ndimage

    cnt = np.asarray(count.values if isinstance(count, Raster) else count, dtype=np.float64)
    vals = np.asarray(raster.values, dtype=np.float64)
    occupied = cnt > 0
    if not occupied.any():
        return raster.with_values(raster.values.copy()), np.ones(cnt.shape, dtype=bool)
    if expected_density is None:
        expected_density = _estimate_density(cnt, raster.cell_m)
    side_m = np.sqrt(min_expected / max(expected_density, 1e-12))
    win = int(np.ceil(side_m / raster.cell_m))
    win = max(3, win + (1 - win % 2))  # odd, >= 3
    area = (win * raster.cell_m) ** 2
    expected = expected_density * area
    has_val = occupied & np.isfinite(vals)
    w_sum = ndimage.uniform_filter(cnt * has_val, size=win, mode="constant") * win * win
    v_sum = ndimage.uniform_filter(np.where(has_val, vals * cnt, 0.0), size=win, mode="constant") * win * win
    support = ndimage.uniform_filter(cnt, size=win, mode="constant") * win * win
    gap = (~occupied) & (support >= min_support * expected) & (w_sum > 0)
    out = vals.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        out[gap] = v_sum[gap] / w_sum[gap]
    void = (~occupied) & ~gap
    return raster.with_values(
        out.astype(raster.values.dtype if raster.values.dtype.kind == "f" else np.float32)
    ), void


def fill_dsm_holes(dsm: np.ndarray, dtm: np.ndarray) -> np.ndarray:
    """(rows, cols) float32 DSM without NaN, so that rays still meet the ground: true voids
    (water returns nothing) get the DTM's height there, cells without either the nearest value."""
    from scipy import ndimage

    out = np.asarray(dsm, dtype=np.float64).copy()
    holes = ~np.isfinite(out)
    out[holes] = np.asarray(dtm)[holes]
    if (~np.isfinite(out)).any():
        bad = ~np.isfinite(out)
        idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
        out = out[tuple(idx)]
    return out.astype(np.float32)


def footprint_bounds(cam, centers_w: np.ndarray, ground_z: float, margin_m: float) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) covering every frame's ground footprint: around each camera
    centre (N, 3), the half diagonal of the frame at its height above ground_z, plus a margin."""
    alt = np.maximum(centers_w[:, 2] - ground_z, 1.0)
    half = 0.5 * np.hypot(cam.width, cam.height) * cam.pixel_size_m / cam.focal_m * alt + margin_m
    return (float((centers_w[:, 0] - half).min()), float((centers_w[:, 1] - half).min()),
            float((centers_w[:, 0] + half).max()), float((centers_w[:, 1] + half).max()))
