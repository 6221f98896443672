"""DNA-Net (Li et al., "Dense Nested Attention Network for Infrared Small Target Detection", IEEE TIP 32, 2023)
as used by the paper (Su et al. 2024, section 3.4, eqs. 5-6) to segment cold regions in thermal frames.

Public API
----------
DNANet(in_channels=1, num_classes=1, nb_filter=(16, 32, 64, 128, 256), num_blocks=(2, 2, 2, 2),
       deep_supervision=True, fine_factor=0, fine_width=8)
    forward(x (N, C, H, W) float32, normalised) -> list of (N, 1, H, W) logits (deep supervision:
    one per top node L^{0,1} .. L^{0,L-2} then the fused head, fused LAST) or a one-element list.
    Any H, W: the input is reflect-padded to a multiple of the stride 2^(levels-1) and cropped back.
    fine_factor f > 0 (ours, not published; issue 14): x is given at f times the resolution the nested U
    works at. The U sees x averaged over f x f cells (= the frame resized by INTER_AREA to 1/f of x), and a
    fine head at x's resolution corrects the fused logits there (see FINE HEAD below); every output is at
    x's resolution (the U's ones bilinearly upsampled), the refined one LAST.
BACKBONES = {"resnet10": (1,1,1,1), "resnet18": (2,2,2,2), "resnet34": (3,4,6,3)}
ChannelAttention, SpatialAttention, ResCBAMBlock   (CSAM, eq. 6, inside residual blocks)
normalise(images uint8 (N, H, W)) -> (N, 1, H, W) float32 tensor; NORMALISATION dict (stored in checkpoints)

Layout (the published one, generalised to len(nb_filter) levels):
  backbone  L^{0,0} = F(x); L^{i,0} = F_i(maxpool(L^{i-1,0})), F_i = num_blocks[i-1] residual CSAM blocks.
  DNIM      L^{i,j} (j > 0) = F([L^{i,0..j-1}, up(L^{i+1,j-1}), maxpool(L^{i-1,j})])   (eq. 5; the
            max-pooled shallower term exists for i > 0). F is one residual block with CSAM.
  CSAM      Mc = sigmoid(MLP(maxpool(L)) + MLP(avgpool(L))); Ms = sigmoid(conv7x7([max_c, mean_c](Mc*L)));
            L'' = Ms * Mc * L (eq. 6), applied inside every residual block before the identity add.
  FPF       the last node of every level, L^{i, L-1-i}, 1x1-projected to nb_filter[0] channels and
            upsampled to full size, concatenated with L^{0, L-1} and fused by one residual block.
  heads     1x1 conv logits on L^{0,1}, ..., L^{0,L-2} and on the fused map (deep supervision).
FINE HEAD (fine_factor f > 0): s = ReLU(conv3x3(x)) (fine_width channels at x's resolution), u = the fused
            map (nb_filter[0] channels) and z = the fused head's logit, both bilinearly upsampled by f
            (align_corners False: pixel centres, as the INTER_AREA step down); the refined logit is
            z + conv1x1(R([s, u, z])), R one residual CSAM block; the 1x1 starts at zero, so an untrained
            head returns the U's logit. Why: at input scale 0.25 a 4-px band around every boundary is
            decided on 1/16 of the pixels (5.6 % of the union on the validation frames of simulator v2).
Differences from the published code, on purpose: down-sampling in the interactive skips is 2x2 max-pool
(as eq. 5 of both papers says) instead of bilinear 0.5x resampling; the channel MLP hidden width is
max(C // 16, 1) so very narrow variants work; input is 1-channel (thermal), not ImageNet-normalised RGB.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

BACKBONES: dict[str, tuple[int, ...]] = {
    "resnet10": (1, 1, 1, 1),
    "resnet18": (2, 2, 2, 2),
    "resnet34": (3, 4, 6, 3),
}

# Input normalisation: 8-bit enhanced thermal image (cold bright) x -> (x / 255 - mean) / std.
# Fixed constants (not per-image statistics) so the network sees absolute contrast of the stretched
# frame; mean/std are the grey-level ImageNet values the published code used per channel, averaged.
# input_scale: frames are resized by it before the network (see models.infer.forward_probs).
NORMALISATION: dict[str, float] = {"scale": 1.0 / 255.0, "mean": 0.45, "std": 0.225, "input_scale": 1.0}


def normalise(images: np.ndarray | torch.Tensor, norm: dict | None = None) -> torch.Tensor:
    """(N, H, W) or (H, W) uint8 -> (N, 1, H, W) float32 tensor normalised by NORMALISATION (or norm)."""
    norm = NORMALISATION if norm is None else norm
    t = images if isinstance(images, torch.Tensor) else torch.from_numpy(np.array(images, dtype=np.uint8, copy=True))
    if t.ndim == 2:
        t = t[None]
    if t.ndim == 3:
        t = t[:, None]
    t = t.float() * float(norm["scale"])
    return (t - float(norm["mean"])) / float(norm["std"])


class ChannelAttention(nn.Module):
    """Mc(L) = sigmoid(MLP(maxpool(L)) + MLP(avgpool(L))): (N, C, H, W) -> (N, C, 1, 1) in (0, 1)."""

    def __init__(self, channels: int, ratio: int = 16):
        super().__init__()
        hidden = max(channels // ratio, 1)
        # The MLP is shared between the two pooled descriptors (1x1 convs == per-channel dense layers).
        self.fc1 = nn.Conv2d(channels, hidden, 1, bias=False)
        self.fc2 = nn.Conv2d(hidden, channels, 1, bias=False)

    def mlp(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.relu(self.fc1(x)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.mlp(F.adaptive_max_pool2d(x, 1)) + self.mlp(F.adaptive_avg_pool2d(x, 1)))


class SpatialAttention(nn.Module):
    """Ms(L) = sigmoid(conv7x7([max over C, mean over C])): (N, C, H, W) -> (N, 1, H, W) in (0, 1)."""

    def __init__(self, kernel_size: int = 7):
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel_size, padding=kernel_size // 2, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pooled = torch.cat([x.amax(dim=1, keepdim=True), x.mean(dim=1, keepdim=True)], dim=1)
        return torch.sigmoid(self.conv(pooled))


class ResCBAMBlock(nn.Module):
    """Residual block (two 3x3 conv-BN, ReLU) with CSAM on the residual branch: (N, Cin, H, W) -> (N, Cout, H, W)."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.ca = ChannelAttention(out_channels)
        self.sa = SpatialAttention()
        if in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, bias=False), nn.BatchNorm2d(out_channels)
            )
        else:
            self.shortcut = nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = self.shortcut(x)
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        out = self.ca(out) * out  # Mc * L
        out = self.sa(out) * out  # Ms(Mc * L) * (Mc * L)  = L''
        return F.relu(out + identity)


def _stage(in_channels: int, out_channels: int, n_blocks: int) -> nn.Sequential:
    layers = [ResCBAMBlock(in_channels, out_channels)]
    layers += [ResCBAMBlock(out_channels, out_channels) for _ in range(n_blocks - 1)]
    return nn.Sequential(*layers)


class DNANet(nn.Module):
    """DNA-Net with a `levels = len(nb_filter)`-level dense nested U (published: 5 levels, stride 16)."""

    def __init__(
        self,
        in_channels: int = 1,
        num_classes: int = 1,
        nb_filter: tuple[int, ...] | list[int] = (16, 32, 64, 128, 256),
        num_blocks: tuple[int, ...] | list[int] | str = (2, 2, 2, 2),
        deep_supervision: bool = True,
        fine_factor: int = 0,
        fine_width: int = 8,
    ):
        super().__init__()
        if int(fine_factor) < 0 or int(fine_width) < 1:
            raise ValueError("fine_factor must be >= 0 and fine_width >= 1")
        if isinstance(num_blocks, str):
            if num_blocks not in BACKBONES:
                raise ValueError(f"unknown backbone {num_blocks!r}; use one of {sorted(BACKBONES)}")
            num_blocks = BACKBONES[num_blocks]
        nb_filter = [int(c) for c in nb_filter]
        num_blocks = [int(b) for b in num_blocks]
        levels = len(nb_filter)
        if levels < 2:
            raise ValueError("nb_filter needs at least 2 levels")
        if len(num_blocks) != levels - 1:
            raise ValueError(f"num_blocks needs {levels - 1} entries for {levels} levels, got {len(num_blocks)}")
        if min(num_blocks) < 1 or min(nb_filter) < 1:
            raise ValueError("nb_filter and num_blocks must be positive")
        self.levels = levels
        self.stride = 2 ** (levels - 1)
        self.deep_supervision = bool(deep_supervision)
        self.nodes = nn.ModuleDict()
        self.nodes["0_0"] = _stage(in_channels, nb_filter[0], 1)
        for i in range(1, levels):
            self.nodes[f"{i}_0"] = _stage(nb_filter[i - 1], nb_filter[i], num_blocks[i - 1])
        for j in range(1, levels):
            for i in range(0, levels - j):
                cin = j * nb_filter[i] + nb_filter[i + 1] + (nb_filter[i - 1] if i > 0 else 0)
                self.nodes[f"{i}_{j}"] = ResCBAMBlock(cin, nb_filter[i])
        # Feature pyramid fusion: last node of every deeper level projected to nb_filter[0].
        self.fpf_proj = nn.ModuleDict(
            {str(i): nn.Conv2d(nb_filter[i], nb_filter[0], 1) for i in range(1, levels)}
        )
        self.fpf_fuse = ResCBAMBlock(nb_filter[0] * levels, nb_filter[0])
        n_heads = (levels - 1) if self.deep_supervision else 1  # top nodes 0_1..0_{L-2} + fused
        self.heads = nn.ModuleList([nn.Conv2d(nb_filter[0], num_classes, 1) for _ in range(n_heads)])
        self.fine_factor = int(fine_factor)
        if self.fine_factor:
            self.fine_stem = nn.Conv2d(in_channels, fine_width, 3, padding=1)
            self.fine_block = ResCBAMBlock(fine_width + nb_filter[0] + num_classes, fine_width)
            self.fine_head = nn.Conv2d(fine_width, num_classes, 1)
            nn.init.zeros_(self.fine_head.weight)
            nn.init.zeros_(self.fine_head.bias)

    @staticmethod
    def _up(x: torch.Tensor, size: torch.Size) -> torch.Tensor:
        return F.interpolate(x, size=size, mode="bilinear", align_corners=True)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        if not self.fine_factor:
            return self._forward_u(x)[0]
        f = self.fine_factor
        h, w = x.shape[-2:]
        pad_h, pad_w = (-h) % f, (-w) % f
        xp = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate") if (pad_h or pad_w) else x
        outs, fused = self._forward_u(F.avg_pool2d(xp, f))
        size = xp.shape[-2:]

        def up(t: torch.Tensor) -> torch.Tensor:
            return F.interpolate(t, size=size, mode="bilinear", align_corners=False)

        ups = [up(o) for o in outs]
        z = ups[-1]
        fine = self.fine_block(torch.cat([F.relu(self.fine_stem(xp)), up(fused), z], dim=1))
        ups.append(z + self.fine_head(fine))
        return [o[..., :h, :w] for o in ups]

    def _forward_u(self, x: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The nested U: (its logits as forward returns them without a fine head, the fused map)."""
        h, w = x.shape[-2:]
        pad_h = (-h) % self.stride
        pad_w = (-w) % self.stride
        if pad_h or pad_w:
            # Reflect keeps the border statistics (replicate for inputs too small to reflect).
            mode = "reflect" if (pad_h < h and pad_w < w) else "replicate"
            x = F.pad(x, (0, pad_w, 0, pad_h), mode=mode)
        L = self.levels
        feat: dict[tuple[int, int], torch.Tensor] = {(0, 0): self.nodes["0_0"](x)}
        for i in range(1, L):
            feat[(i, 0)] = self.nodes[f"{i}_0"](F.max_pool2d(feat[(i - 1, 0)], 2))
        for j in range(1, L):
            for i in range(0, L - j):
                parts = [feat[(i, k)] for k in range(j)]
                parts.append(self._up(feat[(i + 1, j - 1)], feat[(i, 0)].shape[-2:]))
                if i > 0:
                    parts.append(F.max_pool2d(feat[(i - 1, j)], 2))
                feat[(i, j)] = self.nodes[f"{i}_{j}"](torch.cat(parts, dim=1))
        full = feat[(0, 0)].shape[-2:]
        pyramid = [self._up(self.fpf_proj[str(i)](feat[(i, L - 1 - i)]), full) for i in range(L - 1, 0, -1)]
        fused = self.fpf_fuse(torch.cat(pyramid + [feat[(0, L - 1)]], dim=1))
        if self.deep_supervision:
            tops = [feat[(0, j)] for j in range(1, L - 1)] + [fused]
            outs = [head(t) for head, t in zip(self.heads, tops, strict=True)]
        else:
            outs = [self.heads[0](fused)]
        return [o[..., :h, :w] for o in outs], fused[..., :h, :w]


def build_from_arch(arch: dict) -> DNANet:
    """DNANet from the "arch" dict of a checkpoint (all constructor arguments)."""
    allowed = {"in_channels", "num_classes", "nb_filter", "num_blocks", "deep_supervision", "fine_factor", "fine_width"}
    unknown = set(arch) - allowed
    if unknown:
        raise ValueError(f"unknown DNANet arguments {sorted(unknown)}")
    return DNANet(**arch)
