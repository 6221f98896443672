"""Merging detections of the same spot seen from overlapping frames (paper 4.4: 45 -> 21).

Consecutive thermal frames overlap (3 m/s, one frame every 2 s, a 17 m footprint), so one
seep is detected in several frames. Detections are joined when their ground outlines,
grown by `merge_m`, touch (union-find over an STRtree), and each joined group becomes one
area with its best view (the detection nearest its frame's centre, where the geometry is
best and the region is whole) and aggregate evidence over all views. `region_outline_px`
gives each detection's outline in frame pixels, which locate casts onto the ground.
`dry_share` weighs, per area, the views of the same spot that rank dropped because the LiDAR
saw them dry (a well cover, a car, a canopy): a spot most of whose views are dry is not a seep,
even when one view (a fragment at a frame edge, too small for the LiDAR to judge) got through.
"""

from __future__ import annotations

import math

import numpy as np
from shapely import STRtree
from shapely.geometry import Polygon


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _footprint(d: dict, merge_m: float):
    """A detection's ground outline grown by merge_m / 2 (a disc at its centre when the outline is degenerate)."""
    ring = np.asarray(d["outline_w"], dtype=float)
    p = Polygon(ring) if len(ring) >= 3 else None
    if p is None or not p.is_valid or p.area == 0:
        from shapely.geometry import Point

        p = Point(np.asarray(d["center_w"][:2], dtype=float)).buffer(max(merge_m, 0.05))
    return p.buffer(merge_m / 2.0)


def merge_detections(dets: list[dict], merge_m: float = 0.5) -> list[list[int]]:
    """dets: dicts with 'outline_w' ((N, 2) world xy ring) -> groups of indices."""
    polys = [_footprint(d, merge_m) for d in dets]
    parent = list(range(len(dets)))
    if not dets:
        return []
    tree = STRtree(polys)
    for i, p in enumerate(polys):
        for j in tree.query(p, predicate="intersects"):
            j = int(j)
            if j != i:
                a, b = _find(parent, i), _find(parent, j)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(len(dets)):
        groups.setdefault(_find(parent, i), []).append(i)
    return [sorted(g) for g in sorted(groups.values(), key=lambda g: min(g))]


def dry_share(dets: list[dict], groups: list[list[int]], dry_dets: list[dict], merge_m: float = 0.5) -> list[float]:
    """Per group of dets: the share of the spot's views, by ground area (area_m2), that were seen
    dry: the dry_dets whose footprints touch the footprint of one of the group's views (same rule
    as merge_detections), against the group's own views. 0.0 when no dry view touches it. A dry
    view touching two groups counts against both. dry_dets never join or bridge groups."""
    if not groups:
        return []
    if not dry_dets:
        return [0.0] * len(groups)
    dry_polys = [_footprint(d, merge_m) for d in dry_dets]
    tree = STRtree(dry_polys)
    out = []
    for g in groups:
        hit: set[int] = set()
        for i in g:
            hit.update(int(j) for j in tree.query(_footprint(dets[i], merge_m), predicate="intersects"))
        dry = sum(max(0.0, float(dry_dets[j].get("area_m2", 0.0))) for j in hit)
        own = sum(max(0.0, float(dets[i].get("area_m2", 0.0))) for i in g)
        out.append(dry / (dry + own) if dry + own > 0 else 0.0)
    return out


def aggregate(dets: list[dict], group: list[int]) -> dict:
    """One area from a group: best view + aggregate evidence (median over views)."""
    views = [dets[i] for i in group]
    best = min(views, key=lambda d: d.get("center_offset_px", 0.0))
    out = dict(best)
    for k in ("avg_intensity", "void_fraction", "delta_t_c", "mean_temp_c", "area_m2", "intensity_ratio",
              "flight_delta_t_c"):
        vals = [v[k] for v in views if isinstance(v.get(k), (int, float)) and math.isfinite(v[k])]
        out[k] = float(np.median(vals)) if vals else float("nan")
    out["score"] = float(np.mean([v["score"] for v in views]))
    out["n_views"] = len(views)
    out["frames"] = sorted({v["frame"] for v in views})
    out["best_frame"] = best["frame"]
    out["view_centers_w"] = [list(map(float, v["center_w"])) for v in views]
    # the area's point: median of the views' ground centres (robust to one bad view)
    c = np.median(np.array([v["center_w"] for v in views], dtype=float), axis=0)
    out["center_w"] = [float(x) for x in c]
    return out


def region_outline_px(reg, tol_px: float) -> np.ndarray:
    """(N, 2) outer contour of a region (imaging.dilation.RegionMask) in frame pixels (x, y),
    simplified by Douglas-Peucker with tolerance tol_px."""
    import cv2

    m = np.pad(reg.mask.astype(np.uint8), 1)
    cs, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cs:
        return np.zeros((0, 2))
    c = max(cs, key=cv2.contourArea)
    if tol_px > 0 and len(c) > 8:
        c = cv2.approxPolyDP(c, tol_px, True)
    pts = c.reshape(-1, 2).astype(np.float64) - 1.0 + np.array([reg.x, reg.y])
    return pts
