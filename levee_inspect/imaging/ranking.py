"""Per-region evidence and the ranking rules of the `rank` stage (paper 3.4, 4.4).

The paper multiplies each dilated mask with the point-cloud intensity image, takes the
mean echo intensity Avg_mask_i inside it, and sorts ascending: "lower values of Avg
indicate higher water content, [which] signifies a higher potential risk level". Pixels
with no LiDAR return count as zero (water returns nothing). Beyond the paper this module
also measures the void fraction, the temperature contrast against a ring around the region
(flowing seep water stays near the river temperature, standing puddles drift to ambient),
and the region's mean temperature, and offers score rules that combine them.

Two rules adapt the evidence to how the network draws a mask (issue 14: the v2 weights outline
a whole seep, the v1 weights its coldest fragments):
- `core_temperature`: the region's low percentile for cold water (high for warm) instead of its
  mean. A mask that covers a seep out to its wet margin averages the water with ground at
  nearly the ground's temperature, while its core stays at the water's; a fragment mask is a
  core already, and its percentile only adds the frame noise.
- `lidar_dry`: a region the LiDAR resolves (enough ground under the sample) whose mean intensity
  is not clearly darker than the ground around it is dry (a well cover, a car, a canopy): the
  benefit of the doubt the evidence score gives a region without water evidence is for what the
  LiDAR cannot see (a trickle narrower than its cells), not for what it saw dry. How much darker
  "clearly" is depends on the mask: the ring around a whole-object mask lies on the ground
  outside it, the ring around a fragment of a larger wet patch partly on the patch.
- `lacks_local_contrast`: a region the LiDAR cannot judge (smaller or narrower than its cells, or a
  flight without LiDAR) has no water evidence of its own; it must then stand out from its ring by a
  contrast in the hazard's direction, as a seep or trickle does and a patch of cooler ground does not.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from levee_inspect.imaging.dilation import RegionMask


def ring_mask(region_full: np.ndarray, inner_px: int, width_px: int) -> np.ndarray:
    """A band of width_px pixels starting inner_px outside the region (bool, same shape)."""
    k1 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * inner_px + 1, 2 * inner_px + 1))
    k2 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * (inner_px + width_px) + 1,) * 2)
    m = region_full.astype(np.uint8)
    inner = cv2.dilate(m, k1) > 0 if inner_px > 0 else region_full
    outer = cv2.dilate(m, k2) > 0
    return outer & ~inner


def _in_window(region: RegionMask, y0: int, x0: int, shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape, dtype=bool)
    out[region.y - y0:region.y - y0 + region.h, region.x - x0:region.x - x0 + region.w] = region.mask
    return out


def measure_region(
    region: RegionMask,
    raw_region: RegionMask | None,
    intensity8: np.ndarray,
    void: np.ndarray,
    temp_c: np.ndarray,
    gsd_m: float,
    ring_inner_px: int = 3,
    ring_width_px: int = 6,
    core_pct: float = 10.0,
) -> dict:
    """Evidence for one region.

    region: the dilated mask (used for the LiDAR sample, as the paper).
    raw_region: the undilated mask (used for temperatures and area); defaults to region.
    intensity8: (H, W) float32 LiDAR intensity image in the thermal grid, 0..255, NaN where
        the frame sees nothing of the LiDAR (outside its coverage).
    void: (H, W) bool, True where the LiDAR had no return though it should have (true void).
    temp_c: (H, W) float32 deg C.
    core_pct: the percentiles t_low_c (core_pct) and t_high_c (100 - core_pct) of the undilated
        region's temperatures (`core_temperature` picks one by polarity).
    """
    if not 0.0 <= core_pct <= 50.0:
        raise ValueError(f"core_pct must be in [0, 50], got {core_pct}")
    raw_region = raw_region or region
    # work in a window around the region that holds its ring, not on the whole frame (the same
    # pixels in the same order: identical results, a few times faster per region)
    h, w = temp_c.shape
    pad = ring_inner_px + ring_width_px + 1
    x0 = max(0, min(region.x, raw_region.x) - pad)
    y0 = max(0, min(region.y, raw_region.y) - pad)
    x1 = min(w, max(region.x + region.w, raw_region.x + raw_region.w) + pad)
    y1 = min(h, max(region.y + region.h, raw_region.y + raw_region.h) + pad)
    win = (slice(y0, y1), slice(x0, x1))
    intensity8, void, temp_c = intensity8[win], void[win], temp_c[win]
    dm = _in_window(region, y0, x0, temp_c.shape)
    rm = _in_window(raw_region, y0, x0, temp_c.shape)
    sample = intensity8[dm]
    covered = np.isfinite(sample)
    vals = np.where(covered, sample, 0.0)
    vvals = void[dm]
    # voids count as zero (paper); NaN (no LiDAR coverage at all) is left out of the mean
    vals = np.where(vvals, 0.0, vals)
    n_cov = int((covered | vvals).sum())
    avg = float(vals[covered | vvals].mean()) if n_cov else float("nan")
    void_frac = float(vvals.mean()) if vvals.size else 0.0
    t_in = temp_c[rm]
    ring = ring_mask(rm, ring_inner_px, ring_width_px)
    t_ring = temp_c[ring]
    t_ring = t_ring[np.isfinite(t_ring)]
    # the LiDAR intensity of the surroundings: wet ground is darker than the same ground dry,
    # so Avg relative to the ring is robust to the material (road, grass, bare soil)
    ring_cov = ring & (np.isfinite(intensity8) | void)
    ring_vals = np.where(void[ring_cov], 0.0, np.nan_to_num(intensity8[ring_cov]))
    ring_avg = float(ring_vals.mean()) if ring_vals.size else float("nan")
    mean_t = float(np.nanmean(t_in)) if t_in.size else float("nan")
    ring_t = float(np.median(t_ring)) if t_ring.size else float("nan")
    ys, xs = np.nonzero(rm)
    # the region's width: its thickest point, 2 x the largest distance to the outside - 1 px (a pixel's
    # distance is to the nearest outside pixel centre); a 5 m long, 8 cm wide trickle is 8 cm wide however
    # long it is, and its area says nothing about whether a LiDAR cell can resolve it
    dmax = float(cv2.distanceTransform(np.pad(rm, 1).astype(np.uint8), cv2.DIST_L2, 5).max()) if xs.size else 0.0
    width_px = max(2.0 * dmax - 1.0, 0.0)
    t_fin = t_in[np.isfinite(t_in)]
    t_low, t_high = (np.percentile(t_fin, [core_pct, 100.0 - core_pct]) if t_fin.size else (float("nan"),) * 2)
    return {
        "avg_intensity": avg,
        "ring_intensity": ring_avg,
        "intensity_ratio": avg / ring_avg if math.isfinite(avg) and math.isfinite(ring_avg) and ring_avg > 1 else float("nan"),
        "void_fraction": void_frac,
        "lidar_coverage": float(n_cov / max(1, dm.sum())),
        "mean_temp_c": mean_t,
        "ring_temp_c": ring_t,
        "delta_t_c": mean_t - ring_t if math.isfinite(ring_t) else float("nan"),
        "min_temp_c": float(np.nanmin(t_in)) if t_in.size else float("nan"),
        "t_low_c": float(t_low),
        "t_high_c": float(t_high),
        "area_px": int(rm.sum()),
        "area_m2": float(rm.sum()) * gsd_m * gsd_m,
        "lidar_area_m2": float(dm.sum()) * gsd_m * gsd_m,  # the ground the LiDAR sample covers
        "width_m": width_px * gsd_m,
        "centroid_px": [float((xs + x0).mean()), float((ys + y0).mean())] if xs.size else [float("nan")] * 2,
        "bbox_px": [raw_region.x, raw_region.y, raw_region.w, raw_region.h],
        "dilated": bool(region.dilated),
    }


def flight_reference(frame_meta: list[dict], polarity: str, warm_reference: str = "p90",
                     cold_reference: str = "p10") -> float:
    """The flight's ground reference for the thermal evidence (deg C, or the frames' own units): the
    median over frames of one per-frame statistic (enhance's t_p10_c / t_median_c / t_p90_c), NaN
    when no frame has it.

    cold (summer): "p10", each frame's 10th percentile, what dry ground gets down to (shade,
    vegetation, moist soil), or "median", the ground itself. The 10th percentile lies in the cool
    tail as soon as shade or canopy covers a tenth of the frame (a tree line): backflow in a ditch
    then sits at or above the reference although it stands 9-12 C below the sunlit ground around
    it. With the median, though, most summer regions the network flags earn the full thermal
    evidence and pass without water evidence (more false alarms on the development flights,
    docs/dnanet.md), so "p10" is the rank stage's default.
    warm (winter): "p90", what frozen ground gets up to, or "median", the frozen ground itself. The
    90th percentile of a winter frame lies in its warm tail as soon as warm water covers a tenth of
    it (a ditch of backflow, the river): a seep only partly wetting the frozen ground around it is
    then no warmer than the reference, although it stands 3-4 C above its ring. With the whole-seep
    masks of the v2 weights the LiDAR's dry judgement, not the reference, keeps sunlit or heated
    dry objects out (configs/dnanet_v2.yaml; docs/dnanet.md).
    both: the median."""
    if polarity == "warm":
        if warm_reference not in ("p90", "median"):
            raise ValueError(f"unknown warm reference {warm_reference!r} (allowed: p90, median)")
        key = "t_p90_c" if warm_reference == "p90" else "t_median_c"
    elif polarity == "cold":
        if cold_reference not in ("p10", "median"):
            raise ValueError(f"unknown cold reference {cold_reference!r} (allowed: p10, median)")
        key = "t_p10_c" if cold_reference == "p10" else "t_median_c"
    elif polarity == "both":
        key = "t_median_c"
    else:
        raise ValueError(f"unknown polarity {polarity!r} (allowed: cold, warm, both)")
    vals = [m[key] for m in frame_meta if m.get(key) is not None and math.isfinite(m[key])]
    return float(np.median(vals)) if vals else float("nan")


def core_temperature(ev: dict, polarity: str, t_ref_c: float = float("nan")) -> float:
    """The region's water temperature for the thermal evidence: its low percentile (t_low_c) for
    cold water, its high one (t_high_c) for warm; "both": whichever lies farther from t_ref_c
    (the mean when t_ref_c is unknown). Falls back to mean_temp_c when the percentiles are missing."""
    lo, hi = ev.get("t_low_c"), ev.get("t_high_c")
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return ev.get("mean_temp_c", float("nan"))
    if polarity == "cold":
        return float(lo)
    if polarity == "warm":
        return float(hi)
    if polarity == "both":
        ref = t_ref_c if math.isfinite(t_ref_c) else ev.get("mean_temp_c", float("nan"))
        if not math.isfinite(ref):
            return ev.get("mean_temp_c", float("nan"))
        return float(lo) if abs(lo - ref) >= abs(hi - ref) else float(hi)
    raise ValueError(f"unknown polarity {polarity!r} (allowed: cold, warm, both)")


def lidar_resolves(ev: dict, min_area_m2: float, min_width_m: float = 0.0) -> bool:
    """True when the LiDAR can judge the region: a LiDAR flight, a LiDAR sample over at least min_area_m2
    of ground (lidar_area_m2, else area_m2) and a region at least min_width_m wide (width_m, when measured)."""
    if ev.get("lidar") is False:
        return False
    area = ev.get("lidar_area_m2", ev.get("area_m2", 0.0))
    width = ev.get("width_m")
    if width is not None and math.isfinite(width) and width < min_width_m:
        return False
    return bool(area >= min_area_m2)


def local_contrast(ev: dict, polarity: str) -> float:
    """The region's contrast to its ring in the hazard's direction (deg C; cold: ring minus region, warm:
    region minus ring, both: its size); NaN without a ring."""
    dt = ev.get("delta_t_c", float("nan"))
    if dt is None or not math.isfinite(dt):
        return float("nan")
    return {"cold": -dt, "warm": dt, "both": abs(dt)}[polarity]


def lacks_local_contrast(ev: dict, polarity: str, min_contrast_c: float, min_area_m2: float,
                         min_width_m: float = 0.0) -> bool:
    """True when a region the LiDAR cannot judge (lidar_resolves False: too small, too narrow, or no LiDAR on
    the flight) is not at least min_contrast_c colder (warm: warmer) than its ring. Such a region has no
    water evidence of its own, so its ring is the only local evidence: a seep or trickle stands out from
    the ground right beside it, a patch of cooler ground does not. A region the LiDAR resolves is judged by
    the LiDAR (lidar_dry) instead. A region without a ring (NaN contrast) lacks it."""
    if lidar_resolves(ev, min_area_m2, min_width_m):
        return False
    return not local_contrast(ev, polarity) >= min_contrast_c


def lidar_dry(ev: dict, dry_ratio: float, min_area_m2: float, min_width_m: float = 0.0) -> bool:
    """True when the LiDAR saw the region dry: a LiDAR flight (ev["lidar"] not False), a LiDAR
    sample over at least min_area_m2 of ground (lidar_area_m2, else area_m2), a region at least
    min_width_m wide (width_m, when measured), and a mean intensity (voids as zero) at least
    dry_ratio of the ring's. Wet ground and water are darker than the ground around them; a region
    too small or too narrow for the LiDAR's cells (a 3-10 cm trickle is one cell's fraction wide
    however long it runs), or with no ring to compare with, is never judged dry."""
    ratio = ev.get("intensity_ratio", float("nan"))
    if ratio is None or not math.isfinite(ratio):
        return False
    return bool(lidar_resolves(ev, min_area_m2, min_width_m) and ratio >= dry_ratio)


def score(ev: dict, rule: str, polarity: str = "cold", delta_t_ref_c: float = 8.0, avg_ref: float = 60.0) -> float:
    """Urgency score, higher = more urgent.

    paper:    -Avg (ascending Avg = descending score)
    evidence: thermal evidence (the region's temperature against the flight's usual
              ground temperature, in the expected direction (polarity cold / warm; both: either),
              relative to delta_t_ref_c) times
              (0.4 + 0.6 x water evidence: Avg darker than the ring of ground around the
              region, or voids), so a sunlit-ring "cold" well cover, a canopy or a car on a dry
              road ranks below cold seep water. A region of a flight without LiDAR
              (ev["lidar"] False) has no water evidence: it scores on the thermal evidence alone.
    """
    avg = ev["avg_intensity"]
    if rule == "paper":
        return -avg if math.isfinite(avg) else -255.0
    if rule == "evidence":
        # thermal evidence: how far the region's water is from the flight's usual ground
        # temperature. Flowing seep water stays near its source (river / groundwater)
        # temperature, while a wet patch next to hot asphalt or under a canopy is only locally
        # cold, so the flight-wide reference is preferred to the ring when it is known.
        fdt = ev.get("flight_delta_t_c", float("nan"))
        use_dt = fdt if fdt is not None and math.isfinite(fdt) else ev.get("delta_t_c", float("nan"))
        ratio = ev.get("intensity_ratio", float("nan"))
        if ratio is not None and math.isfinite(ratio):
            water = min(1.0, max(0.0, 1.0 - ratio))
        else:  # no surroundings to compare with: the absolute Avg against a typical dry ground
            water = 1.0 - min(1.0, (avg if math.isfinite(avg) else avg_ref) / (2 * avg_ref))
        water = max(water, ev.get("void_fraction", 0.0))
        if not math.isfinite(use_dt):
            dt = 0.0
        else:  # "both": a contrast of either sign counts
            dt = {"cold": -use_dt, "warm": use_dt, "both": abs(use_dt)}[polarity]
        thermal = max(0.0, min(1.5, dt / delta_t_ref_c))
        if ev.get("lidar") is False:
            return float(thermal)
        # a sparse LiDAR cannot see a 5 cm trickle: water evidence raises the score, its absence
        # does not zero a strong thermal anomaly
        return float(thermal * (0.4 + 0.6 * water))
    raise ValueError(f"unknown ranking rule {rule!r} (allowed: paper, evidence)")


def urgency(rank_score: float, ev: dict, rule: str, avg_cut: float) -> str:
    """high / medium / low for map colours: 'high' is the paper's Avg < cut water criterion."""
    avg = ev["avg_intensity"]
    wet = math.isfinite(avg) and avg < avg_cut
    if rule == "paper":
        return "high" if wet else ("medium" if math.isfinite(avg) and avg < 2 * avg_cut else "low")
    # evidence rule: its score (>= 0.7: strong cold water evidence) or the paper's wet criterion
    if rank_score >= 0.7 or (wet and rank_score >= 0.4):
        return "high"
    if wet or rank_score >= 0.45:
        return "medium"
    return "low"
