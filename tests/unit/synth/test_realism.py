"""Simulated thermal frames against real data (../shared/datasets): radiometric JPEGs for
temperature span and noise, HIT-UAV nadir frames for texture statistics after 8-bit AGC."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from levee_inspect.synth.realism import (
    agc8,
    edge_density,
    flat_fraction,
    noise_sigma,
    spectrum_slope,
    temp_span_c,
)

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "datasets"
pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def sim_frames():
    from levee_inspect.synth.dataset import render_sample
    from levee_inspect.synth.noise import NoiseBank

    bank = NoiseBank(np.random.default_rng(0))
    return [render_sample(i, 21, bank, with_rgb=False)[0] for i in range(10)]


def _real_rjpeg():
    root = DATA / "thermal_rjpeg_samples"
    if not root.is_dir():
        pytest.skip("shared datasets not present")
    import warnings

    import flyr

    out = []
    for p in sorted(root.rglob("*")):
        # flyr takes ~20 s to reject these two (Zenmuse XTR / XT2 layouts it cannot parse)
        if p.suffix.lower() != ".jpg" or p.name in ("zenmuse_xtr.jpg", "DJI_XT2.jpg"):
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t = np.asarray(flyr.unpack(str(p)).celsius, np.float64)
        except Exception:  # noqa: BLE001 - DJI and visual-only JPEGs are not FLIR radiometric
            continue
        if t.ndim == 2 and min(t.shape) >= 60:
            out.append(t)
    if len(out) < 10:
        pytest.skip("too few FLIR radiometric JPEGs readable")
    return out


def test_temperature_span_and_noise_vs_real_rjpeg(sim_frames):
    real = _real_rjpeg()
    r_span = np.array([temp_span_c(t) for t in real])
    r_noise = np.array([noise_sigma(t) for t in real])
    s_span = np.array([temp_span_c(t) for t in sim_frames])
    s_noise = np.array([noise_sigma(t) for t in sim_frames])
    # the simulated scenes sit inside the range real frames show, not at a corner of it
    assert np.percentile(r_span, 10) <= np.median(s_span) <= np.percentile(r_span, 90)
    assert np.percentile(r_noise, 10) <= np.median(s_noise) <= np.percentile(r_noise, 90)
    # NETD 35-70 mK shows as tens of mK of pixel noise, like real microbolometers
    assert 0.02 < np.median(s_noise) < 0.15


def test_texture_statistics_vs_hit_uav(sim_frames):
    root = DATA / "hit_uav_nadir_subset" / "images"
    if not root.is_dir():
        pytest.skip("shared datasets not present")
    real = [cv2.imread(str(p), 0) for p in sorted(root.glob("*.jpg"))]
    real = [r for r in real if r is not None]
    assert len(real) >= 20
    r = np.array([(spectrum_slope(g), edge_density(g), flat_fraction(g)) for g in real])
    s = np.array([(spectrum_slope(agc8(t)), edge_density(agc8(t)), flat_fraction(agc8(t))) for t in sim_frames])
    lo, hi = np.percentile(r, 5, axis=0), np.percentile(r, 95, axis=0)
    med = np.median(s, axis=0)
    assert lo[0] - 0.3 <= med[0] <= hi[0] + 0.3  # power spectrum slope
    # edge density: levee land cover is more uniform than HIT-UAV's streets and yards, so the
    # simulator sits at the low end (docs/simulator.md); it must still be within that range's reach
    assert lo[1] / 2 <= med[1] <= hi[1]
    assert med[2] <= hi[2]  # perfectly flat pixels: no large uniform plates
