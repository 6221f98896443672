import numpy as np
import pytest

from levee_inspect.errors import ConfigError
from levee_inspect.imaging.enhance import contrast_stretch, enhance, percentile_limits


def test_eq3_minmax_numbers():
    t = np.array([[10.0, 12.5], [15.0, 20.0]], dtype=np.float32)
    out = contrast_stretch(t)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [[0.0, 63.75], [127.5, 255.0]], atol=1e-4)


def test_eq3_fixed_limits_clip():
    t = np.array([[0.0, 10.0, 15.0, 30.0]], dtype=np.float32)
    np.testing.assert_allclose(contrast_stretch(t, lo=10.0, hi=20.0), [[0.0, 0.0, 127.5, 255.0]], atol=1e-4)


def test_cold_polarity_inverts_warm_does_not():
    t = np.array([[10.0, 12.5], [15.0, 20.0]], dtype=np.float32)
    cold = enhance(t, method="minmax", polarity="cold")
    warm = enhance(t, method="minmax", polarity="warm")
    assert cold.dtype == np.uint8 and warm.dtype == np.uint8
    # 255 - I: the coldest pixel is brightest
    np.testing.assert_array_equal(cold, [[255, 191], [128, 0]])
    np.testing.assert_array_equal(warm, [[0, 64], [128, 255]])


def test_percentile_robust_to_outlier():
    rng = np.random.default_rng(0)
    t = (20.0 + rng.normal(0, 1, (100, 100))).astype(np.float32)
    t[0, 0] = -50.0  # one dead pixel would eat the min/max range
    lo, hi = percentile_limits(t, 1.0, 99.0)
    assert 16.0 < lo < 18.5 and 21.5 < hi < 24.0
    mm = enhance(t, method="minmax", polarity="warm")
    pc = enhance(t, method="percentile", polarity="warm", low_pct=1.0, high_pct=99.0)
    assert pc.std() > 2 * mm.std()


def test_nan_safe_and_nan_is_dark():
    t = np.array([[10.0, np.nan], [15.0, 20.0]], dtype=np.float32)
    for method in ("minmax", "percentile", "clahe"):
        out = enhance(t, method=method, polarity="cold", low_pct=0, high_pct=100)
        assert out[0, 1] == 0
    out = enhance(t, method="minmax", polarity="cold")
    assert out[0, 0] == 255 and out[1, 1] == 0


def test_flight_range_same_temperature_same_grey():
    a = np.array([[10.0, 15.0]], dtype=np.float32)
    b = np.array([[15.0, 30.0]], dtype=np.float32)
    ea = enhance(a, method="flight", polarity="warm", flight_range_c=(10.0, 30.0))
    eb = enhance(b, method="flight", polarity="warm", flight_range_c=(10.0, 30.0))
    assert ea[0, 1] == eb[0, 0] == 64
    with pytest.raises(ConfigError):
        enhance(a, method="flight")


def test_degenerate_and_bad_args():
    assert not enhance(np.full((4, 4), 7.0, np.float32)).any()
    assert not enhance(np.full((4, 4), np.nan, np.float32)).any()
    with pytest.raises(ConfigError):
        enhance(np.zeros((2, 2)), method="gamma")
    with pytest.raises(ConfigError):
        enhance(np.zeros((2, 2)), polarity="hot")


def test_clahe_raises_local_contrast():
    x = np.linspace(0, 1, 64, dtype=np.float32)
    t = 20 + np.add.outer(x * 10, 0.05 * np.sin(np.arange(64)).astype(np.float32))
    plain = enhance(t, method="percentile", polarity="warm", low_pct=0, high_pct=100)
    cl = enhance(t, method="clahe", polarity="warm", low_pct=0, high_pct=100, clahe_clip=4.0)
    assert np.abs(np.diff(cl.astype(int), axis=1)).mean() > np.abs(np.diff(plain.astype(int), axis=1)).mean()
