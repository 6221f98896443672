"""Region evidence: Avg with voids as zero (paper), ring contrast, score rules."""

import math

import numpy as np

from levee_inspect.imaging.dilation import regions_from_labels
from levee_inspect.imaging.ranking import measure_region, score


def _scene():
    H = W = 80
    temp = np.full((H, W), 25.0, dtype=np.float32)
    inten = np.full((H, W), 120.0, dtype=np.float32)
    void = np.zeros((H, W), dtype=bool)
    labels = np.zeros((H, W), dtype=np.int32)
    labels[30:40, 30:40] = 1
    temp[30:40, 30:40] = 19.0
    return temp, inten, void, labels


def test_avg_counts_voids_as_zero_and_contrast_to_ring():
    temp, inten, void, labels = _scene()
    void[30:35, 30:40] = True  # half the region returned nothing (water)
    inten[35:40, 30:40] = 40.0
    r = regions_from_labels(labels)[0]
    ev = measure_region(r, r, inten, void, temp, gsd_m=0.0268)
    assert math.isclose(ev["avg_intensity"], 20.0, abs_tol=1e-5)  # (0 * 50 + 40 * 50) / 100
    assert math.isclose(ev["void_fraction"], 0.5)
    assert math.isclose(ev["delta_t_c"], -6.0, abs_tol=1e-5)
    assert math.isclose(ev["area_m2"], 100 * 0.0268 ** 2)


def test_nan_outside_lidar_coverage_is_left_out_of_the_mean():
    temp, inten, void, labels = _scene()
    inten[30:35, 30:40] = np.nan  # no LiDAR coverage at all there (not a void)
    inten[35:40, 30:40] = 40.0
    r = regions_from_labels(labels)[0]
    ev = measure_region(r, r, inten, void, temp, gsd_m=0.0268)
    assert math.isclose(ev["avg_intensity"], 40.0) and math.isclose(ev["lidar_coverage"], 0.5)


def test_evidence_rule_puts_cold_wet_above_lukewarm_wet_and_cold_dry():
    seep = {"avg_intensity": 5.0, "void_fraction": 0.6, "delta_t_c": -5.0}
    puddle = {"avg_intensity": 5.0, "void_fraction": 0.6, "delta_t_c": -0.8}
    shadow = {"avg_intensity": 110.0, "void_fraction": 0.0, "delta_t_c": -4.0}
    s = {k: score(v, "evidence") for k, v in {"seep": seep, "puddle": puddle, "shadow": shadow}.items()}
    assert s["seep"] > s["puddle"] and s["seep"] > s["shadow"]
    # the paper's rule only looks at Avg: ascending Avg = descending score
    assert score(seep, "paper") == score(puddle, "paper") > score(shadow, "paper")
    # winter polarity: warm water is the evidence
    assert score(dict(seep, delta_t_c=5.0), "evidence", polarity="warm") == s["seep"]


def test_intensity_relative_to_the_ring_separates_wet_from_dark_material():
    temp, inten, void, labels = _scene()
    r = regions_from_labels(labels)[0]
    wet = inten.copy()
    wet[30:40, 30:40] = 40.0  # darker than the 120 around it: wet ground
    road = np.full_like(inten, 40.0)  # a dark road with a cold car on it: same Avg, nothing darker than around
    ev_wet = measure_region(r, r, wet, void, temp, gsd_m=0.0268)
    ev_road = measure_region(r, r, road, void, temp, gsd_m=0.0268)
    assert math.isclose(ev_wet["avg_intensity"], ev_road["avg_intensity"])
    assert math.isclose(ev_wet["intensity_ratio"], 40.0 / 120.0, rel_tol=1e-5)
    # water raises the score (x2 here); its absence does not zero the thermal anomaly
    assert score(ev_wet, "evidence") >= 1.9 * score(ev_road, "evidence") > 0


def test_flight_reference_temperature_beats_a_hot_ring():
    # a well cover on hot asphalt: 15 C colder than its ring, but at the flight's usual ground
    # temperature; seep water: only 4 C colder than its ring, but 6 C below the flight's ground
    well = {"avg_intensity": 40.0, "intensity_ratio": 0.9, "void_fraction": 0.0, "delta_t_c": -15.0,
            "flight_delta_t_c": 0.5}
    seep = {"avg_intensity": 40.0, "intensity_ratio": 0.6, "void_fraction": 0.0, "delta_t_c": -4.0,
            "flight_delta_t_c": -6.0}
    assert score(seep, "evidence") > 0.3 > score(well, "evidence") == 0.0
    # without a flight reference the ring contrast is used
    assert score(dict(well, flight_delta_t_c=float("nan")), "evidence") > 0


def _full_frame_reference(rm_full, dm_full, inten, void, temp, inner, width):
    """The evidence computed on whole frames, the straightforward way."""
    import cv2

    sample, vv = inten[dm_full], void[dm_full]
    cov = np.isfinite(sample) | vv
    vals = np.where(vv, 0.0, np.nan_to_num(sample))[cov]
    k1 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * inner + 1,) * 2)
    k2 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * (inner + width) + 1,) * 2)
    m = rm_full.astype(np.uint8)
    ring = (cv2.dilate(m, k2) > 0) & ~(cv2.dilate(m, k1) > 0)
    t_ring = temp[ring]
    ys, xs = np.nonzero(rm_full)
    return {"avg_intensity": vals.mean(), "ring_temp_c": np.median(t_ring[np.isfinite(t_ring)]),
            "mean_temp_c": np.nanmean(temp[rm_full]), "centroid_px": [xs.mean(), ys.mean()],
            "area_px": int(rm_full.sum())}


def test_windowed_measurement_equals_the_whole_frame_one_at_borders_and_inside():
    from levee_inspect.imaging.dilation import RegionMask

    rng = np.random.default_rng(5)
    h, w = 64, 80
    inten = rng.uniform(0, 255, (h, w)).astype(np.float32)
    inten[:5, 40:60] = np.nan
    void = rng.random((h, w)) < 0.05
    temp = rng.normal(15, 2, (h, w)).astype(np.float32)
    for x, y in [(0, 0), (70, 55), (30, 20), (0, 40)]:  # corners, edge, interior
        mask = rng.random((9, 10)) < 0.7
        mask[4, 5] = True
        rw, rh = min(10, w - x), min(9, h - y)
        raw = RegionMask(1, x, y, rw, rh, mask[:rh, :rw])
        import cv2

        full = cv2.dilate(raw.full((h, w)).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # 2 px more
        ys, xs = np.nonzero(full)
        gx, gy, gx1, gy1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
        dil = RegionMask(1, int(gx), int(gy), int(gx1 - gx), int(gy1 - gy), full[gy:gy1, gx:gx1], dilated=True)
        ev = measure_region(dil, raw, inten, void, temp, 0.05, ring_inner_px=3, ring_width_px=6)
        ref = _full_frame_reference(raw.full((h, w)), dil.full((h, w)), inten, void, temp, 3, 6)
        for k, v in ref.items():
            assert ev[k] == v if not isinstance(v, list) else ev[k] == [float(a) for a in v], (x, y, k)
