"""Cross-modal training data: the split loader refuses eval pairs; samples are geometrically consistent;
the two losses behave."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from levee_inspect.training.pairs_data import PairSampler, assert_not_eval, read_split

DATASETS = Path(__file__).resolve().parents[3] / ".." / "shared" / "datasets"


def _fake_root(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    (tmp_path / "ir").mkdir()
    (tmp_path / "vis").mkdir()
    lines = ["# split\tir\tvis"]
    for i, split in enumerate(["train", "train", "eval"]):
        base = cv2.GaussianBlur(rng.uniform(0, 255, (200, 260)).astype(np.float32), (0, 0), 3)
        base = cv2.normalize(base, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        cv2.imwrite(str(tmp_path / "ir" / f"{i}.png"), base)
        cv2.imwrite(str(tmp_path / "vis" / f"{i}.png"), cv2.cvtColor(255 - base, cv2.COLOR_GRAY2BGR))
        lines.append(f"{split}\tir/{i}.png\tvis/{i}.png")
    (tmp_path / "registration_split.tsv").write_text("\n".join(lines) + "\n")
    return tmp_path


def test_loader_returns_train_only_and_refuses_eval(tmp_path):
    root = _fake_root(tmp_path)
    pairs = read_split(root, "train")
    assert [p[0].name for p in pairs] == ["0.png", "1.png"]
    with pytest.raises(ValueError, match="only 'train'"):
        read_split(root, "eval")
    with pytest.raises(ValueError, match="evaluation image"):
        assert_not_eval([root / "vis" / "2.png"], root)
    with pytest.raises(ValueError, match="evaluation image"):
        PairSampler([(root / "ir" / "2.png", root / "vis" / "2.png")], datasets_root=root)


def test_sample_is_geometrically_consistent(tmp_path):
    root = _fake_root(tmp_path)
    s = PairSampler(read_split(root), crop_px=96, seed=3, datasets_root=root)
    b = s.sample()
    assert b["img_a"].shape == (1, 96, 96) and b["img_b"].shape == (1, 96, 96)
    assert b["label_a"].shape == (12, 12) and b["label_a"].max() <= 64
    v = b["pts_valid"]
    assert v.sum() > 20
    pa = np.c_[b["pts_a"][v], np.ones(v.sum())] @ b["H_ab"].T
    np.testing.assert_allclose(pa[:, :2] / pa[:, 2:], b["pts_b"][v], atol=1e-3)
    assert ((b["label_a"] < 64) & b["valid_a"]).sum() > 0


def test_losses_prefer_the_right_answer():
    torch = pytest.importorskip("torch")
    from levee_inspect.training.train_superpoint import descriptor_loss, detector_loss

    g = torch.Generator().manual_seed(0)
    desc = torch.nn.functional.normalize(torch.randn(1, 16, 6, 6, generator=g), dim=1)
    ys, xs = torch.meshgrid(torch.arange(6), torch.arange(6), indexing="ij")
    pts = torch.stack([xs.flatten() * 8 + 3.5, ys.flatten() * 8 + 3.5], dim=1)[None].float()
    valid = torch.ones(1, 36, dtype=torch.bool)
    same, acc_same = descriptor_loss(desc, desc, pts, pts, valid, 0.1, 4.0)
    other = torch.nn.functional.normalize(torch.randn(1, 16, 6, 6, generator=g), dim=1)
    diff, acc_diff = descriptor_loss(desc, other, pts, pts, valid, 0.1, 4.0)
    assert float(same) < float(diff) and float(acc_same) == 1.0 and float(acc_diff) < 0.5
    label = torch.full((1, 4, 4), 64)
    label[0, 1, 2] = 10
    semi = torch.zeros(1, 65, 4, 4)
    good = semi.clone()
    good[0, 64] = 12.0
    good[0, 64, 1, 2] = 0.0
    good[0, 10, 1, 2] = 12.0
    ok = torch.ones(1, 4, 4, dtype=torch.bool)
    assert float(detector_loss(good, label, ok)) < 0.01 < float(detector_loss(semi, label, ok))


@pytest.mark.shared
def test_real_split_has_train_pairs_and_no_eval_leak():
    if not (DATASETS / "registration_split.tsv").is_file():
        pytest.skip("shared datasets absent")
    pairs = read_split(DATASETS)
    assert len(pairs) >= 20
    assert not any("llvip" in str(p) for pair in pairs for p in pair)
    with pytest.raises(ValueError):
        assert_not_eval([DATASETS / "llvip_pairs_sample" / "visible" / "190001.jpg"], DATASETS)
    m2ed = DATASETS / "uav_facade_rgbt_m2ed" / "Field Experiment" / "Temperature difference"
    with pytest.raises(ValueError):
        assert_not_eval([m2ed / "Thermal images" / "Original UAV images" / "DJI_0978.JPG"], DATASETS)
