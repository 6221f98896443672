import numpy as np
import pytest
import torch

from levee_inspect.training.losses import deep_supervision_loss, soft_iou_loss
from levee_inspect.training.metrics import SegMetrics, image_pd_fa


def _disk(h, w, cy, cx, r):
    yy, xx = np.mgrid[:h, :w]
    return (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r


def test_pd_three_pixel_centroid_rule():
    gt = _disk(40, 40, 20, 20, 2)
    near = _disk(40, 40, 20, 22.9, 2)  # same shape, centroid 2.9 px away -> detected
    far = np.roll(gt, 3, axis=1)  # centroid exactly 3 px away -> not (DNA-Net: distance < 3)
    assert image_pd_fa(near, gt)["n_detected"] == 1
    r = image_pd_fa(far, gt)
    assert r["n_detected"] == 0 and r["n_false_regions"] == 1 and r["false_px"] == far.sum()


def test_pd_fa_pf_iou_on_hand_made_masks():
    h, w = 100, 100
    gt = np.zeros((h, w), bool)
    gt[10:14, 10:14] = True  # target A (16 px), centroid (11.5, 11.5)
    gt[60:62, 60:62] = True  # target B (4 px), missed
    pred = np.zeros((h, w), bool)
    pred[10:14, 11:15] = True  # matches A (centroid 1 px off), 12 px overlap
    pred[80:85, 20:25] = True  # false alarm, 25 px
    m = SegMetrics()
    m.update(pred, gt)
    res = m.result()
    assert res["pd"] == pytest.approx(0.5)
    assert res["fa_e6"] == pytest.approx(25 / 10000 * 1e6)  # pixel fraction x 1e6
    assert res["pf"] == pytest.approx(1 / 2)  # 1 false region / 2 targets
    inter, union = 12, 16 + 4 + 16 + 25 - 12
    assert res["iou"] == pytest.approx(inter / union)
    assert res["n_images"] == 1 and res["n_targets"] == 2


def test_dataset_iou_vs_niou_and_any_size():
    m = SegMetrics()
    a = np.zeros((10, 10), bool)
    a[0:2, 0:2] = True
    m.update(a, a)  # IoU 1
    b_gt = np.zeros((7, 13), bool)
    b_gt[0:2, 0:8] = True
    b_pred = np.zeros((7, 13), bool)
    b_pred[0:2, 0:4] = True  # IoU 0.5
    m.update(b_pred, b_gt)
    res = m.result()
    assert res["niou"] == pytest.approx(0.75)
    assert res["iou"] == pytest.approx((4 + 8) / (4 + 16))
    with pytest.raises(ValueError):
        m.update(np.zeros((3, 3)), np.zeros((3, 4)))


def test_one_prediction_matches_one_target_only():
    gt = np.zeros((20, 20), bool)
    gt[5, 5] = gt[5, 7] = True  # two 1-px targets 2 px apart
    pred = np.zeros((20, 20), bool)
    pred[5, 6] = True
    r = image_pd_fa(pred, gt)
    assert r["n_targets"] == 2 and r["n_detected"] == 1 and r["n_false_regions"] == 0


def test_soft_iou_value():
    logits = torch.tensor([[[[10.0, -10.0], [0.0, 0.0]]]])
    target = torch.tensor([[[[1.0, 0.0], [1.0, 0.0]]]])
    p = torch.sigmoid(logits)
    inter = p[0, 0, 0, 0] + 0.5
    expected = 1 - (inter + 1) / (p.sum() + 2 - inter + 1)
    torch.testing.assert_close(soft_iou_loss(logits, target), expected)
    perfect = soft_iou_loss(torch.tensor([[[[50.0, -50.0]]]]), torch.tensor([[[[1.0, 0.0]]]]), smooth=0.0)
    assert float(perfect) == pytest.approx(0.0, abs=1e-6)
    outs = [logits, torch.full_like(logits, -50.0)]
    ds = deep_supervision_loss(outs, target)
    torch.testing.assert_close(ds, (soft_iou_loss(outs[0], target) + soft_iou_loss(outs[1], target)) / 2)


def test_pd_overlap50_counts_large_partly_found_targets():
    gt = np.zeros((60, 60), bool)
    gt[10:40, 10:40] = True  # 900 px target
    pred = np.zeros((60, 60), bool)
    pred[10:40, 10:30] = True  # 2/3 of it: centroid 5 px off -> not a DNA-Net detection
    m = SegMetrics()
    m.update(pred, gt)
    res = m.result()
    assert res["pd"] == 0.0 and res["pd_overlap50"] == 1.0
    pred2 = np.zeros((60, 60), bool)
    pred2[10:40, 10:20] = True  # 1/3 covered
    assert image_pd_fa(pred2, gt)["n_covered50"] == 0
