"""benchmarks/dnanet_real_frames.py: the water / plume heuristic on synthetic frames (and on two real
Devils River frames when ../shared is there), the flagged-pixel breakdown, and the segment stage's
thresholding rule as the benchmark re-applies it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mod(load_benchmark):
    return load_benchmark("dnanet_real_frames")


def _scene(plume_counts: float, seed: int = 0):
    """512 x 640 raw counts: a rough bank (columns < 260) beside smooth water, and (when
    plume_counts > 0) a warmer smooth band in the water along the far bank (columns >= 470)."""
    import cv2

    rng = np.random.default_rng(seed)
    h, w = 512, 640
    bank = 5550 + cv2.GaussianBlur(rng.normal(0, 40, (h, w)).astype(np.float32), (0, 0), 1.0)
    water = 5480 + rng.normal(0, 1.5, (h, w)).astype(np.float32)
    cols = np.arange(w)[None, :].repeat(h, 0)
    plume_true = cols >= 470
    # a soft edge (10 px ramp), as a mixing plume has
    ramp = np.clip((cols - 465) / 10.0, 0, 1).astype(np.float32)
    water = water + plume_counts * ramp
    a = np.where(cols < 260, bank, water).astype(np.float32)
    return a, cols >= 260, plume_true


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_heuristic_finds_water_and_a_warm_plume(mod):
    a, water_true, plume_true = _scene(40.0)
    water, plume, info = mod.water_plume_masks(a)
    assert _iou(water, water_true) > 0.9
    assert _iou(plume, plume_true) > 0.8
    assert not (plume & ~water).any()
    assert info["water_base"] == pytest.approx(5480, abs=3)
    assert info["plume_threshold"] == pytest.approx(info["water_base"] + mod.PLUME_MARGIN_COUNTS)


def test_heuristic_no_plume_below_the_margin(mod):
    # a 12-count warm band is under the 20-count margin: water, but no plume
    a, water_true, _ = _scene(12.0, seed=1)
    water, plume, _ = mod.water_plume_masks(a)
    assert _iou(water, water_true) > 0.9
    assert plume.sum() == 0


def test_heuristic_all_rough_frame_has_no_water(mod):
    import cv2

    rng = np.random.default_rng(2)
    a = 5550 + cv2.GaussianBlur(rng.normal(0, 40, (256, 320)).astype(np.float32), (0, 0), 1.0)
    water, plume, info = mod.water_plume_masks(a)
    assert water.sum() == 0 and plume.sum() == 0 and info["water_base"] is None


def test_class_breakdown_counts_shares_and_rates(mod):
    water = np.zeros((4, 10), bool)
    water[:, 5:] = True  # 20 px of water
    plume = np.zeros_like(water)
    plume[:, 8:] = True  # 8 px of plume, inside the water
    flagged = np.zeros_like(water)
    flagged[0, :3] = True  # 3 bank px
    flagged[0, 6] = True  # 1 open-water px
    flagged[:2, 9] = True  # 2 plume px
    cb = mod.class_breakdown(flagged, water, plume)
    assert cb["px"] == {"bank": 20, "open_water": 12, "plume": 8}
    assert cb["flagged"] == {"bank": 3, "open_water": 1, "plume": 2}
    assert cb["share"]["bank"] == pytest.approx(0.5)
    assert cb["rate"]["open_water"] == pytest.approx(1 / 12)
    assert cb["plume_recall"] == pytest.approx(2 / 8)
    none = mod.class_breakdown(np.zeros_like(water), water, np.zeros_like(water))
    assert none["share"]["bank"] is None and none["plume_recall"] is None


def test_segmenter_applies_the_segment_stage_rule(mod, tmp_path):
    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.weights_io import save_checkpoint
    from levee_inspect.stages.segment import SegmentConfig

    arch = {"in_channels": 1, "num_classes": 1, "nb_filter": [4, 8, 16, 32], "num_blocks": [1, 1, 1],
            "deep_supervision": True}
    net = build_from_arch(arch)
    norm = {"scale": 1 / 255, "mean": 0.45, "std": 0.225, "input_scale": 0.5}
    p = save_checkpoint(tmp_path / "tiny.pt", {"state_dict": net.state_dict(), "arch": arch, "train_config": {},
                                               "metrics": {}, "normalisation": norm})
    seg = mod.Segmenter(p, bf16="off")
    cfg = SegmentConfig()
    assert (seg.threshold, seg.min_area_px) == (cfg.threshold, cfg.min_area_px)
    # probabilities come back at full size whatever input_scale
    rng = np.random.default_rng(3)
    imgs = [rng.integers(0, 256, (64, 80), dtype=np.uint8) for _ in range(2)]
    probs = seg.probs(imgs)
    assert [q.shape for q in probs] == [(64, 80), (64, 80)]
    # the same probabilities as the segment stage's SegmentRunner (BatchNorm folded there)
    from levee_inspect.models.infer import SegmentRunner

    ref = SegmentRunner(p, bf16=False).predict(imgs)
    for q, r in zip(probs, ref, strict=True):
        np.testing.assert_allclose(q, r, atol=1e-4)
    prob = np.zeros((32, 32), np.float32)
    prob[2:6, 2:6] = 0.9  # 16 px: kept
    prob[20, 20:23] = 0.9  # 3 px: under min_area_px (4), dropped
    prob[10:12, 25:27] = 0.5  # exactly the threshold: not above it
    labels, regs = seg.regions(prob)
    assert len(regs) == 1 and regs[0].area_px == 16
    assert set(np.unique(labels)) == {0, 1} and (labels > 0).sum() == 16


@pytest.mark.shared
def test_heuristic_on_real_devils_frames(mod):
    src = mod.devils_dir() / "tiff_bias_removed"
    if not (src / "20170209_110449.tiff").is_file():
        pytest.skip(f"shared dataset absent: {src}")
    # 110449: the plume beside the east bank (docs/devils_river.md); 110300: before the plume
    a = mod._read(src / "20170209_110449.tiff", raw_counts=True)
    water, plume, _ = mod.water_plume_masks(a)
    assert 0.3 < water.mean() < 0.7
    assert plume.mean() > 0.08
    cols = np.nonzero(water)[1]
    assert np.nonzero(plume)[1].mean() > np.median(cols)  # on the east (right) side of the water
    a0 = mod._read(src / "20170209_110300.tiff", raw_counts=True)
    w0, p0, _ = mod.water_plume_masks(a0)
    assert w0.mean() > 0.3 and p0.mean() < 0.01
