"""SuperPoint-style keypoint detector and descriptor (DeTone et al., CVPR-W 2018), written for levee_inspect.

Public API
----------
SuperPointConfig(widths=(c1, c2, c3, c4, c5), desc_dim=256, nms_radius=4, border_px=4,
                 detection_threshold=0.005, max_keypoints=1024)
    PUBLISHED_WIDTHS = (64, 64, 128, 128, 256) is the published layout; LIGHT_WIDTHS a CPU variant.
SuperPoint(config)                       torch.nn.Module
    .forward(img)  img (B, 1, H, W) float in [0, 1], H and W multiples of 8
                   -> (semi (B, 65, H/8, W/8) logits, desc_coarse (B, D, H/8, W/8) L2-normalised)
    .detect(img)   -> list (per image) of dicts {keypoints (N, 2) float32 (x, y) px, scores (N,) float32,
                   descriptors (N, D) float32 L2-normalised}; H, W need not be multiples of 8 (padded).
heatmap_from_semi(semi) -> (B, H, W) keypoint probability (softmax over 65 channels, dustbin dropped,
                   8x8 cells unfolded to pixels)
simple_nms(heat, radius) -> heat with non-maxima zeroed (max-pool based; ties kept)
remove_borders(kpts_xy, scores, border_px, height, width) -> filtered (kpts_xy, scores)
sample_descriptors(desc_coarse, kpts_xy, cell=8) -> (N, D) bilinear, L2-normalised
load_superpoint(path, config=None) -> SuperPoint in eval mode; weights via torch.load(weights_only=True).
    The file is either a plain state dict with the published key names (conv1a.weight ... convDb.bias,
    e.g. the published checkpoint, which needs PUBLISHED_WIDTHS and desc_dim 256), or levee_inspect's
    format {"state_dict": ..., "config": {...}, "meta": {...}}.

Parameter names follow the published network (conv1a, conv1b, ..., conv4b, convPa, convPb, convDa, convDb)
so a published state dict loads with load_state_dict(strict=True). No batch norm, as published.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

PUBLISHED_WIDTHS = (64, 64, 128, 128, 256)
LIGHT_WIDTHS = (32, 32, 64, 64, 128)
CELL = 8


@dataclass
class SuperPointConfig:
    widths: tuple[int, int, int, int, int] = field(default=LIGHT_WIDTHS)
    desc_dim: int = 128
    nms_radius: int = 4
    border_px: int = 4
    detection_threshold: float = 0.005
    max_keypoints: int = 1024

    @classmethod
    def from_dict(cls, d: dict | None) -> SuperPointConfig:
        d = dict(d or {})
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown SuperPoint config keys: {sorted(unknown)}")
        if "widths" in d:
            d["widths"] = tuple(int(w) for w in d["widths"])
            if len(d["widths"]) != 5:
                raise ValueError("widths must have 5 values (c1, c2, c3, c4, c5)")
        return cls(**d)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["widths"] = list(self.widths)
        return out


def _conv(cin: int, cout: int, k: int = 3) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, kernel_size=k, stride=1, padding=k // 2)


class SuperPoint(nn.Module):
    """Shared VGG-style encoder (3 max-pools: /8), detector head (65 = 64 cell positions + dustbin),
    descriptor head (D channels at /8, L2-normalised)."""

    def __init__(self, config: SuperPointConfig | None = None):
        super().__init__()
        self.config = config or SuperPointConfig()
        c1, c2, c3, c4, c5 = self.config.widths
        self.relu = nn.ReLU(inplace=True)
        self.pool = nn.MaxPool2d(kernel_size=2, stride=2)
        self.conv1a, self.conv1b = _conv(1, c1), _conv(c1, c1)
        self.conv2a, self.conv2b = _conv(c1, c2), _conv(c2, c2)
        self.conv3a, self.conv3b = _conv(c2, c3), _conv(c3, c3)
        self.conv4a, self.conv4b = _conv(c3, c4), _conv(c4, c4)
        self.convPa, self.convPb = _conv(c4, c5), _conv(c5, CELL * CELL + 1, k=1)
        self.convDa, self.convDb = _conv(c4, c5), _conv(c5, self.config.desc_dim, k=1)

    def encode(self, img: torch.Tensor) -> torch.Tensor:
        x = self.relu(self.conv1a(img))
        x = self.pool(self.relu(self.conv1b(x)))
        x = self.relu(self.conv2a(x))
        x = self.pool(self.relu(self.conv2b(x)))
        x = self.relu(self.conv3a(x))
        x = self.pool(self.relu(self.conv3b(x)))
        x = self.relu(self.conv4a(x))
        return self.relu(self.conv4b(x))

    def forward(self, img: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """img (B, 1, H, W) float [0, 1] -> (semi (B, 65, H/8, W/8), desc (B, D, H/8, W/8) unit norm)."""
        if not self.training:
            img = img.contiguous(memory_format=torch.channels_last)  # see load_superpoint
        feat = self.encode(img)
        semi = self.convPb(self.relu(self.convPa(feat)))
        desc = self.convDb(self.relu(self.convDa(feat)))
        desc = F.normalize(desc.float(), p=2, dim=1)
        return semi.float(), desc

    @torch.no_grad()
    def detect(self, img: torch.Tensor) -> list[dict]:
        """img (B, 1, H, W) float [0, 1], any H, W -> per image {keypoints (N, 2) (x, y) px float32,
        scores (N,), descriptors (N, D)}, at most max_keypoints, strongest first."""
        cfg = self.config
        _, _, h, w = img.shape
        pad_h, pad_w = (-h) % CELL, (-w) % CELL
        if pad_h or pad_w:
            # replicate rather than zero padding so the padded edge makes no artificial corner
            img = F.pad(img, (0, pad_w, 0, pad_h), mode="replicate")
        semi, desc = self.forward(img)
        heat = heatmap_from_semi(semi)[:, :h, :w]
        heat = simple_nms(heat, cfg.nms_radius)
        out = []
        for b in range(heat.shape[0]):
            hb = heat[b]
            ys, xs = torch.nonzero(hb > cfg.detection_threshold, as_tuple=True)
            scores = hb[ys, xs]
            kpts = torch.stack([xs, ys], dim=1).float()
            kpts, scores = remove_borders(kpts, scores, cfg.border_px, h, w)
            if cfg.max_keypoints and scores.numel() > cfg.max_keypoints:
                scores, idx = torch.topk(scores, cfg.max_keypoints)
                kpts = kpts[idx]
            else:
                scores, idx = torch.sort(scores, descending=True)
                kpts = kpts[idx]
            d = sample_descriptors(desc[b : b + 1], kpts)
            out.append(
                {
                    "keypoints": kpts.cpu().numpy().astype("float32"),
                    "scores": scores.cpu().numpy().astype("float32"),
                    "descriptors": d.cpu().numpy().astype("float32"),
                }
            )
        return out


def heatmap_from_semi(semi: torch.Tensor) -> torch.Tensor:
    """(B, 65, Hc, Wc) logits -> (B, 8*Hc, 8*Wc) probabilities: channel k < 64 of a cell is pixel
    (k // 8, k % 8) inside it; channel 64 is the 'no keypoint' dustbin and is dropped after the softmax."""
    prob = torch.softmax(semi.float(), dim=1)[:, :-1]
    return F.pixel_shuffle(prob, CELL).squeeze(1)


def simple_nms(heat: torch.Tensor, radius: int) -> torch.Tensor:
    """Zero every pixel that is not the maximum of its (2r+1)^2 window. heat (B, H, W) or (H, W)."""
    if radius <= 0:
        return heat
    squeeze = heat.dim() == 2
    x = heat[None] if squeeze else heat
    if x.device.type == "cpu" and not x.requires_grad and x.dtype == torch.float32:
        # the same window maximum by OpenCV's grey dilation (van Herk / Gil-Werman), ~80x
        # faster than a 9x9 max_pool2d on a full-resolution map; borders behave alike (-inf pad)
        import cv2

        k = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * radius + 1, 2 * radius + 1))
        xn = x.detach().contiguous().numpy()
        mx = torch.from_numpy(np.stack([cv2.dilate(b, k, borderType=cv2.BORDER_CONSTANT,
                                                   borderValue=-np.inf) for b in xn]))
    else:
        mx = F.max_pool2d(x[:, None], kernel_size=2 * radius + 1, stride=1, padding=radius)[:, 0]
    out = torch.where(x == mx, x, torch.zeros_like(x))
    return out[0] if squeeze else out


def remove_borders(
    kpts_xy: torch.Tensor, scores: torch.Tensor, border_px: int, height: int, width: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Drop keypoints closer than border_px to the image edge (their descriptors see padding)."""
    x, y = kpts_xy[:, 0], kpts_xy[:, 1]
    keep = (x >= border_px) & (x < width - border_px) & (y >= border_px) & (y < height - border_px)
    return kpts_xy[keep], scores[keep]


def sample_descriptors(desc_coarse: torch.Tensor, kpts_xy: torch.Tensor, cell: int = CELL) -> torch.Tensor:
    """Bilinear descriptors at pixel positions. desc_coarse (1, D, Hc, Wc); kpts_xy (N, 2) (x, y) in
    full-resolution pixels -> (N, D) float32, L2-normalised. Coarse cell i covers pixels [8i, 8i+8), so
    its centre is at 8i + 3.5."""
    d = desc_coarse.shape[1]
    if kpts_xy.numel() == 0:
        return torch.zeros((0, d), dtype=torch.float32)
    hc, wc = desc_coarse.shape[2], desc_coarse.shape[3]
    gx = (kpts_xy[:, 0] - (cell / 2 - 0.5)) / cell
    gy = (kpts_xy[:, 1] - (cell / 2 - 0.5)) / cell
    # normalise to [-1, 1] with align_corners=True: -1 = centre of the first cell, 1 = centre of the last
    grid = torch.stack([2 * gx / max(wc - 1, 1) - 1, 2 * gy / max(hc - 1, 1) - 1], dim=1)
    grid = grid.view(1, 1, -1, 2).to(desc_coarse.dtype)
    s = F.grid_sample(desc_coarse, grid, mode="bilinear", padding_mode="border", align_corners=True)
    s = s.view(d, -1).t().float()
    return F.normalize(s, p=2, dim=1)


def load_superpoint(path: str | Path, config: SuperPointConfig | dict | None = None) -> SuperPoint:
    """Load weights from a local file (never the network) with torch.load(weights_only=True).

    A levee_inspect file carries its own config (config= overrides only the inference settings);
    a plain published state dict needs config (defaults to PUBLISHED_WIDTHS, desc_dim 256)."""
    obj = torch.load(Path(path), map_location="cpu", weights_only=True)
    if isinstance(config, dict):
        config = SuperPointConfig.from_dict(config)
    if isinstance(obj, dict) and "state_dict" in obj:
        cfg = SuperPointConfig.from_dict(obj.get("config"))
        if config is not None:
            cfg.nms_radius, cfg.border_px = config.nms_radius, config.border_px
            cfg.detection_threshold, cfg.max_keypoints = config.detection_threshold, config.max_keypoints
        state = obj["state_dict"]
    else:
        cfg = config or SuperPointConfig(widths=PUBLISHED_WIDTHS, desc_dim=256)
        state = obj
    net = SuperPoint(cfg)
    net.load_state_dict(state, strict=True)
    net.eval()
    # channels_last: oneDNN's preferred layout, ~2x faster convolutions on this CPU, same fp32 math
    return net.to(memory_format=torch.channels_last)
