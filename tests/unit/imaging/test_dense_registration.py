"""Dense modality-robust registration (imaging/dense_registration.py): synthetic cross-modal pairs with a
known homography, the acceptance gate, model selection, pooling; and two real train pairs (shared)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from levee_inspect.imaging.dense_registration import (
    border_mask,
    cfog_channels,
    corner_error,
    register_dense,
    register_dense_pooled,
    synthetic_modality_image,
)

DATASETS = Path(__file__).resolve().parents[3] / ".." / "shared" / "datasets"


def _scene(seed: int, h: int = 208, w: int = 256) -> np.ndarray:
    """8-bit 'visible' image: smooth noise plus rectangles and discs of random grey (shared structure)."""
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 1, (h, w)).astype(np.float32), (0, 0), 3.0)
    img = (img - img.min()) / (img.max() - img.min())
    for _ in range(30):
        x, y = int(rng.integers(0, w - 30)), int(rng.integers(0, h - 30))
        v = float(rng.uniform(0, 1))
        if rng.uniform() < 0.5:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(8, 40)), y + int(rng.integers(8, 40))), v, -1)
        else:
            cv2.circle(img, (x, y), int(rng.integers(4, 18)), v, -1)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _h_about_centre(w, h, rot_deg=0.0, scale=1.0, tx=0.0, ty=0.0, px=0.0, py=0.0, shear=0.0) -> np.ndarray:
    s = (w - 1) / 2.0
    N = np.array([[1 / s, 0, -(w - 1) / 2 / s], [0, 1 / s, -(h - 1) / 2 / s], [0, 0, 1.0]])
    a = math.radians(rot_deg)
    A = np.array([[scale * math.cos(a), -scale * math.sin(a) + shear, tx / s],
                  [scale * math.sin(a), scale * math.cos(a), ty / s], [px, py, 1.0]])
    H = np.linalg.inv(N) @ A @ N
    return H / H[2, 2]


def _warp(img, H):
    h, w = img.shape[:2]
    out = cv2.warpPerspective(img, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    m = cv2.warpPerspective(np.full((h, w), 255, np.uint8), H, (w, h), flags=cv2.INTER_LINEAR) >= 255
    return out, m


def test_cfog_channels_survive_contrast_reversal():
    g = _scene(0)
    a, b = cfog_channels(g), cfog_channels(255 - g)
    assert a.shape == (*g.shape, 9) and a.dtype == np.float32
    assert np.abs(a - b).max() < 1e-4  # absolute oriented gradient: a polarity flip changes nothing
    n = np.linalg.norm(a, axis=2)
    assert n.max() <= 1.0 + 1e-5  # normalised per pixel
    # an oriented edge answers in the channel of its orientation: a vertical edge -> gradient along x
    e = np.zeros((40, 40), np.uint8)
    e[:, 20:] = 200
    c = cfog_channels(e)[20, 20]
    assert int(np.argmax(c)) == 0


def test_border_mask_finds_black_warp_border_only():
    g = _scene(1)
    H = _h_about_centre(g.shape[1], g.shape[0], rot_deg=6, scale=0.9)
    wg, m_true = _warp(g, H)
    m = border_mask(wg)
    assert m[~m_true].mean() < 0.05  # border masked
    assert m[m_true].mean() > 0.9  # image kept
    assert border_mask(g).all()  # no border, nothing masked


@pytest.mark.parametrize("params", [
    dict(rot_deg=3.0, scale=1.06, tx=6.0, ty=-4.0, px=0.01, py=-0.006),
    dict(rot_deg=-5.5, scale=0.92, tx=-8.0, ty=5.0, px=-0.008, py=0.004),
])
def test_generic_search_registers_synthetic_cross_modal_pair(params):
    vis = _scene(2)
    h, w = vis.shape
    thermal = synthetic_modality_image(vis, np.random.default_rng(3))
    H = _h_about_centre(w, h, **params)
    rgb, m = _warp(cv2.cvtColor(vis, cv2.COLOR_GRAY2BGR), H)
    res = register_dense(thermal, rgb, rgb_mask=m)
    assert res.mode == "generic"
    assert res.accepted and res.confidence == "high"
    assert corner_error(res.H, H, w, h) < 0.5
    assert res.model in ("affine", "homography")  # a perspective warp is not a similarity


def test_prior_mode_corrects_a_small_misalignment():
    vis = _scene(4)
    h, w = vis.shape
    thermal = synthetic_modality_image(vis, np.random.default_rng(5))
    H = _h_about_centre(w, h, rot_deg=2.0, scale=1.04, tx=5, ty=3, px=0.004)
    rgb, m = _warp(vis, H)
    prior = H @ _h_about_centre(w, h, rot_deg=0.7, scale=0.98, tx=4.0, ty=-3.0)  # rig prior a few px off
    assert corner_error(prior, H, w, h) > 3.0
    res = register_dense(thermal, rgb, prior_H=prior, rgb_mask=m)
    assert res.mode == "prior" and res.accepted
    assert corner_error(res.H, H, w, h) < 0.5
    assert res.gain > 0.01 and res.correction_px > 3.0
    d = res.to_dict()
    assert d["accepted"] is True and len(d["H"]) == 3 and d["H_prior"] is not None


def test_gate_rejects_a_wrong_correction_and_keeps_the_prior():
    thermal = synthetic_modality_image(_scene(6), np.random.default_rng(0))
    unrelated = _scene(7)  # another scene: any correction found is wrong
    h, w = thermal.shape
    prior = _h_about_centre(w, h, rot_deg=0.5, tx=2.0)
    res = register_dense(thermal, unrelated, prior_H=prior)
    assert not res.accepted and res.confidence == "low"
    assert np.allclose(res.H, prior / prior[2, 2])
    assert res.reasons and res.corr < 0.25


def test_distinct_peak_accepts_a_weakly_correlated_correction():
    """Below min_corr a correction still passes when its alignment is one clear peak (a noisy thermal frame
    correlates little but aligns one way only); without that rule, or under the corr floor, it is refused."""
    vis = _scene(4)
    h, w = vis.shape
    thermal = synthetic_modality_image(vis, np.random.default_rng(5)).astype(np.float32)
    noisy = np.clip(thermal + np.random.default_rng(1).normal(0, 60, thermal.shape), 0, 255).astype(np.uint8)
    H = _h_about_centre(w, h, rot_deg=2.0, scale=1.04, tx=5, ty=3, px=0.004)
    rgb, m = _warp(vis, H)
    prior = H @ _h_about_centre(w, h, rot_deg=0.7, scale=0.98, tx=4.0, ty=-3.0)
    res = register_dense(noisy, rgb, prior_H=prior, rgb_mask=m, min_corr=1.0)  # corr alone can never pass
    assert 0.15 <= res.corr < 0.3 and res.peak_ratio < 0.75  # weak correlation, one clear peak
    assert res.accepted and corner_error(res.H, H, w, h) < 1.0
    refused = register_dense(noisy, rgb, prior_H=prior, rgb_mask=m, min_corr=1.0, max_peak_ratio=0.0)
    assert not refused.accepted and np.allclose(refused.H, prior / prior[2, 2])
    assert "distinct peak" in refused.reasons[0]
    floor = register_dense(noisy, rgb, prior_H=prior, rgb_mask=m, min_corr=1.0, min_corr_distinct=0.5)
    assert not floor.accepted


def test_wrong_pair_is_not_a_distinct_peak_of_enough_correlation():
    """An unrelated image can show a peak (edges of rectangles against discs), but not with the correlation
    floor: the wrong pair stays refused however distinct its best shift looks."""
    thermal = synthetic_modality_image(_scene(6), np.random.default_rng(0))
    unrelated = _scene(7)
    h, w = thermal.shape
    res = register_dense(thermal, unrelated, prior_H=_h_about_centre(w, h, rot_deg=0.5, tx=2.0))
    assert not res.accepted and res.corr < 0.15
    assert res.peak_ratio is not None and math.isfinite(res.peak_ratio)


def test_model_selection_picks_similarity_on_a_similarity_warp():
    vis = _scene(8)
    h, w = vis.shape
    thermal = synthetic_modality_image(vis, np.random.default_rng(9))
    H = _h_about_centre(w, h, rot_deg=4.0, scale=1.05, tx=-6, ty=4)
    rgb, m = _warp(vis, H)
    res = register_dense(thermal, rgb, rgb_mask=m)
    assert res.model == "similarity"
    assert corner_error(res.H, H, w, h) < 0.5
    # and a clearly projective warp is not fitted by a similarity
    Hp = _h_about_centre(w, h, rot_deg=4.0, scale=1.05, px=0.03, py=-0.02)
    rgb2, m2 = _warp(vis, Hp)
    res2 = register_dense(thermal, rgb2, rgb_mask=m2)
    assert res2.model == "homography" and corner_error(res2.H, Hp, w, h) < 0.5


def test_pooled_drops_the_pair_that_disagrees():
    vis = _scene(10)
    h, w = vis.shape
    H = _h_about_centre(w, h, rot_deg=1.0, scale=1.02, tx=3, ty=-2)
    prior = H @ _h_about_centre(w, h, rot_deg=-0.6, tx=-3.0, ty=2.0)
    pairs = []
    for k in range(3):
        v = _scene(10 + 20 * k)
        rgb, m = _warp(v, H)
        pairs.append((synthetic_modality_image(v, np.random.default_rng(k)), rgb))
    pairs.append((synthetic_modality_image(_scene(99), np.random.default_rng(1)), _warp(_scene(98), H)[0]))  # mismatched
    res = register_dense_pooled(pairs, prior_H=prior)
    assert res.accepted and res.n_used == 3 and 3 not in res.used
    assert corner_error(res.H, H, w, h) < 0.5 and res.residual_px < 0.5
    assert res.pairs[3]["accepted"] is False


def test_bad_arguments_raise_one_line_errors():
    g = _scene(0)
    with pytest.raises(ValueError, match="prior_H"):
        register_dense(g, g, prior_H=np.eye(2))
    with pytest.raises(ValueError, match="unknown model"):
        register_dense(g, g, models=("projective",))
    with pytest.raises(ValueError, match="no pairs"):
        register_dense_pooled([])


# ------------------------------------------------------------------------------------------------
# real train pairs (RoadScene, `train` split only)
# ------------------------------------------------------------------------------------------------
TRAIN_PAIRS = ["FLIR_06660", "FLIR_09016"]


@pytest.mark.shared
@pytest.mark.slow
@pytest.mark.skipif(not (DATASETS / "registration_split.tsv").is_file(), reason="../shared/datasets absent")
@pytest.mark.parametrize("name", TRAIN_PAIRS)
def test_real_train_pair_registers_a_known_warp(name):
    rows = [ln.split("\t") for ln in (DATASETS / "registration_split.tsv").read_text().splitlines()
            if ln and not ln.startswith("#")]
    row = next(r for r in rows if name in r[1])
    assert row[0] == "train"  # never an eval pair
    t = cv2.imread(str(DATASETS / row[1]), cv2.IMREAD_GRAYSCALE)
    r = cv2.imread(str(DATASETS / row[2]), cv2.IMREAD_COLOR)
    r = cv2.resize(r, (t.shape[1], t.shape[0]), interpolation=cv2.INTER_AREA)
    h, w = t.shape
    tol = 3.0 * w / 640
    # the pair's own alignment (its ceiling) is within tolerance ...
    ceil = register_dense(t, r, prior_H=np.eye(3))
    assert corner_error(ceil.H_candidate, np.eye(3), w, h) < tol
    # ... and a rig-like misalignment of it is recovered by the generic search and by the prior search
    H = _h_about_centre(w, h, rot_deg=3.0, scale=0.95, tx=0.03 * w, ty=-0.02 * h, px=0.004)
    rw, m = _warp(r, H)
    gen = register_dense(t, rw, rgb_mask=m)
    assert gen.accepted and corner_error(gen.H, H, w, h) < tol
    prior = H @ _h_about_centre(w, h, rot_deg=0.8, scale=1.02, tx=0.02 * w)
    pri = register_dense(t, rw, prior_H=prior, rgb_mask=m)
    assert pri.accepted and corner_error(pri.H, H, w, h) < tol
