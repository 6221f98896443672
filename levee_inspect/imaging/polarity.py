"""Which way seep water contrasts with the land-side ground: the flight decides (issue 16).

Water that seeps through a levee comes from the river or from groundwater and stays near its
source temperature: colder than the sunlit land-side ground in a summer flood, warmer than
frozen or snow-covered ground in winter. The flight sees both: the LiDAR marks water (true
voids: no return where the scanner should have had one, and class-9 returns), and bare low
ground (returns, no void, no tall object: DSM - DTM small) is the land-side slope and toe.

Public API
----------
water_raster(rasters, window_m=5.0, ratio=0.4) -> (rows, cols) bool
    Flight level, on the LiDAR grid: the cells the LiDAR marks as water: true voids, class-9
    returns, and cells whose intensity or return count is below `ratio` x the median of the
    cells within window_m (water absorbs the 905 nm pulse and returns little: paper 3.4).
frame_samples(cam, pose, rasters, water, temp_c, step_px=8, erode_cells=1, max_object_m=0.5) -> dict
    One frame: rays every step_px pixels through the thermal pose onto the DSM, the LiDAR
    class of each ray's cell (water / ground / neither) and the frame's temperature there.
    Returns {"water_c": (n,) float32, "ground_c": (m,) float32}.
compact_anomalies(temp_c, k_sigma=4.0, ...) -> {"cold": score, "warm": score, "n_cold", "n_warm"}
    The fallback evidence: compact blobs that stand out from the frame's local background,
    scored by |contrast| x sqrt(area) over the strongest few of each sign.
decide(water_by_frame, ground_c, anomalies=None, min_water_px=200, min_ground_px=500,
       min_tail_excess=0.10, min_agreement=0.6, min_anomaly_ratio=1.5) -> dict
    The decision and its evidence (see decide's docstring for the rule).
thermal_water_samples(temp_c, window_px=9, ratio=0.5, min_frac=0.05, ...) -> dict
    Without LiDAR, one frame: the water body as the frame's large smooth low-texture region
    (the plume stage's water_from_thermal per frame), its samples and the ground's outside it.
water_body_tails(water_by_frame, k_sigma=3.0) -> dict
    The water body's own warm / cold tails about each frame's water level.
decide_thermal(water_by_frame, ground_c, radiometric, anomalies=None, ...) -> dict
    The decision without LiDAR: the water body's tails, then frozen ground, then decide's
    fallbacks (see its docstring).

Conventions: temperatures in deg C (NaN = no data); "cold" means the hazard water is colder than
the ground (enhance inverts so cold is bright), "warm" the reverse.
"""

from __future__ import annotations

import math

import numpy as np

POLARITIES = ("cold", "warm")


def local_median(values: np.ndarray, win: int) -> np.ndarray:
    """Median of the win x win neighbourhood of every cell (edges replicated), of a non-negative
    raster. Computed on 256 levels up to the positive values' 99.9th percentile (OpenCV's
    constant-time histogram median): within 0.2 % of that level of the exact median, and
    hundreds of times faster than scipy's rank filter on a 30 x 30 window (34 s on the full
    preset's 2681 x 2002 LiDAR grid, against 0.1 s). Integer rasters of at most 255 levels
    (return counts) come out exact."""
    import cv2

    a = np.asarray(values, dtype=np.float32)
    pos = a[a > 0]
    if not pos.size:
        return np.zeros_like(a)
    hi = float(np.percentile(pos, 99.9))
    step = max(hi / 255.0, 1e-12)
    if np.allclose(pos, np.rint(pos)) and hi <= 255:
        step = 1.0  # integer levels: exact
    q = np.clip(np.rint(a / step), 0, 255).astype(np.uint8)
    win = max(3, int(win) | 1)
    return cv2.medianBlur(q, win).astype(np.float32) * np.float32(step)


def water_raster(rasters: dict, window_m: float = 5.0, ratio: float = 0.4) -> np.ndarray:
    """(rows, cols) bool on the LiDAR grid: void | class-9 returns | intensity or return count
    below ratio x its median over a window_m neighbourhood (see the module docstring)."""
    inten = np.nan_to_num(np.asarray(rasters["intensity"].values, dtype=np.float32), nan=0.0)
    cnt = np.asarray(rasters["count"].values, dtype=np.float32)
    cell = float(rasters["intensity"].cell_m)
    win = max(3, int(round(window_m / cell)) | 1)
    ref_i = local_median(inten, win)
    ref_c = local_median(cnt, win)
    dark = (ref_i > 0) & (inten < ratio * ref_i)
    sparse = (ref_c > 0) & (cnt < ratio * ref_c)
    void = np.asarray(rasters["void"].values, dtype=bool)
    wet = np.asarray(rasters["water_count"].values) > 0
    return void | wet | dark | sparse


def frame_samples(cam, pose, rasters: dict, water: np.ndarray, temp_c: np.ndarray, step_px: int = 8,
                  erode_cells: int = 1, max_object_m: float = 0.5) -> dict:
    """Water and ground temperatures of one frame (see the module docstring).

    rasters: {name: geometry.rasters.Raster} with dsm_m, dtm_m, count (the lidar stage's
    rasters); water: water_raster() on the same grid. The ground is eroded by erode_cells ray
    cells (it is plentiful) so that a misregistration of a few pixels (the nominal mount) does
    not put water edges into it; the water (small: trickles, boils) is kept whole.
    """
    import cv2

    from levee_inspect.geometry.alignment import sample_raster_through_pixels

    t = np.asarray(temp_c, dtype=np.float32)
    h, w = t.shape
    vv, uu = np.mgrid[0:h:step_px, 0:w:step_px]
    sub = vv.shape
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64) + (step_px - 1) / 2.0
    want = {k: rasters[k] for k in ("dsm_m", "dtm_m", "count")}
    want["water"] = rasters["dsm_m"].with_values(np.asarray(water, dtype=np.float32))
    s, _pts = sample_raster_through_pixels(cam, pose, uv, want, rasters["dsm_m"])
    hit = np.isfinite(s["dsm_m"])
    wet = hit & (np.nan_to_num(s["water"]) > 0.5)
    height = np.nan_to_num(s["dsm_m"] - s["dtm_m"], nan=np.inf)
    water = wet.reshape(sub)
    ground = (hit & ~wet & (np.nan_to_num(s["count"]) > 0) & (height < max_object_m)).reshape(sub)
    if erode_cells > 0:
        k = np.ones((2 * erode_cells + 1,) * 2, np.uint8)
        ground = cv2.erode(ground.astype(np.uint8), k, borderValue=0) > 0
    tv = t[np.clip(vv + step_px // 2, 0, h - 1), np.clip(uu + step_px // 2, 0, w - 1)]
    fin = np.isfinite(tv)
    return {"water_c": tv[water & fin].astype(np.float32), "ground_c": tv[ground & fin].astype(np.float32)}


def compact_anomalies(temp_c: np.ndarray, k_sigma: float = 4.0, reduce: int = 4, window: int = 15,
                      min_px: int = 2, max_frac: float = 0.02, top: int = 5) -> dict:
    """Compact thermal anomalies of either sign in one frame (the fallback evidence).

    The frame is reduced `reduce` times (area mean), its local background is a median over
    window x window reduced pixels, and residuals beyond k_sigma robust sigmas (1.4826 MAD)
    form blobs; a blob counts when it has min_px..max_frac of the frame and fills at least a
    third of its bounding box (compact, not a road edge or a field boundary). Each sign's score
    is the sum over its `top` strongest blobs of |mean residual| x sqrt(area).
    """
    import cv2
    from scipy.ndimage import median_filter

    t = np.asarray(temp_c, dtype=np.float32)
    fin = np.isfinite(t)
    if fin.mean() < 0.5:
        return {"cold": 0.0, "warm": 0.0, "n_cold": 0, "n_warm": 0}
    t = np.where(fin, t, np.float32(np.median(t[fin])))
    h, w = t.shape
    small = cv2.resize(t, (max(1, w // reduce), max(1, h // reduce)), interpolation=cv2.INTER_AREA)
    bg = median_filter(small, size=window, mode="nearest")
    r = small - bg
    mad = float(np.median(np.abs(r - np.median(r))))
    sigma = max(1.4826 * mad, 0.05)
    out = {}
    for sign, name in ((-1.0, "cold"), (1.0, "warm")):
        m = (sign * r > k_sigma * sigma).astype(np.uint8)
        n, lab, stats, _c = cv2.connectedComponentsWithStats(m, connectivity=8)
        scores = []
        for i in range(1, n):
            x, y, bw, bh, area = stats[i]
            if area < min_px or area > max_frac * r.size or area < (bw * bh) / 3.0:
                continue
            contrast = float(np.abs(r[lab == i]).mean())
            scores.append(contrast * math.sqrt(area * reduce * reduce))
        scores.sort(reverse=True)
        out[name] = float(sum(scores[:top]))
        out[f"n_{name}"] = len(scores)
    return out


def _med(a: np.ndarray) -> float | None:
    return float(np.median(a)) if a.size else None


def _tails(w: np.ndarray, g10: float, g90: float) -> tuple[float, float]:
    return (float((w < g10).mean()), float((w > g90).mean())) if w.size else (0.0, 0.0)


def decide(water_by_frame: list[np.ndarray], ground_c: np.ndarray, anomalies=None, min_water_px: int = 200,
           min_ground_px: int = 500, min_tail_excess: float = 0.10, min_agreement: float = 0.6,
           min_anomaly_ratio: float = 1.5) -> dict:
    """The flight's polarity and its evidence.

    water_by_frame: per frame, its water samples (deg C); ground_c: every ground sample of the
    flight. anomalies: the flight's summed compact_anomalies ({"cold", "warm", "n_cold",
    "n_warm"}), a callable returning it (called only when the water evidence is weak), or None.

    The LiDAR's water cells hold the seep water, but also wet ground at air temperature: the
    water's median can sit on the ground's. The seep water is a tail: with g10 / g90 the
    ground's 10th / 90th percentiles, f_cold = share of water samples below g10 and f_warm =
    share above g90 (about 0.1 each for water that is just ground).

    Rule:
    1. water vs ground: with at least min_water_px water and min_ground_px ground samples and
       |f_cold - f_warm| >= min_tail_excess, and at least min_agreement of the frames with >= 20
       water samples leaning the same way, polarity "cold" when f_cold > f_warm, else "warm"
       (basis "water_vs_ground", strength "strong"). The margin reported is the median of the
       winning tail minus the ground's median.
    2. Otherwise the evidence is weak, and the reason says why; the sign of the strongest compact
       anomalies decides when one sign's score is at least min_anomaly_ratio times the other's
       (basis "compact_anomalies").
    3. Otherwise the weak tail excess's sign when there is one (basis "weak_water_tails"), and
       "cold" (the paper's summer flood) when there is nothing at all (basis "default_cold").
    """
    frames = [np.asarray(w, dtype=np.float64) for w in water_by_frame]
    water_c = np.concatenate(frames) if frames else np.zeros(0)
    ground_c = np.asarray(ground_c, dtype=np.float64)
    tw, tg = _med(water_c), _med(ground_c)
    ev = {"water_median_c": tw, "ground_median_c": tg, "n_water_px": int(water_c.size),
          "n_ground_px": int(ground_c.size), "anomalies": None,
          "thresholds": {"min_water_px": min_water_px, "min_ground_px": min_ground_px,
                         "min_tail_excess": min_tail_excess, "min_agreement": min_agreement,
                         "min_anomaly_ratio": min_anomaly_ratio}}
    excess = 0.0
    why = []
    if ground_c.size:
        g10, g90 = (float(v) for v in np.percentile(ground_c, [10, 90]))
        f_cold, f_warm = _tails(water_c, g10, g90)
        excess = f_cold - f_warm
        lean = [np.sign(np.subtract(*_tails(w, g10, g90))) for w in frames if w.size >= 20]
        want = np.sign(excess)
        agreement = float(np.mean([s == want for s in lean])) if lean and want else None
        tail = water_c[water_c < g10] if excess > 0 else water_c[water_c > g90]
        ev.update(ground_p10_c=g10, ground_p90_c=g90, f_cold=f_cold, f_warm=f_warm, tail_excess=excess,
                  frames_with_water=len(lean), frame_agreement=agreement,
                  seep_water_c=_med(tail), margin_c=(_med(tail) - tg) if tail.size else None)
        if agreement is not None and agreement < min_agreement:
            why.append(f"only {agreement:.0%} of {len(lean)} frames agree (< {min_agreement:.0%})")
    if water_c.size < min_water_px:
        why.append(f"{water_c.size} water samples (< {min_water_px})")
    if ground_c.size < min_ground_px:
        why.append(f"{ground_c.size} ground samples (< {min_ground_px})")
    if ground_c.size and water_c.size and abs(excess) < min_tail_excess:
        why.append(f"water tails cold {ev['f_cold']:.2f} vs warm {ev['f_warm']:.2f} (|difference| < {min_tail_excess})")
    if not why:
        pol = "cold" if excess > 0 else "warm"
        return {"polarity": pol, "basis": "water_vs_ground", "strength": "strong",
                "reason": f"seep water {ev['seep_water_c']:.2f} C vs land-side ground {tg:.2f} C "
                          f"({ev['margin_c']:+.2f} C; {ev['f_cold']:.0%} of {water_c.size} water samples below the "
                          f"ground's 10th percentile, {ev['f_warm']:.0%} above its 90th; {ground_c.size} ground "
                          f"samples): water is {'colder' if pol == 'cold' else 'warmer'}",
                "evidence": ev}
    weak = "; ".join(why)
    a = (anomalies() if callable(anomalies) else anomalies) or {}
    ev["anomalies"] = a or None
    ac, aw = float(a.get("cold", 0.0)), float(a.get("warm", 0.0))
    if max(ac, aw) > 0 and max(ac, aw) >= min_anomaly_ratio * min(ac, aw):
        pol = "cold" if ac > aw else "warm"
        return {"polarity": pol, "basis": "compact_anomalies", "strength": "weak",
                "reason": f"water evidence weak ({weak}); the strongest compact anomalies are {pol} "
                          f"(score cold {ac:.0f} vs warm {aw:.0f})", "evidence": ev}
    if excess:
        pol = "cold" if excess > 0 else "warm"
        return {"polarity": pol, "basis": "weak_water_tails", "strength": "weak",
                "reason": f"water evidence weak ({weak}) and compact anomalies undecided (cold {ac:.0f} vs warm "
                          f"{aw:.0f}); the weak water tails' sign decides", "evidence": ev}
    return {"polarity": "cold", "basis": "default_cold", "strength": "none",
            "reason": f"no usable evidence ({weak or 'nothing seen'}); default cold (summer flood, the paper)",
            "evidence": ev}


def describe(decision: dict | None, used: set[str] | None = None) -> list[str]:
    """Report lines for a decision (the polarity stage's run.json record) and the polarity the
    enhance stage used (an explicit config overrides the decision; said when they differ)."""
    if not decision:
        return []
    lines = [f"Polarity decided from the flight: {decision['polarity']} ({decision['basis']}, evidence "
             f"{decision['strength']}): {decision['reason']}."]
    if (decision.get("evidence") or {}).get("water_source") == "thermal_texture":
        lines.append("No LiDAR on this flight: the water came from the thermal texture (the frames' large smooth "
                     "regions), not from LiDAR (docs/polarity.md, Without LiDAR).")
    if decision.get("strength") != "strong":
        lines.append("The water evidence was too weak to decide on; the documented fallback rule chose "
                     "(docs/polarity.md). Check the season: configs/winter.yaml forces warm.")
    others = sorted((used or set()) - {decision["polarity"]})
    if others:
        lines.append(f"Overridden by the config: enhance used polarity {', '.join(others)} although the flight's "
                     f"evidence says {decision['polarity']}.")
    return lines


# --- without LiDAR: the water body from the thermal texture (issue 16, docs/polarity.md "Without LiDAR") ---

def thermal_water_samples(temp_c: np.ndarray, window_px: int = 9, ratio: float = 0.5, min_frac: float = 0.05,
                          close_px: int = 5, erode_px: int = 4, step_px: int = 8) -> dict:
    """One frame without LiDAR: the water body as the large smooth low-texture region of the
    frame (the plume stage's water_from_thermal, run on the frame with a pixel as the cell:
    local std over window_px below ratio x the frame's median local std, closed over close_px,
    components of at least min_frac of the frame; touching the frame edge is fine).

    Returns {"water_c": the frame's values every step_px pixels inside the body eroded by
    erode_px, "ground_c": those outside the body dilated by erode_px, "water_frac": the body's
    share of the frame}."""
    import cv2

    from levee_inspect.imaging.water_plume import PlumeConfig, water_from_thermal

    t = np.asarray(temp_c, dtype=np.float32)
    cfg = PlumeConfig(smooth_window_m=float(window_px), smooth_ratio=ratio, close_m=float(close_px),
                      min_water_m2=float(min_frac * t.size))
    body, _info = water_from_thermal(t, 1.0, cfg)
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * erode_px + 1,) * 2)
    inner = cv2.erode(body.astype(np.uint8), k, borderValue=1) > 0 if erode_px > 0 else body
    outer = cv2.dilate(body.astype(np.uint8), k) > 0 if erode_px > 0 else body
    o = step_px // 2
    tv = t[o::step_px, o::step_px]
    fin = np.isfinite(tv)
    return {"water_c": tv[inner[o::step_px, o::step_px] & fin].astype(np.float32),
            "ground_c": tv[~outer[o::step_px, o::step_px] & fin].astype(np.float32),
            "water_frac": float(body.mean())}


def water_body_tails(water_by_frame: list[np.ndarray], k_sigma: float = 3.0, min_px: int = 50) -> dict:
    """The water body's own tails: per frame with at least min_px water samples, its level (median)
    and spread (1.4826 x MAD); f_warm / f_cold = share of the pooled samples more than k_sigma
    spreads above / below their frame's level. A frame leans warm (cold) when its own f_warm is
    larger (smaller) than its f_cold. Per-frame levels: non-radiometric frames drift in offset."""
    z, lean = [], []
    for w in water_by_frame:
        w = np.asarray(w, dtype=np.float64)
        w = w[np.isfinite(w)]
        if w.size < min_px:
            continue
        lvl = float(np.median(w))
        spr = max(1.4826 * float(np.median(np.abs(w - lvl))), 1e-6)
        zi = (w - lvl) / spr
        z.append(zi)
        lean.append(float(np.sign((zi > k_sigma).mean() - (zi < -k_sigma).mean())))
    zz = np.concatenate(z) if z else np.zeros(0)
    f_warm = float((zz > k_sigma).mean()) if zz.size else 0.0
    f_cold = float((zz < -k_sigma).mean()) if zz.size else 0.0
    want = float(np.sign(f_warm - f_cold))
    leaning = [s for s in lean if s]
    agreement = float(np.mean([s == want for s in leaning])) if leaning and want else None
    return {"frames_with_body": len(z), "n_water_px": int(zz.size), "k_sigma": k_sigma, "f_warm": f_warm,
            "f_cold": f_cold, "frames_leaning": len(leaning), "frame_agreement": agreement}


def decide_thermal(water_by_frame: list[np.ndarray], ground_c: np.ndarray, radiometric: bool, anomalies=None,
                   k_sigma: float = 3.0, min_frames: int = 3, min_tail_ratio: float = 2.0,
                   min_tail_share: float = 0.01, min_agreement: float = 0.6, frozen_ground_c: float = -2.0,
                   fallback: dict | None = None) -> dict:
    """The flight's polarity without LiDAR (surface dem / flat), from the thermal frames alone.

    water_by_frame: per frame, thermal_water_samples' water_c (empty where the frame shows no
    water body); ground_c: every frame's samples outside its water body; radiometric: the
    frames are in deg C (not relative counts or grey levels). fallback: decide's keyword
    thresholds (min_anomaly_ratio ...), used when neither rule below holds.

    Rule:
    1. The water body's tails (water_body_tails): with at least min_frames frames showing a
       body, the larger tail share at least min_tail_share and min_tail_ratio times the other,
       and at least min_agreement of the leaning frames leaning that way: "warm" when the warm
       tail wins (seep or groundwater warmer than the water it enters: winter), else "cold"
       (basis "thermal_water", strength "strong"). The water body's own level is the reference,
       not the ground: a river's bulk may sit on either side of the banks (measured on Devils
       River: the winter river reads colder than its sunlit banks, its groundwater plume warmer
       than the river).
    2. Radiometric frames whose ground (median) is below frozen_ground_c: seep water is liquid,
       so warmer than frozen ground: "warm" (basis "frozen_ground", strength "weak").
    3. Otherwise decide([], [], anomalies, ...): its compact anomalies and default cold.
    """
    tails = water_body_tails(water_by_frame, k_sigma)
    g = np.asarray(ground_c, dtype=np.float64)
    g = g[np.isfinite(g)]
    gmed = _med(g)
    th = {"k_sigma": k_sigma, "min_frames": min_frames, "min_tail_ratio": min_tail_ratio,
          "min_tail_share": min_tail_share, "min_agreement": min_agreement, "frozen_ground_c": frozen_ground_c}
    tw = dict(tails, ground_median=gmed, radiometric=bool(radiometric), thresholds=th)
    fw, fc = tails["f_warm"], tails["f_cold"]
    hi, lo = max(fw, fc), min(fw, fc)
    why = []
    if tails["frames_with_body"] < min_frames:
        why.append(f"{tails['frames_with_body']} frames with a water body in the thermal texture (< {min_frames})")
    else:
        if hi < min_tail_share or hi < min_tail_ratio * lo:
            why.append(f"the water body's tails warm {fw:.3f} vs cold {fc:.3f} (need >= {min_tail_share} and "
                       f">= {min_tail_ratio:g} x the other)")
        agr = tails["frame_agreement"]
        if agr is None or agr < min_agreement:
            why.append(f"{'no' if agr is None else f'{agr:.0%} of'} {tails['frames_leaning']} leaning frames agree "
                       f"(< {min_agreement:.0%})")

    def out(pol, basis, strength, reason, ev=None):
        ev = dict(ev or {}, water_source="thermal_texture", thermal_water=tw)
        return {"polarity": pol, "basis": basis, "strength": strength, "reason": reason, "evidence": ev}

    if not why:
        pol = "warm" if fw > fc else "cold"
        return out(pol, "thermal_water", "strong",
                   f"no LiDAR; water body from the thermal texture in {tails['frames_with_body']} frames "
                   f"({tails['n_water_px']} samples): {max(fw, fc):.1%} of them more than {k_sigma:g} spreads "
                   f"{'above' if pol == 'warm' else 'below'} the water's level, {lo:.1%} "
                   f"{'below' if pol == 'warm' else 'above'}, {tails['frame_agreement']:.0%} of "
                   f"{tails['frames_leaning']} leaning frames agree: the water entering it is "
                   f"{'warmer' if pol == 'warm' else 'colder'}")
    weak = "; ".join(why)
    if radiometric and gmed is not None and gmed < frozen_ground_c:
        return out("warm", "frozen_ground", "weak",
                   f"no LiDAR and no usable water body in the thermal texture ({weak}); the ground reads "
                   f"{gmed:.1f} C (< {frozen_ground_c:g} C): liquid seep water is warmer than frozen ground")
    d = decide([], np.zeros(0), anomalies, **(fallback or {}))
    d["reason"] = f"no LiDAR and no usable water body in the thermal texture ({weak}); " + d["reason"]
    d["evidence"].update(water_source="thermal_texture", thermal_water=tw)
    return d
