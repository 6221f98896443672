"""Evidence that does not depend on how tight the segment mask is (issue 14): the core
temperature and the LiDAR's dry judgement."""

import math

import numpy as np
import pytest

from levee_inspect.imaging.dilation import RegionMask, regions_from_labels
from levee_inspect.imaging.ranking import core_temperature, lidar_dry, measure_region, score


def _seep(margin_px: int):
    """A 10x10 px cold core at 18 C in ground at 25 C, its mask grown by margin_px of wet margin
    at 24 C (a loose or whole-seep mask): (region, inten, void, temp)."""
    H = W = 80
    temp = np.full((H, W), 25.0, dtype=np.float32)
    temp[35 - margin_px:45 + margin_px, 35 - margin_px:45 + margin_px] = 24.0
    temp[35:45, 35:45] = 18.0
    labels = np.zeros((H, W), dtype=np.int32)
    labels[35 - margin_px:45 + margin_px, 35 - margin_px:45 + margin_px] = 1
    inten = np.full((H, W), 120.0, dtype=np.float32)
    inten[labels > 0] = 60.0
    return regions_from_labels(labels)[0], inten, np.zeros((H, W), dtype=bool), temp


def test_core_temperature_stays_at_the_water_when_the_mask_covers_the_wet_margin():
    tight = measure_region(*(lambda r, i, v, t: (r, r, i, v, t))(*_seep(0)), gsd_m=0.03)
    loose = measure_region(*(lambda r, i, v, t: (r, r, i, v, t))(*_seep(10)), gsd_m=0.03)
    # the mean drifts towards the ground as the mask grows (100 core px of 900: 18*1/9 + 24*8/9 = 23.33)
    assert math.isclose(tight["mean_temp_c"], 18.0) and math.isclose(loose["mean_temp_c"], 23.0 + 1 / 3, rel_tol=1e-5)
    # the 10th percentile is still the core's (100 of 900 px are core: exactly at the 11th percentile)
    assert math.isclose(core_temperature(tight, "cold"), 18.0)
    assert math.isclose(core_temperature(loose, "cold"), 18.0)
    assert math.isclose(loose["t_high_c"], 24.0) and math.isclose(core_temperature(loose, "warm"), 24.0)
    # with the flight's ground at 25 C the loose mask's thermal evidence is the core's 7 C, not the mean's 1.7 C
    ev = dict(loose, flight_delta_t_c=core_temperature(loose, "cold") - 25.0)
    assert score(ev, "evidence", "cold", delta_t_ref_c=3.0) > 2 * score(
        dict(loose, flight_delta_t_c=loose["mean_temp_c"] - 25.0), "evidence", "cold", delta_t_ref_c=3.0)


def test_core_temperature_by_polarity_and_fallback():
    ev = {"t_low_c": 10.0, "t_high_c": 30.0, "mean_temp_c": 21.0}
    assert core_temperature(ev, "cold") == 10.0 and core_temperature(ev, "warm") == 30.0
    assert core_temperature(ev, "both", t_ref_c=25.0) == 10.0  # 15 C below against 5 C above
    assert core_temperature(ev, "both", t_ref_c=12.0) == 30.0
    assert core_temperature({"mean_temp_c": 21.0}, "cold") == 21.0  # measured before core_pct existed
    with pytest.raises(ValueError):
        core_temperature(ev, "hot")


def test_core_pct_50_is_the_median_and_out_of_range_is_refused():
    r, inten, void, temp = _seep(10)
    ev = measure_region(r, r, inten, void, temp, 0.03, core_pct=50.0)
    assert ev["t_low_c"] == ev["t_high_c"] == 24.0
    with pytest.raises(ValueError, match="core_pct"):
        measure_region(r, r, inten, void, temp, 0.03, core_pct=60.0)


def test_lidar_area_is_the_dilated_sample_and_dry_needs_a_resolved_region():
    H = W = 60
    temp = np.full((H, W), 25.0, dtype=np.float32)
    inten = np.full((H, W), 100.0, dtype=np.float32)
    void = np.zeros((H, W), dtype=bool)
    raw = RegionMask(1, 20, 20, 4, 4, np.ones((4, 4), bool))
    grown = RegionMask(1, 15, 15, 14, 14, np.ones((14, 14), bool), dilated=True)
    ev = measure_region(grown, raw, inten, void, temp, gsd_m=0.05)
    assert math.isclose(ev["area_m2"], 16 * 0.0025) and math.isclose(ev["lidar_area_m2"], 196 * 0.0025)
    ev["lidar"] = True
    # a cold well cover on dry ground: as bright as its ring, over 0.49 m2 of LiDAR sample
    assert math.isclose(ev["intensity_ratio"], 1.0) and lidar_dry(ev, 0.85, 0.25)
    assert not lidar_dry(ev, 0.85, 1.0)  # too small for the LiDAR to judge: benefit of the doubt
    assert not lidar_dry(dict(ev, intensity_ratio=0.6), 0.85, 0.25)  # darker than the ground around: wet
    assert not lidar_dry(dict(ev, intensity_ratio=float("nan")), 0.85, 0.25)  # no ring to compare with
    assert not lidar_dry(dict(ev, lidar=False), 0.85, 0.25)  # no LiDAR on the flight


def test_voids_make_a_region_darker_than_its_ring_so_water_is_never_dry():
    H = W = 60
    temp = np.full((H, W), 25.0, dtype=np.float32)
    inten = np.full((H, W), 100.0, dtype=np.float32)
    void = np.zeros((H, W), dtype=bool)
    void[20:30, 20:30] = True  # open water: no return
    r = RegionMask(1, 20, 20, 10, 10, np.ones((10, 10), bool))
    ev = dict(measure_region(r, r, inten, void, temp, gsd_m=0.1), lidar=True)
    assert ev["intensity_ratio"] == 0.0 and not lidar_dry(ev, 0.85, 0.25)


def test_winter_reference_median_is_the_frozen_ground_when_warm_water_fills_the_p90():
    """A winter flight whose frames are 85 % frozen ground at -8 +- 1.5 C and 15 % ditch water at +3 C:
    each frame's 90th percentile lies in the water, its median on the ground. A seep 3.5 C warmer than
    the ground (its core at -4.5 C) is warm against the median and not against the 90th percentile."""
    from levee_inspect.imaging.ranking import flight_reference

    rng = np.random.default_rng(0)
    metas = []
    for _ in range(9):
        t = np.concatenate([rng.normal(-8.0, 1.5, 8500), rng.normal(3.0, 0.2, 1500)])
        metas.append({"t_p10_c": float(np.percentile(t, 10)), "t_median_c": float(np.median(t)),
                      "t_p90_c": float(np.percentile(t, 90))})
    metas.append({"t_p10_c": None, "t_median_c": float("nan"), "t_p90_c": None})  # a frame without statistics
    p90 = flight_reference(metas, "warm", "p90")
    med = flight_reference(metas, "warm", "median")
    assert p90 > 0.0 and abs(med - (-7.7)) < 0.4
    assert flight_reference(metas, "cold") < -9.0 and flight_reference(metas, "both") == med
    seep = {"avg_intensity": 40.0, "intensity_ratio": 0.7, "void_fraction": 0.0, "lidar": True}
    s_med = score(dict(seep, flight_delta_t_c=-4.5 - med), "evidence", "warm", delta_t_ref_c=3.0)
    s_p90 = score(dict(seep, flight_delta_t_c=-4.5 - p90), "evidence", "warm", delta_t_ref_c=3.0)
    assert s_med >= 0.4 > s_p90 == 0.0
    assert math.isnan(flight_reference([], "warm", "median"))
    with pytest.raises(ValueError, match="warm reference"):
        flight_reference(metas, "warm", "p75")


def test_summer_reference_median_is_the_ground_when_a_cool_ditch_fills_the_p10():
    """A summer flight whose frames are 80 % sunlit ground at 34 +- 2 C and 20 % ditch water and shade at
    24 C: each frame's 10th percentile lies in the ditch. Backflow in the ditch at 26 C is 8 C below the
    ground and 2 C above the p10: cold against the median reference only."""
    from levee_inspect.imaging.ranking import flight_reference

    rng = np.random.default_rng(1)
    metas = []
    for _ in range(7):
        t = np.concatenate([rng.normal(34.0, 2.0, 8000), rng.normal(24.0, 0.3, 2000)])
        metas.append({"t_p10_c": float(np.percentile(t, 10)), "t_median_c": float(np.median(t)),
                      "t_p90_c": float(np.percentile(t, 90))})
    p10 = flight_reference(metas, "cold")  # the default: the 10th percentile
    assert p10 == flight_reference(metas, "cold", cold_reference="p10") and p10 < 25.0
    med = flight_reference(metas, "cold", cold_reference="median")
    assert abs(med - 33.3) < 0.6
    assert flight_reference(metas, "warm", "median", cold_reference="median") == med  # warm: its own key
    water = {"avg_intensity": 30.0, "intensity_ratio": 0.45, "void_fraction": 0.0, "lidar": True}
    s_med = score(dict(water, flight_delta_t_c=26.0 - med), "evidence", "cold", delta_t_ref_c=3.0)
    s_p10 = score(dict(water, flight_delta_t_c=26.0 - p10), "evidence", "cold", delta_t_ref_c=3.0)
    assert s_med >= 0.4 > s_p10 == 0.0
    with pytest.raises(ValueError, match="cold reference"):
        flight_reference(metas, "cold", cold_reference="p25")


def test_a_trickle_narrower_than_a_lidar_cell_is_never_judged_dry_however_long():
    """A 3 px (9 cm) wide, 300 px (9 m) long trickle covers 0.24 m2 of region and more of dilated sample,
    yet the LiDAR sees the ground beside it (ratio 1.0): with dry_min_width_m 0.5 it is not dry; a 24 px
    (0.72 m) well cover just as bright as its ring is."""
    H, W = 120, 400
    temp = np.full((H, W), 25.0, dtype=np.float32)
    inten = np.full((H, W), 120.0, dtype=np.float32)
    void = np.zeros((H, W), dtype=bool)
    trickle = np.zeros((H, W), dtype=np.int32)
    trickle[60:63, 50:350] = 1
    temp[trickle > 0] = 18.0
    well = np.zeros((H, W), dtype=np.int32)
    yy, xx = np.mgrid[0:H, 0:W]
    well[(yy - 60) ** 2 + (xx - 200) ** 2 <= 12 ** 2] = 1
    gsd = 0.03
    rt = regions_from_labels(trickle)[0]
    rw = regions_from_labels(well)[0]
    ev_t = measure_region(rt, rt, inten, void, temp, gsd_m=gsd)
    ev_w = measure_region(rw, rw, inten, void, temp, gsd_m=gsd)
    assert 0.07 <= ev_t["width_m"] <= 0.11 and 0.66 <= ev_w["width_m"] <= 0.75
    assert ev_t["lidar_area_m2"] >= 0.25 and math.isclose(ev_t["intensity_ratio"], 1.0)
    assert lidar_dry(ev_t, 0.85, 0.25)  # by area alone the trickle was judged dry
    assert not lidar_dry(ev_t, 0.85, 0.25, min_width_m=0.5)
    assert lidar_dry(ev_w, 0.85, 0.25, min_width_m=0.5)


def test_a_region_the_lidar_cannot_judge_needs_local_contrast():
    """Small regions the LiDAR cannot judge must stand >= min_contrast from their ring in the hazard's
    direction; a region the LiDAR resolves is left to the dry rule; without LiDAR every region is asked."""
    from levee_inspect.imaging.ranking import lacks_local_contrast

    small_blob = {"lidar": True, "area_m2": 0.05, "lidar_area_m2": 0.05, "width_m": 0.2, "delta_t_c": -0.3}
    small_seep = dict(small_blob, delta_t_c=-2.9)
    big_patch = {"lidar": True, "area_m2": 20.0, "lidar_area_m2": 20.0, "width_m": 3.0, "delta_t_c": 0.0}
    kw = dict(min_contrast_c=1.0, min_area_m2=0.25, min_width_m=0.5)
    assert lacks_local_contrast(small_blob, "cold", **kw)
    assert not lacks_local_contrast(small_seep, "cold", **kw)
    assert lacks_local_contrast(small_seep, "warm", **kw)  # 2.9 C colder is no warm evidence
    assert not lacks_local_contrast(dict(small_blob, delta_t_c=1.4), "warm", **kw)
    assert not lacks_local_contrast(dict(small_blob, delta_t_c=1.4), "both", **kw)
    assert not lacks_local_contrast(big_patch, "cold", **kw)  # resolved: the LiDAR judges it
    assert lacks_local_contrast(dict(big_patch, lidar=False), "cold", **kw)  # no LiDAR: asked too
    narrow = dict(big_patch, width_m=0.1, delta_t_c=-0.4)  # a long thin strip the cells cannot resolve
    assert lacks_local_contrast(narrow, "cold", **kw)
    assert lacks_local_contrast(dict(small_blob, delta_t_c=float("nan")), "cold", **kw)  # no ring
