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
