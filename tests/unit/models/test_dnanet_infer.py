import numpy as np
import torch

from levee_inspect.models.dnanet import NORMALISATION, DNANet, normalise
from levee_inspect.models.infer import SegmentRunner, cpu_supports_bf16
from levee_inspect.models.weights_io import save_checkpoint

ARCH = {"in_channels": 1, "num_classes": 1, "nb_filter": [2, 4, 4, 8], "num_blocks": [1, 1, 1], "deep_supervision": True}


def _weights(tmp_path):
    torch.manual_seed(0)
    net = DNANet(**ARCH)
    ck = {"state_dict": net.state_dict(), "arch": ARCH, "train_config": {}, "metrics": {}, "normalisation": dict(NORMALISATION)}
    return save_checkpoint(tmp_path / "w.pt", ck), net


def test_runner_matches_plain_model_and_batches_mixed_sizes(tmp_path):
    path, net = _weights(tmp_path)
    runner = SegmentRunner(path, threads=1, bf16=False, batch=2)
    rng = np.random.default_rng(0)
    imgs = [rng.integers(0, 256, s, dtype=np.uint8) for s in [(24, 40), (24, 40), (24, 40), (19, 33)]]
    probs = runner.predict(imgs)
    assert [p.shape for p in probs] == [(24, 40)] * 3 + [(19, 33)]
    assert all(p.dtype == np.float32 and 0 <= p.min() and p.max() <= 1 for p in probs)
    net.eval()
    with torch.inference_mode():
        ref = torch.sigmoid(net(normalise(imgs[3]))[-1])[0, 0].numpy()
    np.testing.assert_allclose(probs[3], ref, atol=1e-5)


def test_bf16_close_to_fp32(tmp_path):
    path, _ = _weights(tmp_path)
    img = np.random.default_rng(1).integers(0, 256, (32, 32), dtype=np.uint8)
    p32 = SegmentRunner(path, bf16=False).predict([img])[0]
    p16 = SegmentRunner(path, bf16=True).predict([img])[0]
    assert np.abs(p32 - p16).max() < 0.05
    assert isinstance(cpu_supports_bf16(), bool)


def test_input_scale_runs_reduced_and_returns_full_size(tmp_path):
    import cv2

    path, net = _weights(tmp_path)
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(path)
    ck["normalisation"]["input_scale"] = 0.5
    img = np.random.default_rng(2).integers(0, 256, (40, 64), dtype=np.uint8)
    (p,) = SegmentRunner(ck, bf16=False).predict([img])
    assert p.shape == (40, 64)
    net.eval()
    small = cv2.resize(img, (32, 20), interpolation=cv2.INTER_AREA)
    with torch.inference_mode():
        ref = torch.sigmoid(net(normalise(small))[-1])[0, 0].numpy()
    np.testing.assert_allclose(cv2.resize(p, (32, 20), interpolation=cv2.INTER_AREA), ref, atol=0.05)


def test_conv_bn_folding_keeps_the_outputs_and_removes_every_batchnorm():
    import copy

    from levee_inspect.models.infer import fuse_conv_bn

    torch.manual_seed(3)
    net = DNANet(**ARCH)
    # non-trivial running statistics and affine parameters, as after training
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.3, 0.3)
    net.eval()
    x = normalise(np.random.default_rng(4).integers(0, 256, (2, 24, 40), dtype=np.uint8))
    with torch.inference_mode():
        ref = net(x)
        fused = fuse_conv_bn(copy.deepcopy(net))
        out = fused(x)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    for a, b in zip(out, ref, strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
    with np.testing.assert_raises(ValueError):
        fuse_conv_bn(DNANet(**ARCH).train())


def test_flip_tta_is_the_mean_of_the_flipped_passes_flipped_back():
    import pytest

    from levee_inspect.models.infer import forward_probs

    torch.manual_seed(0)
    net = DNANet(**ARCH).eval()
    norm = dict(NORMALISATION)
    img = np.random.default_rng(2).integers(0, 256, (24, 40), dtype=np.uint8)
    one = forward_probs(net, [img], norm)[0]
    lr = forward_probs(net, [np.ascontiguousarray(img[:, ::-1])], norm)[0][:, ::-1]
    ud = forward_probs(net, [np.ascontiguousarray(img[::-1])], norm)[0][::-1]
    both = forward_probs(net, [np.ascontiguousarray(img[::-1, ::-1])], norm)[0][::-1, ::-1]
    np.testing.assert_allclose(forward_probs(net, [img], norm, flips=2)[0], (one + lr) / 2, atol=1e-5)
    np.testing.assert_allclose(forward_probs(net, [img], norm, flips=4)[0], (one + lr + ud + both) / 4, atol=1e-5)
    assert np.abs(one - lr).max() > 1e-4  # the flips do change the random network's answer
    with pytest.raises(ValueError, match="flips"):
        forward_probs(net, [img], norm, flips=3)
