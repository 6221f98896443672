"""The shipped simulator-v2 DNA-Net (levee_inspect/models/weights/dnanet_sim_v2.pt) on frames of a held-out
simulator seed (seed 2: never trained or chosen on; the model card in docs/dnanet.md has the 200-frame figures:
IoU 59.5 %, v1 weights 28.0 %)."""

from __future__ import annotations

import numpy as np
import pytest

from levee_inspect.models.infer import default_weights_path

V2 = default_weights_path().with_name("dnanet_sim_v2.pt")
V1 = default_weights_path().with_name("dnanet_sim.pt")


@pytest.fixture(scope="module")
def heldout(tmp_path_factory):
    from levee_inspect.synth.dataset import write_dataset
    from levee_inspect.training.seg_data import SegDataset

    root = tmp_path_factory.mktemp("seed2")
    write_dataset(root, n=10, seed=2, pairs=False)
    ids = sorted(p.stem for p in (root / "images").glob("*.tif"))
    (root / "split" / "all.txt").write_text("\n".join(ids) + "\n")
    return SegDataset(root, "split/all.txt", role="test")


def _iou(weights, ds) -> dict:
    from levee_inspect.models.infer import SegmentRunner
    from levee_inspect.training.metrics import SegMetrics

    runner = SegmentRunner(weights, threads=1, bf16=False)
    met = SegMetrics()
    for i in range(len(ds)):
        img, mask = ds.load(i)
        met.update(runner.predict([img])[0] > 0.5, mask, ds.load_ignore(i, mask.shape))
    return met.result()


@pytest.mark.skipif(not V2.is_file(), reason="dnanet_sim_v2.pt not shipped")
def test_v2_weights_segment_heldout_v2_frames_better_than_v1(heldout):
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(V2)
    assert ck["arch"]["nb_filter"] == [8, 16, 32, 64] and ck["normalisation"]["input_scale"] == 0.25
    assert ck["train_config"]["training"]["optimizer"] == "adagrad"
    v2 = _iou(V2, heldout)
    v1 = _iou(V1, heldout)
    assert v2["n_targets"] >= 10
    assert v2["iou"] >= 0.45, v2
    assert v2["pd_overlap50"] >= 0.4, v2
    assert v2["iou"] >= v1["iou"] + 0.1, (v2, v1)
    assert np.isfinite(v2["fa_e6"])


FINE = default_weights_path().with_name("dnanet_sim_v2_fine.pt")


@pytest.mark.skipif(not FINE.is_file(), reason="dnanet_sim_v2_fine.pt not shipped")
def test_fine_tuned_weights_start_from_v2_run_at_240x192_and_segment_heldout_frames(heldout):
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(FINE)
    assert ck["arch"] == load_checkpoint(V2)["arch"] and ck["normalisation"]["input_scale"] == 0.375
    assert ck["train_config"]["init_weights"]["path"].endswith("dnanet_sim_v2.pt")
    fine = _iou(FINE, heldout)
    assert fine["iou"] >= 0.45 and fine["pd_overlap50"] >= 0.4, fine
    assert fine["iou"] >= _iou(V1, heldout)["iou"] + 0.1, fine


OBJECTS = default_weights_path().with_name("dnanet_sim_v2_objects.pt")
LONG = default_weights_path().with_name("dnanet_sim_v2_long.pt")
DEEP = default_weights_path().with_name("dnanet_sim_v2_deep.pt")


def _square_iou(weights, side: int, grey: int) -> float:
    """IoU of the prediction with one centred square of `grey` (sd 3) on noise around grey 60 (sd 6)."""
    from levee_inspect.models.infer import SegmentRunner

    rng = np.random.default_rng(0)
    img = np.clip(rng.normal(60, 6, (512, 640)), 0, 255).astype(np.uint8)
    y0, x0 = 256 - side // 2, 320 - side // 2
    img[y0:y0 + side, x0:x0 + side] = np.clip(rng.normal(grey, 3, (side, side)), 0, 255).astype(np.uint8)
    pred = SegmentRunner(weights, threads=1, bf16=False).predict([img])[0] > 0.5
    gt = np.zeros_like(pred)
    gt[y0:y0 + side, x0:x0 + side] = True
    return float((pred & gt).sum() / (pred | gt).sum())


@pytest.mark.skipif(not (DEEP.is_file() and OBJECTS.is_file()), reason="dnanet_sim_v2_deep.pt not shipped")
def test_deep_weights_have_five_levels_and_segment_large_objects_whole(heldout):
    """The default from 2026-12-21 to 2026-12-25 (docs/dnanet.md, "Five levels"): grown from the objects weights
    by training.init_partial; its fifth level is for large objects of moderate contrast, whose interior the
    4-level weights lose (benchmarks/probe_dnanet_extent.py)."""
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(DEEP)
    assert ck["arch"]["nb_filter"] == [8, 16, 32, 64, 128] and ck["normalisation"]["input_scale"] == 0.25
    init = ck["train_config"]["init_weights"]
    assert init["partial"] and init["path"].endswith("dnanet_sim_v2_objects.pt")
    assert _square_iou(DEEP, 240, 180) >= 0.8
    assert _square_iou(OBJECTS, 240, 180) < 0.5
    deep, objects = _iou(DEEP, heldout), _iou(OBJECTS, heldout)
    assert deep["iou"] >= 0.65 and deep["pd_overlap50"] >= 0.8, deep
    assert deep["iou"] >= objects["iou"] + 0.03, (deep, objects)


@pytest.mark.skipif(not (LONG.is_file() and OBJECTS.is_file()), reason="dnanet_sim_v2_long.pt not shipped")
def test_long_weights_continue_the_objects_weights_and_segment_heldout_frames_better(heldout):
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(LONG)
    assert ck["arch"] == load_checkpoint(OBJECTS)["arch"]
    assert ck["train_config"]["init_weights"]["path"].endswith("dnanet_sim_v2_objects.pt")
    long, objects = _iou(LONG, heldout), _iou(OBJECTS, heldout)
    assert long["iou"] >= 0.65 and long["iou"] >= objects["iou"] + 0.03, (long, objects)


DEEP_FINE = default_weights_path().with_name("dnanet_sim_v2_deep_fine.pt")


@pytest.mark.skipif(not (DEEP_FINE.is_file() and DEEP.is_file()), reason="dnanet_sim_v2_deep_fine.pt not shipped")
def test_deep_fine_weights_carry_the_fine_head_at_input_scale_half_and_segment_heldout_frames(heldout):
    """The opt-in fine-head weights (docs/dnanet.md, "The fine head, trained"): the deep weights' U on the frame
    at 1/4, a residual CSAM head at 1/2 that corrects its logit; warm-started from the deep weights."""
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(DEEP_FINE)
    assert ck["arch"]["fine_factor"] == 2 and ck["normalisation"]["input_scale"] == 0.5
    assert ck["arch"]["nb_filter"] == load_checkpoint(DEEP)["arch"]["nb_filter"]
    init = ck["train_config"]["init_weights"]
    assert init["partial"] and init["path"].endswith("dnanet_sim_v2_deep.pt")
    assert any(k.startswith("fine_head.") for k in ck["state_dict"])
    assert float(ck["state_dict"]["fine_head.weight"].abs().max()) > 0  # the head has learnt something
    fine, deep = _iou(DEEP_FINE, heldout), _iou(DEEP, heldout)
    assert fine["iou"] >= 0.65 and fine["pd_overlap50"] >= 0.8, fine
    assert fine["pd"] >= deep["pd"], (fine, deep)  # finer masks: centroids within 3 px more often (test split 61 vs 57 %)
    assert _square_iou(DEEP_FINE, 240, 180) >= 0.8


DEEP_WD = default_weights_path().with_name("dnanet_sim_v2_deep_wd.pt")


@pytest.mark.skipif(not (DEEP_WD.is_file() and DEEP.is_file()), reason="dnanet_sim_v2_deep_wd.pt not shipped")
def test_deep_wd_weights_are_the_default_and_leave_extended_warm_terrain_of_heldout_winter_frames_alone(
        heldout, tmp_path):
    """The default since 2026-12-25, chosen on the validation flights (docs/dnanet.md, "With hazard-free winter
    frames"): the deep weights' arch and init; on 10 winter_decoys frames of the held-out seed 2 they mark a
    small fraction of the pixels the deep weights mark outside every target (measured: 203 against 29,500),
    and they still segment the mixed held-out frames."""
    from levee_inspect.models.infer import SegmentRunner
    from levee_inspect.models.weights_io import load_checkpoint
    from levee_inspect.synth.dataset import write_dataset
    from levee_inspect.training.seg_data import SegDataset

    assert default_weights_path() == DEEP_WD
    ck = load_checkpoint(DEEP_WD)
    assert ck["arch"] == load_checkpoint(DEEP)["arch"] and ck["normalisation"]["input_scale"] == 0.25
    assert ck["train_config"]["init_weights"]["path"].endswith("dnanet_sim_v2_deep.pt")
    write_dataset(tmp_path, n=1, seed=2, pairs=False, winter_decoys=10)
    ids = sorted(p.stem for p in (tmp_path / "images").glob("*.tif"))[1:]
    (tmp_path / "split" / "decoys.txt").write_text("\n".join(ids) + "\n")
    ds = SegDataset(tmp_path, "split/decoys.txt", role="test")
    false_px = {}
    for w in (DEEP, DEEP_WD):
        runner = SegmentRunner(w, threads=1, bf16=False)
        n = 0
        for i in range(len(ds)):
            img, mask = ds.load(i)
            ign = ds.load_ignore(i, mask.shape)
            n += int((runner.predict([img])[0] > 0.5)[~mask & ~(ign if ign is not None else False)].sum())
        false_px[w.name] = n
    assert false_px[DEEP_WD.name] < 0.25 * false_px[DEEP.name], false_px
    wd = _iou(DEEP_WD, heldout)
    assert wd["iou"] >= 0.65 and wd["pd_overlap50"] >= 0.8, wd
