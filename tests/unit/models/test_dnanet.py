import pytest
import torch

from levee_inspect.models.dnanet import (
    BACKBONES,
    ChannelAttention,
    DNANet,
    ResCBAMBlock,
    SpatialAttention,
    build_from_arch,
    normalise,
)

TINY = dict(nb_filter=(2, 4, 4, 8, 8), num_blocks=(1, 1, 1, 1))


@pytest.mark.parametrize("hw", [(32, 32), (37, 50), (17, 16), (512, 640)])
def test_any_input_size_returns_input_size(hw):
    torch.manual_seed(0)
    # the thermal frame size runs at the narrowest widths to stay fast
    net = DNANet(**(TINY if hw[0] < 100 else dict(nb_filter=(1, 2, 2, 2, 2), num_blocks=(1, 1, 1, 1)))).eval()
    with torch.inference_mode():
        outs = net(torch.randn(1, 1, *hw))
    # deep supervision: heads on L^{0,1}, L^{0,2}, L^{0,3} and the fused map
    assert len(outs) == 4
    for o in outs:
        assert o.shape == (1, 1, *hw)
        assert torch.isfinite(o).all()


def test_without_deep_supervision_and_levels():
    net = DNANet(nb_filter=(2, 4, 8), num_blocks=(1, 1), deep_supervision=False).eval()
    assert net.stride == 4
    with torch.inference_mode():
        (o,) = net(torch.randn(2, 1, 30, 22))
    assert o.shape == (2, 1, 30, 22)
    ds = DNANet(nb_filter=(2, 4, 8), num_blocks=(1, 1))
    assert len(ds(torch.randn(1, 1, 16, 16))) == 2


def test_padding_does_not_leak_into_output_size_or_batch():
    torch.manual_seed(1)
    net = DNANet(**TINY).eval()
    x = torch.randn(2, 1, 20, 24)
    with torch.inference_mode():
        both = net(x)[-1]
        one = net(x[1:])[-1]
    torch.testing.assert_close(both[1:], one, rtol=1e-4, atol=1e-5)


def test_published_layout_channels_and_depths():
    net = DNANet(nb_filter=(16, 32, 64, 128, 256), num_blocks="resnet34")
    assert [len(net.nodes[f"{i}_0"]) for i in range(1, 5)] == list(BACKBONES["resnet34"])
    # L^{1,1} takes [L^{1,0}, up(L^{2,0}), maxpool(L^{0,1})] = 32 + 64 + 16 channels (eq. 5)
    assert net.nodes["1_1"].conv1.in_channels == 32 + 64 + 16
    # L^{0,4} takes four dense skips of 16 and up(L^{1,3}) of 32
    assert net.nodes["0_4"].conv1.in_channels == 4 * 16 + 32
    # L^{2,2}: 2 x 64 + 128 + 32
    assert net.nodes["2_2"].conv1.in_channels == 2 * 64 + 128 + 32
    assert net.fpf_fuse.conv1.in_channels == 5 * 16
    n_params = sum(p.numel() for p in DNANet(num_blocks="resnet18").parameters())
    assert 3.5e6 < n_params < 5.0e6  # the published ResNet-18 DNA-Net has ~4.7 M
    with pytest.raises(ValueError):
        DNANet(nb_filter=(4, 8, 16), num_blocks=(1, 1, 1))
    with pytest.raises(ValueError):
        build_from_arch({"nb_filter": [2, 4], "num_blocks": [1], "dropout": 0.1})


def test_channel_attention_math():
    ca = ChannelAttention(2, ratio=16)  # hidden width max(2 // 16, 1) = 1
    with torch.no_grad():
        ca.fc1.weight.copy_(torch.tensor([[1.0, 1.0]]).view(1, 2, 1, 1))
        ca.fc2.weight.copy_(torch.tensor([[1.0], [-1.0]]).view(2, 1, 1, 1))
    x = torch.tensor([[[[1.0, 3.0]], [[0.0, 2.0]]]])  # (1, 2, 1, 2)
    # max-pool: (3, 2) -> relu(5) -> (5, -5); avg-pool: (2, 1) -> relu(3) -> (3, -3)
    expected = torch.sigmoid(torch.tensor([8.0, -8.0])).view(1, 2, 1, 1)
    torch.testing.assert_close(ca(x), expected)


def test_spatial_attention_math():
    sa = SpatialAttention()
    with torch.no_grad():
        sa.conv.weight.zero_()
        sa.conv.weight[0, 0, 3, 3] = 1.0  # centre tap on the channel max
        sa.conv.weight[0, 1, 3, 3] = 2.0  # centre tap on the channel mean
    x = torch.tensor([[[[1.0, -2.0]], [[3.0, 0.0]]]])
    # pixel 0: max 3, mean 2 -> 3 + 4 = 7; pixel 1: max 0, mean -1 -> -2
    torch.testing.assert_close(sa(x), torch.sigmoid(torch.tensor([[[[7.0, -2.0]]]])))


def test_block_applies_ms_times_mc_before_identity():
    torch.manual_seed(0)
    blk = ResCBAMBlock(3, 3).eval()
    x = torch.randn(1, 3, 8, 8)
    with torch.no_grad():
        body = blk.bn2(blk.conv2(torch.relu(blk.bn1(blk.conv1(x)))))
        mc = blk.ca(body)
        l2 = blk.sa(mc * body) * (mc * body)  # L'' = Ms(Mc L) * Mc * L
        torch.testing.assert_close(blk(x), torch.relu(l2 + x))


def test_normalise():
    import numpy as np

    t = normalise(np.array([[0, 255]], np.uint8))
    assert t.shape == (1, 1, 1, 2)
    torch.testing.assert_close(t.flatten(), torch.tensor([-0.45 / 0.225, 0.55 / 0.225]))


def test_gradients_reach_every_parameter():
    net = DNANet(nb_filter=(2, 2, 2), num_blocks=(1, 1))
    loss = sum(o.mean() for o in net(torch.randn(1, 1, 8, 8)))
    loss.backward()
    missing = [n for n, p in net.named_parameters() if p.grad is None]
    assert missing == []


# --- fine head (fine_factor > 0) -------------------------------------------------------------------------


def _with_stats(net: torch.nn.Module) -> torch.nn.Module:
    """Non-trivial BatchNorm statistics and affine parameters, as after training."""
    g = torch.Generator().manual_seed(11)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.copy_(torch.rand(m.running_mean.shape, generator=g) - 0.5)
            m.running_var.copy_(torch.rand(m.running_var.shape, generator=g) + 0.5)
            m.weight.data.copy_(torch.rand(m.weight.shape, generator=g) + 0.5)
            m.bias.data.copy_(torch.rand(m.bias.shape, generator=g) * 0.6 - 0.3)
    return net


def test_untrained_fine_head_returns_the_u_logits_on_the_pooled_frame_upsampled():
    import torch.nn.functional as F

    torch.manual_seed(5)
    u = _with_stats(DNANet(**TINY)).eval()
    fine = DNANet(**TINY, fine_factor=2, fine_width=3).eval()
    missing, unexpected = fine.load_state_dict(u.state_dict(), strict=False)
    assert not unexpected and missing and all(k.startswith("fine_") for k in missing)
    x = torch.randn(2, 1, 40, 48)
    with torch.inference_mode():
        ref = u(F.avg_pool2d(x, 2))
        outs = fine(x)
    # the U's heads (deep supervision + fused) at x's size, then the refined logit LAST
    assert len(outs) == len(ref) + 1
    for o in outs:
        assert o.shape == (2, 1, 40, 48)
    for a, b in zip(outs[:-1], ref, strict=True):
        torch.testing.assert_close(a, F.interpolate(b, size=(40, 48), mode="bilinear", align_corners=False))
    # the zero-initialised 1x1: the refined logit is the fused one until the head learns
    torch.testing.assert_close(outs[-1], outs[-2])


@pytest.mark.parametrize("hw", [(37, 50), (33, 31)])
def test_fine_head_odd_sizes_are_padded_and_cropped_back(hw):
    torch.manual_seed(6)
    net = DNANet(**TINY, fine_factor=2).eval()
    torch.nn.init.normal_(net.fine_head.weight)
    with torch.inference_mode():
        outs = net(torch.randn(1, 1, *hw))
    assert [o.shape for o in outs] == [(1, 1, *hw)] * 5
    assert all(torch.isfinite(o).all() for o in outs)
    # a trained (non-zero) head changes the refined logit
    assert not torch.allclose(outs[-1], outs[-2])


def test_fine_head_is_built_from_its_arch_and_folds_with_the_batchnorms():
    import copy

    from levee_inspect.models.infer import fuse_conv_bn

    torch.manual_seed(7)
    net = build_from_arch({**TINY, "fine_factor": 4, "fine_width": 4})
    assert net.fine_factor == 4 and net.fine_block.conv1.in_channels == 4 + TINY["nb_filter"][0] + 1
    torch.nn.init.normal_(net.fine_head.weight, std=0.5)
    _with_stats(net).eval()
    x = torch.randn(2, 1, 32, 48)
    with torch.inference_mode():
        ref = net(x)
        out = fuse_conv_bn(copy.deepcopy(net))(x)
    for a, b in zip(out, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError):
        DNANet(**TINY, fine_factor=-1)


def test_fine_head_trains_from_its_zero_init_and_beats_the_fused_logit():
    """A disc whose edge falls mid-cell at 1/2 resolution: gradients reach the zero-initialised head
    (zero init is not a dead end) and within 60 steps its refined logit fits the disc at full resolution
    better than the fused logit of the U below it."""
    torch.manual_seed(8)
    net = DNANet(**TINY, fine_factor=2, fine_width=4)
    yy, xx = torch.meshgrid(torch.arange(32.0), torch.arange(32.0), indexing="ij")
    y = (((yy - 15.5) ** 2 + (xx - 16.3) ** 2) < 7.3**2).float()[None, None].repeat(4, 1, 1, 1)
    x = y * 2 - 1 + 0.1 * torch.randn_like(y)
    opt = torch.optim.Adam(net.parameters(), lr=0.01)
    head0 = net.fine_head.weight.detach().clone()
    for _ in range(60):
        outs = net(x)
        loss = sum(F_bce(o, y) for o in outs) / len(outs)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert not torch.equal(net.fine_head.weight, head0)
    with torch.no_grad():  # batch statistics: 60 steps leave the running ones unsettled
        outs = net(x)
    err_refined = ((outs[-1] > 0).float() != y).float().mean().item()
    err_fused = ((outs[-2] > 0).float() != y).float().mean().item()
    assert err_refined < 0.02
    assert err_refined < err_fused


def F_bce(logit: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    return torch.nn.functional.binary_cross_entropy_with_logits(logit, y)
