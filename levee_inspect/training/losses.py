"""Segmentation losses for DNA-Net training.

Public API
----------
soft_iou_loss(logits, target, smooth=1.0) -> scalar tensor
    1 - (sum(p*t) + smooth) / (sum(p) + sum(t) - sum(p*t) + smooth), p = sigmoid(logits), sums over the
    whole batch (DNA-Net's SoftIoULoss). logits, target: (N, 1, H, W); target in {0, 1}.
deep_supervision_loss(outputs, target, smooth=1.0) -> scalar tensor
    Mean of soft_iou_loss over the list of deep-supervision outputs (DNA-Net averages them).
"""

from __future__ import annotations

import torch


def soft_iou_loss(logits: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    # float32 even under bf16 autocast: the sums run over ~1e6 pixels.
    p = torch.sigmoid(logits.float())
    t = target.float()
    inter = (p * t).sum()
    return 1.0 - (inter + smooth) / (p.sum() + t.sum() - inter + smooth)


def deep_supervision_loss(outputs: list[torch.Tensor], target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    if not outputs:
        raise ValueError("no outputs")
    return sum(soft_iou_loss(o, target, smooth) for o in outputs) / len(outputs)
