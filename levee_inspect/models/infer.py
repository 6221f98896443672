"""Fast CPU inference for DNA-Net: load once per worker, predict batches of enhanced frames.

Public API
----------
SegmentRunner(weights, device="cpu", threads=None, bf16="auto", batch=4)
    weights: a checkpoint path (models.weights_io) or an already loaded checkpoint dict.
    threads: torch intra-op threads (None: leave torch's setting).
    bf16: True / False / "auto" (on when the CPU has native bf16 matmul: AVX-512 BF16 or AMX).
    predict(images: list of (H, W) uint8) -> list of (H, W) float32 probabilities of "cold region"
        (fused head). Same-size images are batched `batch` at a time; any size works.
    .arch, .normalisation, .metrics, .bf16 (the resolved flag)
forward_probs(model, images same-size uint8 list, norm, bf16=False) -> list of (H, W) float32
    the shared forward used by the runner and the training evaluation (handles norm["input_scale"])
fuse_conv_bn(model) -> the same DNA-Net with every eval-mode BatchNorm folded into the
    convolution before it (the runner's model; outputs equal to ~1e-7 in fp32)
cpu_supports_bf16() -> bool
default_weights_path() -> Path of the default levee_inspect/models/weights/dnanet_sim_v2_deep_wd.pt (the segment stage's)

Optimisations (measured in benchmarks/bench_dnanet.py): BatchNorm folded into the convolutions
(one op instead of two per conv-BN pair, and no BatchNorm under bf16 autocast), channels_last
memory format (oneDNN's preferred layout for convolutions), torch.inference_mode, bf16 autocast
on CPUs that execute bf16 natively, batches of same-size frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def fuse_conv_bn(model):
    """Fold each eval-mode BatchNorm of DNA-Net's residual blocks into the convolution before it
    (w' = w * gamma / sqrt(var + eps), b' = beta - mean * gamma / sqrt(var + eps)); in place,
    returns the model. Only for inference: the folded model has no BatchNorm left to train."""
    import torch.nn as nn
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    from levee_inspect.models.dnanet import ResCBAMBlock

    if model.training:
        raise ValueError("fuse_conv_bn needs a model in eval mode")
    for mod in model.modules():
        if isinstance(mod, ResCBAMBlock):
            mod.conv1, mod.bn1 = fuse_conv_bn_eval(mod.conv1, mod.bn1), nn.Identity()
            mod.conv2, mod.bn2 = fuse_conv_bn_eval(mod.conv2, mod.bn2), nn.Identity()
            sc = mod.shortcut
            if isinstance(sc, nn.Sequential) and len(sc) == 2 and isinstance(sc[1], nn.BatchNorm2d):
                mod.shortcut = fuse_conv_bn_eval(sc[0], sc[1])
    return model


def default_weights_path() -> Path:
    from levee_inspect.paths import WEIGHTS_DIR

    return WEIGHTS_DIR / "dnanet_sim_v2_deep_wd.pt"


def cpu_supports_bf16() -> bool:
    """True when oneDNN can run bf16 natively here (AVX-512 BF16 or AMX)."""
    import torch

    try:
        if hasattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported"):
            return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except Exception:  # noqa: BLE001 - private op; fall back to the CPU flags
        pass
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return " avx512_bf16" in flags or " amx_bf16" in flags


def forward_probs(model, images: list[np.ndarray], norm: dict, bf16: bool = False, flips: int = 1) -> list[np.ndarray]:
    """Fused-head probabilities for same-size (H, W) uint8 images -> list of (H, W) float32 in [0, 1].

    A checkpoint trained at norm["input_scale"] = s != 1 sees frames resized by s (INTER_AREA) and its
    probabilities are resized back to (H, W) bilinearly, so callers always get full-size maps.
    flips: 1 (one pass), 2 (the mean with the horizontally flipped pass) or 4 (and the vertical and
    both-axes flips): test-time augmentation with the flips the network was trained with.
    """
    import cv2
    import torch

    from levee_inspect.models.dnanet import normalise

    scale = float(norm.get("input_scale", 1.0))
    h, w = images[0].shape
    if scale != 1.0:
        size = (max(int(round(w * scale)), 1), max(int(round(h * scale)), 1))
        images = [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in images]
    if flips not in (1, 2, 4):
        raise ValueError(f"flips must be 1, 2 or 4, got {flips}")
    x = normalise(np.stack(images), norm).contiguous(memory_format=torch.channels_last)
    dims = [(), (3,), (2,), (2, 3)][:flips]
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bool(bf16)):
        acc = None
        for d in dims:
            xi = torch.flip(x, d).contiguous(memory_format=torch.channels_last) if d else x
            pi = torch.sigmoid(model(xi)[-1].float())
            pi = torch.flip(pi, d) if d else pi
            acc = pi if acc is None else acc + pi
        prob = (acc / len(dims))[:, 0].contiguous().numpy()
    out = []
    for p in prob:
        if scale != 1.0:
            p = cv2.resize(p, (w, h), interpolation=cv2.INTER_LINEAR)
        out.append(np.clip(p, 0.0, 1.0).astype(np.float32, copy=False))
    return out


class SegmentRunner:
    """DNA-Net loaded once; predict() maps enhanced uint8 frames to cold-region probabilities."""

    def __init__(self, weights, device: str = "cpu", threads: int | None = None, bf16="auto", batch: int = 4):
        import torch

        from levee_inspect.errors import ConfigError, InputError
        from levee_inspect.models.dnanet import build_from_arch
        from levee_inspect.models.weights_io import load_checkpoint

        if device != "cpu":
            raise ConfigError(f"device {device!r} not supported", hint="inference runs on the CPU")
        if threads is not None:
            torch.set_num_threads(int(threads))
        ckpt = weights if isinstance(weights, dict) else load_checkpoint(weights)
        self.arch = dict(ckpt["arch"])
        self.normalisation = dict(ckpt["normalisation"])
        self.metrics = dict(ckpt.get("metrics") or {})
        try:
            model = build_from_arch(self.arch)
            model.load_state_dict(ckpt["state_dict"])
        except (RuntimeError, ValueError, TypeError) as exc:
            where = weights if not isinstance(weights, dict) else None
            raise InputError(f"checkpoint does not fit DNA-Net: {str(exc).splitlines()[0][:200]}", path=where) from None
        self.model = fuse_conv_bn(model.eval()).to(memory_format=torch.channels_last)
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.bf16 = cpu_supports_bf16() if bf16 == "auto" else bool(bf16)
        self.batch = max(int(batch), 1)

    def predict(self, images: list[np.ndarray]) -> list[np.ndarray]:
        imgs = [np.asarray(im) for im in images]
        for im in imgs:
            if im.ndim != 2 or im.dtype != np.uint8:
                raise ValueError(f"expected (H, W) uint8 images, got {im.dtype} {im.shape}")
        out: list[np.ndarray | None] = [None] * len(imgs)
        by_size: dict[tuple[int, int], list[int]] = {}
        for k, im in enumerate(imgs):
            by_size.setdefault(im.shape, []).append(k)
        for idxs in by_size.values():
            for s in range(0, len(idxs), self.batch):
                chunk = idxs[s : s + self.batch]
                probs = forward_probs(self.model, [imgs[k] for k in chunk], self.normalisation, self.bf16)
                for k, p in zip(chunk, probs, strict=True):
                    out[k] = p
        return out  # type: ignore[return-value]
