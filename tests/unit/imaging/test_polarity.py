"""imaging/polarity: the water / ground evidence, the decision rule and its fallbacks."""

import numpy as np
import pytest

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import CameraPose
from levee_inspect.geometry.rasters import Raster
from levee_inspect.imaging.polarity import compact_anomalies, decide, frame_samples, water_raster

RNG = np.random.default_rng(5)


def _ground(n=5000, mu=30.0, sd=3.0):
    return RNG.normal(mu, sd, n)


def test_cold_water_is_cold_and_strong():
    frames = [RNG.normal(20.0, 1.0, 100) for _ in range(5)]
    d = decide(frames, _ground())
    assert d["polarity"] == "cold" and d["basis"] == "water_vs_ground" and d["strength"] == "strong"
    ev = d["evidence"]
    assert ev["n_water_px"] == 500 and ev["n_ground_px"] == 5000
    assert ev["f_cold"] > 0.95 and ev["f_warm"] < 0.01
    assert ev["margin_c"] == pytest.approx(-10.0, abs=0.5) and ev["frame_agreement"] == 1.0
    assert "colder" in d["reason"]


def test_warm_tail_wins_even_when_most_water_cells_look_like_ground():
    # winter: most LiDAR water cells are wet ground at air temperature, a third is 4 C seep water
    frames = [np.r_[RNG.normal(-8.0, 1.5, 70), RNG.normal(3.0, 0.5, 30)] for _ in range(6)]
    g = _ground(mu=-8.0, sd=1.5)
    d = decide(frames, g)
    assert abs(d["evidence"]["water_median_c"] - d["evidence"]["ground_median_c"]) < 1.0  # the median cannot tell
    assert d["polarity"] == "warm" and d["strength"] == "strong"
    assert d["evidence"]["seep_water_c"] == pytest.approx(3.0, abs=0.5)


def test_water_that_is_just_ground_is_weak_and_falls_back_to_compact_anomalies():
    frames = [RNG.normal(30.0, 3.0, 100) for _ in range(5)]
    called = []

    def anomalies():
        called.append(1)
        return {"cold": 10.0, "warm": 40.0, "n_cold": 1, "n_warm": 4}

    d = decide(frames, _ground(), anomalies)
    assert called and d["polarity"] == "warm" and d["basis"] == "compact_anomalies" and d["strength"] == "weak"
    assert "water evidence weak" in d["reason"] and "|difference| <" in d["reason"]
    assert d["evidence"]["anomalies"]["warm"] == 40.0


def test_strong_water_evidence_never_computes_the_fallback():
    def anomalies():
        raise AssertionError("not needed")

    assert decide([RNG.normal(20.0, 1.0, 300)], _ground(), anomalies)["basis"] == "water_vs_ground"


def test_too_few_water_samples_say_so():
    d = decide([RNG.normal(20.0, 1.0, 50)], _ground(), {"cold": 30.0, "warm": 5.0})
    assert d["polarity"] == "cold" and d["basis"] == "compact_anomalies"
    assert "50 water samples (< 200)" in d["reason"]


def test_frames_disagreeing_make_it_weak():
    cold = [RNG.normal(20.0, 1.0, 100) for _ in range(4)]
    warm = [RNG.normal(40.0, 1.0, 90) for _ in range(5)]
    d = decide(cold + warm, _ground(), {"cold": 1.0, "warm": 1.0})
    assert d["strength"] == "weak" and "frames agree" in d["reason"]
    assert d["basis"] == "weak_water_tails"  # anomalies undecided: the tails' sign, said so


def test_nothing_at_all_is_default_cold_and_said():
    d = decide([], np.zeros(0), None)
    assert d["polarity"] == "cold" and d["basis"] == "default_cold" and d["strength"] == "none"
    assert "no usable evidence" in d["reason"]


def _frame_with_blobs(sign):
    t = 25.0 + RNG.normal(0, 0.05, (256, 320)).astype(np.float32)
    t += np.linspace(0, 3, 320, dtype=np.float32)[None, :]  # a smooth gradient is not an anomaly
    for y, x in ((40, 60), (120, 200), (200, 100)):
        t[y:y + 12, x:x + 12] += sign * 4.0
    return t


@pytest.mark.parametrize("sign,name", [(-1.0, "cold"), (1.0, "warm")])
def test_compact_anomalies_find_the_sign_of_the_blobs(sign, name):
    a = compact_anomalies(_frame_with_blobs(sign))
    other = "warm" if name == "cold" else "cold"
    assert a[f"n_{name}"] == 3 and a[name] > 10 * max(a[other], 1e-3)


def test_compact_anomalies_ignore_a_long_edge():
    t = np.full((256, 320), 25.0, np.float32) + RNG.normal(0, 0.05, (256, 320)).astype(np.float32)
    t[:, 150:154] -= 5.0  # a road edge / ditch line across the frame: not compact
    assert compact_anomalies(t)["n_cold"] == 0


def _rasters(n=100, cell=0.5):
    inten = np.full((n, n), 0.5, np.float32)
    count = np.full((n, n), 8, np.int32)
    inten[40:60, 20:40] = 0.05  # a wet patch: dark ...
    count[40:60, 20:40] = 2  # ... and few returns
    z = np.zeros((n, n), np.float32)
    dsm = z.copy()
    dsm[10:20, 70:80] = 3.0  # a building: not ground
    mk = lambda v: Raster(v, -n * cell / 2, n * cell / 2, cell)  # noqa: E731
    return {"intensity": mk(inten), "count": mk(count), "void": mk(np.zeros((n, n), bool)),
            "water_count": mk(np.zeros((n, n), np.int32)), "dsm_m": mk(dsm), "dtm_m": mk(z)}


def test_water_raster_marks_the_dark_sparse_patch_only():
    w = water_raster(_rasters(), window_m=15.0)
    assert w[42:58, 22:38].all()
    assert w.sum() == pytest.approx(20 * 20, rel=0.15)


def test_frame_samples_take_water_and_ground_temperatures_where_the_lidar_says():
    r = _rasters()
    w = water_raster(r, window_m=15.0)
    cam = CameraModel(width=320, height=256, focal_m=0.013, pixel_size_m=17e-6, cx=160.0, cy=128.0)
    pose = CameraPose(np.array([0.0, 0.0, 40.0]), np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]))
    # paint the frame by projecting: pixels whose ground point is in the wet patch are 10 C, the rest 30 C
    from levee_inspect.geometry.georef import ground_points

    vv, uu = np.mgrid[0:256, 0:320]
    pts = ground_points(cam, pose, np.c_[uu.ravel(), vv.ravel()].astype(float), r["dsm_m"])
    rows, cols = r["dsm_m"].cell_of(pts[:, :2])
    t = np.where(w[np.clip(rows, 0, 99), np.clip(cols, 0, 99)], 10.0, 30.0).reshape(256, 320).astype(np.float32)
    s = frame_samples(cam, pose, r, w, t, step_px=4)
    assert s["water_c"].size > 50 and s["ground_c"].size > 1000
    assert np.median(s["water_c"]) == 10.0 and (s["ground_c"] == 30.0).mean() > 0.99


def test_enhance_both_makes_either_sign_bright():
    from levee_inspect.imaging.enhance import enhance

    t = np.full((64, 64), 20.0, np.float32)
    t[10:16, 10:16] = 15.0
    t[40:46, 40:46] = 25.0
    t[0, 0] = np.nan
    img = enhance(t, polarity="both")
    assert img[12, 12] > 200 and img[42, 42] > 200 and img[30, 30] < 10 and img[0, 0] == 0
    cold, warm = enhance(t, polarity="cold"), enhance(t, polarity="warm")
    assert cold[12, 12] > cold[42, 42] and warm[42, 42] > warm[12, 12]


def test_rank_score_both_counts_either_sign():
    from levee_inspect.imaging.ranking import score

    ev = {"avg_intensity": 20.0, "intensity_ratio": 0.5, "void_fraction": 0.0}
    cold = dict(ev, flight_delta_t_c=-3.0)
    warm = dict(ev, flight_delta_t_c=3.0)
    assert score(cold, "evidence", "both", 3.0) == score(warm, "evidence", "both", 3.0) > 0
    assert score(cold, "evidence", "cold", 3.0) == score(cold, "evidence", "both", 3.0)
    assert score(warm, "evidence", "cold", 3.0) == 0.0


def test_describe_says_weak_evidence_and_overrides():
    from levee_inspect.imaging.polarity import describe

    strong = decide([RNG.normal(20.0, 1.0, 300)], _ground())
    lines = describe(strong, {"cold"})
    assert len(lines) == 1 and lines[0].startswith("Polarity decided from the flight: cold (water_vs_ground")
    weak = decide([], _ground(), {"cold": 1.0, "warm": 9.0})
    lines = describe(weak, {"warm"})
    assert "too weak" in lines[1] and len(lines) == 2
    over = describe(strong, {"warm"})
    assert "Overridden by the config: enhance used polarity warm" in over[-1]
    assert describe(None) == []


def test_local_median_matches_the_exact_rank_filter():
    from scipy.ndimage import median_filter

    from levee_inspect.imaging.polarity import local_median

    rng = np.random.default_rng(3)
    inten = rng.uniform(0.2, 0.45, (120, 150)).astype(np.float32)
    inten[40:70, 50:90] = rng.uniform(0.0, 0.05, (30, 40))  # a dark (wet) patch
    inten[rng.random(inten.shape) < 0.05] = 0.0  # empty cells
    exact = median_filter(inten, size=15, mode="nearest")
    fast = local_median(inten, 15)
    step = np.percentile(inten[inten > 0], 99.9) / 255.0
    assert np.abs(fast - exact).max() <= 0.51 * step + 1e-6  # one level of 256 at most
    cnt = rng.integers(0, 60, (120, 150)).astype(np.float32)
    assert np.array_equal(local_median(cnt, 15), median_filter(cnt, size=15, mode="nearest"))  # integer: exact
    assert not local_median(np.zeros((10, 10), np.float32), 5).any()


# --- without LiDAR: the water body from the thermal texture -------------------------------------------------


def _river_frame(plume=0.0, seed=0, shape=(256, 320), bank=160):
    """A frame with a smooth river (10 +- 0.05) west of `bank` and textured land (20 +- ~3)
    east of it; optionally a plume of +plume (warm) / -plume (cold) against the bank."""
    import cv2

    rng = np.random.default_rng(seed)
    land = 20 + cv2.GaussianBlur(rng.normal(0, 12, shape).astype(np.float32), (0, 0), 1.5)
    t = land.copy()
    t[:, :bank] = 10 + rng.normal(0, 0.05, (shape[0], bank))
    rr, cc = np.mgrid[: shape[0], : shape[1]]
    disc = ((rr - shape[0] // 2) ** 2 + (cc - bank) ** 2 <= 50 ** 2) & (cc < bank)
    t[disc] += plume
    return t.astype(np.float32)


def test_thermal_water_samples_take_the_smooth_body_as_water_and_the_texture_as_ground():
    from levee_inspect.imaging.polarity import thermal_water_samples

    s = thermal_water_samples(_river_frame())
    assert 0.45 < s["water_frac"] < 0.55  # the river is half the frame, touching three edges
    assert s["water_c"].size > 400 and np.all(np.abs(s["water_c"] - 10.0) < 0.5)  # no bank pixel in it
    assert s["ground_c"].size > 400 and np.median(s["ground_c"]) == pytest.approx(20.0, abs=1.0)
    # a frame of texture only has no water body
    import cv2

    land = 20 + cv2.GaussianBlur(RNG.normal(0, 12, (256, 320)).astype(np.float32), (0, 0), 1.5)
    none = thermal_water_samples(land)
    assert none["water_frac"] == 0.0 and none["water_c"].size == 0


@pytest.mark.parametrize("plume,want", [(1.0, "warm"), (-1.0, "cold")])
def test_decide_thermal_follows_the_water_bodys_tail_not_the_banks(plume, want):
    from levee_inspect.imaging.polarity import decide_thermal, describe, thermal_water_samples

    ss = [thermal_water_samples(_river_frame(plume, seed=i)) for i in range(5)]
    # the river is far colder than its banks whatever the plume's sign: only its own tail tells
    d = decide_thermal([s["water_c"] for s in ss], np.concatenate([s["ground_c"] for s in ss]), radiometric=True)
    assert d["polarity"] == want and d["basis"] == "thermal_water" and d["strength"] == "strong", d["reason"]
    tw = d["evidence"]["thermal_water"]
    assert d["evidence"]["water_source"] == "thermal_texture" and tw["frames_with_body"] == 5
    win, lose = (tw["f_warm"], tw["f_cold"]) if want == "warm" else (tw["f_cold"], tw["f_warm"])
    assert win > 0.05 and lose < 0.01 and tw["frame_agreement"] == 1.0
    lines = describe(d, {want})
    assert any("thermal texture" in ln and "not from LiDAR" in ln for ln in lines)


def test_decide_thermal_without_a_water_body_frozen_ground_then_the_fallbacks():
    from levee_inspect.imaging.polarity import decide_thermal

    frozen = RNG.normal(-8.0, 1.5, 5000)
    d = decide_thermal([np.zeros(0)] * 5, frozen, radiometric=True, anomalies={"cold": 900.0, "warm": 100.0})
    assert d["polarity"] == "warm" and d["basis"] == "frozen_ground" and d["strength"] == "weak"
    assert "0 frames with a water body" in d["reason"]
    # relative counts say nothing about freezing: the compact anomalies decide
    d = decide_thermal([np.zeros(0)] * 5, frozen, radiometric=False, anomalies={"cold": 900.0, "warm": 100.0})
    assert d["polarity"] == "cold" and d["basis"] == "compact_anomalies"
    assert d["evidence"]["water_source"] == "thermal_texture" and "no usable water body" in d["reason"]
    # summer ground, nothing else: default cold
    d = decide_thermal([np.zeros(0)] * 5, RNG.normal(30.0, 3.0, 5000), radiometric=True)
    assert d["polarity"] == "cold" and d["basis"] == "default_cold"


def test_decide_thermal_symmetric_or_disagreeing_tails_are_not_strong():
    from levee_inspect.imaging.polarity import decide_thermal

    sym = [RNG.standard_t(3, 2000) for _ in range(6)]  # heavy tails on both sides
    d = decide_thermal(sym, RNG.normal(30.0, 3.0, 5000), radiometric=True, anomalies={"cold": 0.0, "warm": 0.0})
    assert d["basis"] != "thermal_water" and "tails warm" in d["reason"]
    warm = [np.r_[RNG.normal(0, 1, 1900), RNG.normal(8, 0.5, 100)] for _ in range(3)]
    cold = [np.r_[RNG.normal(0, 1, 1900), RNG.normal(-8, 0.5, 60)] for _ in range(3)]
    d = decide_thermal(warm + cold, RNG.normal(30.0, 3.0, 5000), radiometric=True)
    assert d["basis"] != "thermal_water" and "leaning frames agree" in d["reason"]
