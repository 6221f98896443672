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
