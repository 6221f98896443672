"""2-D shapes of scene objects in scene coordinates (metres east/north of the scene origin).

Every shape gives an approximate signed distance sd(x, y) (metres, > 0 inside), a bounding
box, and an exact-enough shapely polygon (the truth outline, the sd = 0 contour).
Public API: Disk, Box, Capsule, Channel, Blobs, Shifted, Union; membership(sd, edge_m).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import cv2
import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.geometry import box as sbox


def membership(sd: np.ndarray, edge_m: float) -> np.ndarray:
    """Soft inside-ness in [0, 1] (0.5 on the outline) from a signed distance in metres."""
    return np.clip(0.5 + sd / max(edge_m, 1e-6), 0.0, 1.0)


class Shape(ABC):
    bbox: tuple[float, float, float, float]

    @abstractmethod
    def sd(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance (m, positive inside) at world points."""

    @abstractmethod
    def polygon(self) -> Polygon:
        """The outline as a shapely polygon (world metres)."""

    @property
    def size_m(self) -> float:
        x0, y0, x1, y1 = self.bbox
        return float(max(x1 - x0, y1 - y0))

    def in_bbox(self, x: np.ndarray, y: np.ndarray, pad: float = 0.0) -> np.ndarray:
        x0, y0, x1, y1 = self.bbox
        return (x >= x0 - pad) & (x <= x1 + pad) & (y >= y0 - pad) & (y <= y1 + pad)


@dataclass
class Disk(Shape):
    """A lumpy disk: radius r(theta) = r * (1 + sum amp_k cos(k theta + phase_k))."""

    cx: float
    cy: float
    r: float
    lumps: tuple[tuple[int, float, float], ...] = ()

    def __post_init__(self) -> None:
        rmax = self.r * (1 + sum(abs(a) for _, a, _ in self.lumps))
        self.bbox = (self.cx - rmax, self.cy - rmax, self.cx + rmax, self.cy + rmax)

    def radius(self, theta: np.ndarray) -> np.ndarray:
        rr = np.ones_like(theta)
        for k, a, ph in self.lumps:
            rr = rr + a * np.cos(k * theta + ph)
        return self.r * rr

    def sd(self, x, y):
        dx, dy = x - self.cx, y - self.cy
        return self.radius(np.arctan2(dy, dx)) - np.hypot(dx, dy)

    def polygon(self) -> Polygon:
        th = np.linspace(0, 2 * np.pi, 96, endpoint=False)
        rr = self.radius(th)
        return Polygon(np.stack([self.cx + rr * np.cos(th), self.cy + rr * np.sin(th)], axis=1))


@dataclass
class Box(Shape):
    """Oriented rectangle: half sizes hx, hy; angle_rad turns its x axis from east to north."""

    cx: float
    cy: float
    hx: float
    hy: float
    angle_rad: float

    def __post_init__(self) -> None:
        c, s = abs(np.cos(self.angle_rad)), abs(np.sin(self.angle_rad))
        ex, ey = self.hx * c + self.hy * s, self.hx * s + self.hy * c
        self.bbox = (self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey)

    def local(self, x, y):
        c, s = np.cos(self.angle_rad), np.sin(self.angle_rad)
        dx, dy = x - self.cx, y - self.cy
        return dx * c + dy * s, -dx * s + dy * c

    def sd(self, x, y):
        u, v = self.local(x, y)
        return np.minimum(self.hx - np.abs(u), self.hy - np.abs(v))

    def polygon(self) -> Polygon:
        c, s = np.cos(self.angle_rad), np.sin(self.angle_rad)
        pts = []
        for u, v in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            uu, vv = u * self.hx, v * self.hy
            pts.append((self.cx + uu * c - vv * s, self.cy + uu * s + vv * c))
        return Polygon(pts)


@dataclass
class Capsule(Shape):
    """A polyline of half width hw (a trickle of water): sd = hw - distance to the line."""

    points: np.ndarray  # (K, 2)
    hw: float

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        self.points = p
        self.bbox = (p[:, 0].min() - self.hw, p[:, 1].min() - self.hw, p[:, 0].max() + self.hw, p[:, 1].max() + self.hw)

    def sd(self, x, y):
        best = np.full(np.shape(x), np.inf)
        for a, b in zip(self.points[:-1], self.points[1:], strict=False):
            ab = b - a
            t = np.clip(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / max(ab @ ab, 1e-12), 0.0, 1.0)
            d = np.hypot(x - (a[0] + t * ab[0]), y - (a[1] + t * ab[1]))
            best = np.minimum(best, d)
        return self.hw - best

    def polygon(self) -> Polygon:
        return LineString(self.points).buffer(self.hw, quad_segs=4)


@dataclass
class Blobs(Shape):
    """Irregular patch: union level set sum_k w_k exp(-|p-c_k|^2 / 2 s_k^2) >= 0.5."""

    centers: np.ndarray  # (K, 2)
    sigmas: np.ndarray  # (K,)
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.centers = np.asarray(self.centers, dtype=np.float64)
        self.sigmas = np.asarray(self.sigmas, dtype=np.float64)
        if len(self.weights) == 0:
            self.weights = np.ones(len(self.centers))
        pad = 2.2 * self.sigmas.max()
        c = self.centers
        self.bbox = (c[:, 0].min() - pad, c[:, 1].min() - pad, c[:, 0].max() + pad, c[:, 1].max() + pad)
        self._poly: Polygon | None = None

    def field(self, x, y):
        f = np.zeros(np.shape(x))
        for (cx, cy), s, w in zip(self.centers, self.sigmas, self.weights, strict=False):
            f = f + w * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
        return f

    def sd(self, x, y):
        # Near the 0.5 level |grad f| ~ 0.6 / sigma, so this is close to metres there.
        return (self.field(x, y) - 0.5) * (1.6 * float(np.mean(self.sigmas)))

    def polygon(self) -> Polygon:
        if self._poly is None:
            x0, y0, x1, y1 = self.bbox
            step = max(self.size_m / 300.0, 0.005)
            xs = np.arange(x0, x1 + step, step)
            ys = np.arange(y0, y1 + step, step)
            X, Y = np.meshgrid(xs, ys)
            m = (self.field(X, Y) >= 0.5).astype(np.uint8)
            cs, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            polys = []
            for cnt in cs:
                if len(cnt) >= 3:
                    p = cnt[:, 0, :].astype(np.float64)
                    polys.append(Polygon(np.stack([x0 + p[:, 0] * step, y0 + p[:, 1] * step], axis=1)).buffer(0))
            polys.sort(key=lambda p: -p.area)
            self._poly = polys[0] if polys else sbox(x0, y0, x1, y1)
        return self._poly


@dataclass
class Shifted(Shape):
    """A shape translated by (dx, dy): the ground shadow of an elevated outline."""

    base: Shape
    dx: float
    dy: float

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.base.bbox
        self.bbox = (x0 + self.dx, y0 + self.dy, x1 + self.dx, y1 + self.dy)

    def sd(self, x, y):
        return self.base.sd(x - self.dx, y - self.dy)

    def polygon(self) -> Polygon:
        from shapely.affinity import translate

        return translate(self.base.polygon(), self.dx, self.dy)


@dataclass
class Union(Shape):
    """Two shapes as one outline (sd = the larger of the two): a shadow and the still-cool ground where
    it lay earlier (simulator v2's lagging thermal shadow)."""

    a: Shape
    b: Shape

    def __post_init__(self) -> None:
        ax0, ay0, ax1, ay1 = self.a.bbox
        bx0, by0, bx1, by1 = self.b.bbox
        self.bbox = (min(ax0, bx0), min(ay0, by0), max(ax1, bx1), max(ay1, by1))

    def sd(self, x, y):
        return np.maximum(self.a.sd(x, y), self.b.sd(x, y))

    def polygon(self) -> Polygon:
        u = self.a.polygon().union(self.b.polygon())
        return u if u.geom_type == "Polygon" else max(u.geoms, key=lambda g: g.area)


@dataclass
class Channel(Shape):
    """Water along a polyline (simulator v2: a leakage trickle, a boil's plume, a backflow film): half
    width tapering linearly with the arc length from hw0 at the first point to hw1 at the last, or,
    with `widths` (one half width per point), interpolated between the points (a ragged film).
    sd = hw(s) - distance to the line, s the arc length of the nearest point on it.

    A coarse raster (CELL_M cells over the bounding box and PAD_M around it) holds each cell's distance
    to the line and its nearest segment. Within BAND_M of the outline (where membership and the outline
    are decided) the distance is exact: that segment and its two neighbours are tested; deep inside and
    farther out it is the raster's (within ~6 cm up to PAD_M; coarser beyond, where no caller looks).
    A query costs one raster look-up per point and three segment tests per point near the outline,
    whatever the channel's length."""

    points: np.ndarray  # (K, 2), K >= 2
    hw0: float
    hw1: float
    widths: np.ndarray | None = None  # (K,) half width at each point (overrides the linear taper)

    CELL_M = 0.05
    PAD_M = 1.6
    BAND_M = 0.1

    def __post_init__(self) -> None:
        from scipy.ndimage import distance_transform_edt

        p = np.asarray(self.points, dtype=np.float64)
        self.points = p
        seg = np.diff(p, axis=0)
        self._len = np.hypot(seg[:, 0], seg[:, 1])
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)])
        self.length_m = float(self._cum[-1])
        if self.widths is None:
            self._hw = self.hw0 + (self.hw1 - self.hw0) * self._cum / max(self.length_m, 1e-9)
        else:
            self._hw = np.asarray(self.widths, dtype=np.float64)
            self.hw0, self.hw1 = float(self._hw[0]), float(self._hw[-1])
        self._dhw = float(np.abs(np.diff(self._hw)).max()) if len(self._hw) > 1 else 0.0
        h = float(self._hw.max())
        self.bbox = (p[:, 0].min() - h, p[:, 1].min() - h, p[:, 0].max() + h, p[:, 1].max() + h)
        c = self.CELL_M
        self._x0, self._y0 = self.bbox[0] - self.PAD_M, self.bbox[1] - self.PAD_M
        nx = int(np.ceil((self.bbox[2] + self.PAD_M - self._x0) / c)) + 1
        ny = int(np.ceil((self.bbox[3] + self.PAD_M - self._y0) / c)) + 1
        # every segment drawn as dense dots labelled with its index; each cell -> nearest dot's segment
        free = np.ones((ny, nx), bool)
        lab = np.zeros((ny, nx), np.int32)
        for i in range(len(seg)):
            t = np.linspace(0.0, 1.0, max(2, int(np.ceil(self._len[i] / (0.5 * c))) + 1))
            ix = np.clip(np.round((p[i, 0] + t * seg[i, 0] - self._x0) / c).astype(int), 0, nx - 1)
            iy = np.clip(np.round((p[i, 1] + t * seg[i, 1] - self._y0) / c).astype(int), 0, ny - 1)
            free[iy, ix] = False
            lab[iy, ix] = i
        dist, (jy, jx) = distance_transform_edt(free, return_indices=True)
        self._seg_of = lab[jy, jx]
        self._dist = (dist * c).astype(np.float32)
        self._shape = (ny, nx)

    @property
    def hw(self) -> float:
        """The narrowest half width (thermal.annotate_contrasts samples a trickle at this scale)."""
        return float(self._hw.min())

    def _lookup(self, x: np.ndarray, y: np.ndarray):
        """Raster look-up at flat points: (distance, nearest segment)."""
        ny, nx = self._shape
        ix = np.clip(((x - self._x0) * (1.0 / self.CELL_M) + 0.5).astype(np.int64), 0, nx - 1)
        iy = np.clip(((y - self._y0) * (1.0 / self.CELL_M) + 0.5).astype(np.int64), 0, ny - 1)
        flat = iy * nx + ix
        coarse = self._dist.ravel()[flat].astype(np.float64)
        x1, y1 = self._x0 + (nx - 1) * self.CELL_M, self._y0 + (ny - 1) * self.CELL_M
        if x.size and (x.min() < self._x0 or y.min() < self._y0 or x.max() > x1 or y.max() > y1):
            # beyond the raster: the border cell's distance plus the way out to it
            ex = np.clip(self._x0 - x, 0, None) + np.clip(x - x1, 0, None)
            ey = np.clip(self._y0 - y, 0, None) + np.clip(y - y1, 0, None)
            coarse = coarse + np.hypot(ex, ey)
        return coarse, self._seg_of.ravel()[flat]

    def _exact(self, x: np.ndarray, y: np.ndarray, s0: np.ndarray):
        """(distance, arc length of the nearest point) testing segment s0 and its two neighbours."""
        best = np.full(x.size, np.inf)
        arc = np.zeros(x.size)
        nseg = len(self._len)
        for off in (-1, 0, 1):
            i = np.clip(s0 + off, 0, nseg - 1)
            ax, ay = self.points[i, 0], self.points[i, 1]
            bx, by = self.points[i + 1, 0] - ax, self.points[i + 1, 1] - ay
            ll = np.maximum(bx * bx + by * by, 1e-12)
            t = np.clip(((x - ax) * bx + (y - ay) * by) / ll, 0.0, 1.0)
            d = np.hypot(x - (ax + t * bx), y - (ay + t * by))
            better = d < best
            best = np.where(better, d, best)
            arc = np.where(better, self._cum[i] + t * self._len[i], arc)
        return best, arc

    def _hw_at(self, arc: np.ndarray) -> np.ndarray:
        if self.widths is None:
            return self.hw0 + (self.hw1 - self.hw0) * arc / max(self.length_m, 1e-9)
        return np.interp(arc, self._cum, self._hw)

    def along(self, x, y) -> np.ndarray:
        """Arc-length fraction (0 at the source, 1 at the end) of the nearest point on the line (exact
        within the band around the line, the nearest segment's start farther out)."""
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.float64)
        xf, yf = x.ravel(), y.ravel()
        coarse, s0 = self._lookup(xf, yf)
        arc = self._cum[s0]
        near = np.nonzero(coarse < self._hw.max() + self.BAND_M + 1.5 * self.CELL_M)[0]
        if near.size:
            arc[near] = self._exact(xf[near], yf[near], s0[near])[1]
        return (arc / max(self.length_m, 1e-9)).reshape(x.shape)

    def sd(self, x, y):
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.float64)
        xf, yf = x.ravel(), y.ravel()
        coarse, s0 = self._lookup(xf, yf)
        hw = self._hw[s0]
        out = hw - coarse
        # exact only around the outline (|distance - half width| within the band, with the raster's
        # error and the width's change along a segment): deep inside a wide film it changes nothing
        tol = self.BAND_M + 1.5 * self.CELL_M + self._dhw
        near = np.nonzero(np.abs(coarse - hw) < tol)[0]
        if near.size:
            d, arc = self._exact(xf[near], yf[near], s0[near])
            out[near] = self._hw_at(arc) - d
        return out.reshape(x.shape)

    def polygon(self) -> Polygon:
        from shapely.geometry import Point
        from shapely.ops import unary_union

        if np.ptp(self._hw) < 1e-9:
            return LineString(self.points).buffer(self.hw0, quad_segs=4)
        disks = [Point(*q).buffer(float(r), quad_segs=8) for q, r in zip(self.points, self._hw, strict=True)]
        u = unary_union([a.union(b).convex_hull for a, b in zip(disks[:-1], disks[1:], strict=False)])
        return u if u.geom_type == "Polygon" else max(u.geoms, key=lambda g: g.area)
