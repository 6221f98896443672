"""SuperPoint architecture: shapes, unit descriptors, heatmap layout, NMS, borders, weight loading."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from levee_inspect.models.superpoint import (  # noqa: E402
    PUBLISHED_WIDTHS,
    SuperPoint,
    SuperPointConfig,
    heatmap_from_semi,
    load_superpoint,
    remove_borders,
    sample_descriptors,
    simple_nms,
)


def _net(**kw) -> SuperPoint:
    torch.manual_seed(0)
    return SuperPoint(SuperPointConfig(widths=(8, 8, 16, 16, 32), desc_dim=24, **kw)).eval()


def test_forward_shapes_and_unit_descriptors():
    net = _net()
    semi, desc = net(torch.rand(2, 1, 64, 96))
    assert semi.shape == (2, 65, 8, 12)
    assert desc.shape == (2, 24, 8, 12)
    np.testing.assert_allclose(desc.norm(dim=1).detach().numpy(), 1.0, atol=1e-5)


def test_parameter_names_follow_published_layout():
    names = {k.split(".")[0] for k in SuperPoint().state_dict()}
    expected = {f"conv{i}{s}" for i in range(1, 5) for s in "ab"} | {"convPa", "convPb", "convDa", "convDb"}
    assert names == expected


def test_heatmap_cell_layout():
    semi = torch.full((1, 65, 2, 3), -10.0)
    semi[0, 64] = 10.0  # dustbin everywhere ...
    semi[0, 64, 1, 2] = -10.0
    semi[0, 8 * 5 + 3, 1, 2] = 10.0  # ... except cell (1, 2): pixel row 5, col 3 inside it
    heat = heatmap_from_semi(semi)
    assert heat.shape == (1, 16, 24)
    y, x = np.unravel_index(int(heat[0].argmax()), heat[0].shape)
    assert (y, x) == (8 + 5, 16 + 3)
    assert float(heat[0, y, x]) > 0.99


def test_nms_keeps_local_maxima_only():
    heat = torch.zeros(20, 20)
    heat[5, 5], heat[6, 7], heat[15, 15] = 0.9, 0.5, 0.4
    out = simple_nms(heat, radius=3)
    kept = set(map(tuple, torch.nonzero(out).tolist()))
    assert kept == {(5, 5), (15, 15)}


def test_remove_borders():
    k = torch.tensor([[1.0, 10.0], [10.0, 10.0], [10.0, 28.0], [35.0, 5.0]])
    s = torch.arange(4.0)
    kk, ss = remove_borders(k, s, border_px=4, height=30, width=40)
    assert kk.tolist() == [[10.0, 10.0], [35.0, 5.0]]
    assert ss.tolist() == [1.0, 3.0]


def test_sample_descriptors_at_cell_centres():
    d = torch.zeros(1, 2, 3, 4)
    d[0, 0] = torch.arange(12.0).view(3, 4) + 1.0
    d[0, 1] = 1.0
    # pixel (8*2 + 3.5, 8*1 + 3.5) is the centre of cell (row 1, col 2): value 7 in channel 0
    v = sample_descriptors(d, torch.tensor([[19.5, 11.5]]))
    expected = np.array([7.0, 1.0]) / np.hypot(7.0, 1.0)
    np.testing.assert_allclose(v.numpy()[0], expected, atol=1e-5)


def test_detect_outputs():
    net = _net(detection_threshold=0.0, max_keypoints=50, border_px=4)
    res = net.detect(torch.rand(1, 1, 61, 83))[0]  # not a multiple of 8: padded inside
    k, s, d = res["keypoints"], res["scores"], res["descriptors"]
    assert k.dtype == np.float32 and k.shape[1] == 2 and len(k) == len(s) == len(d) <= 50
    assert len(k) > 10
    assert (k[:, 0] >= 4).all() and (k[:, 0] < 83 - 4).all() and (k[:, 1] >= 4).all() and (k[:, 1] < 61 - 4).all()
    assert np.all(np.diff(s) <= 0)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)


def test_load_plain_published_state_dict(tmp_path):
    torch.manual_seed(1)
    net = SuperPoint(SuperPointConfig(widths=PUBLISHED_WIDTHS, desc_dim=256))
    torch.save(net.state_dict(), tmp_path / "published_layout.pth")
    loaded = load_superpoint(tmp_path / "published_layout.pth")
    x = torch.rand(1, 1, 32, 32)
    np.testing.assert_allclose(loaded(x)[1].detach().numpy(), net.eval()(x)[1].detach().numpy(), atol=1e-6)


def test_load_levee_format_keeps_its_config(tmp_path):
    net = _net()
    torch.save({"state_dict": net.state_dict(), "config": net.config.to_dict(), "meta": {}}, tmp_path / "w.pt")
    loaded = load_superpoint(tmp_path / "w.pt", SuperPointConfig(max_keypoints=7))
    assert loaded.config.desc_dim == 24 and loaded.config.max_keypoints == 7


def test_shipped_weights_load_if_present():
    from pathlib import Path

    p = Path(__file__).resolve().parents[3] / "levee_inspect" / "models" / "weights" / "superpoint_xmodal.pt"
    if not p.is_file():
        pytest.skip("no shipped weights")
    assert p.stat().st_size < 10 * 1024 * 1024
    net = load_superpoint(p)
    res = net.detect(torch.rand(1, 1, 96, 128))[0]
    assert res["descriptors"].shape[1] == net.config.desc_dim


def test_nms_by_dilation_equals_max_pool_with_ties_and_borders():
    import torch.nn.functional as F

    torch.manual_seed(0)
    heat = torch.rand(2, 37, 53)
    heat[0, 10:13, 20:23] = 2.0  # a plateau: every tied maximum survives in both
    heat[1, 0, 0] = 3.0  # a corner maximum (padding must not win)
    fast = simple_nms(heat, radius=4)  # CPU float32 without grad: the cv2.dilate path
    mx = F.max_pool2d(heat[:, None], kernel_size=9, stride=1, padding=4)[:, 0]
    ref = torch.where(heat == mx, heat, torch.zeros_like(heat))
    assert torch.equal(fast, ref)
    g = heat.clone().requires_grad_(True)  # the training path keeps max_pool2d
    assert torch.equal(simple_nms(g, radius=4).detach(), ref)
