"""Segmentation losses for DNA-Net training.

Public API
----------
soft_iou_loss(logits, target, smooth=1.0, valid=None) -> scalar tensor
    1 - (sum(p*t) + smooth) / (sum(p) + sum(t) - sum(p*t) + smooth), p = sigmoid(logits), sums over the
    whole batch (DNA-Net's SoftIoULoss). logits, target: (N, 1, H, W); target in {0, 1}.
    valid: optional (N, 1, H, W) {0, 1}; pixels where it is 0 (ignore masks, padding) are left out of
    every sum, so nothing predicted or missed there changes the loss or its gradient.
deep_supervision_loss(outputs, target, smooth=1.0, valid=None, object_weights=None, object_lambda=0.0)
    Mean of soft_iou_loss over the list of deep-supervision outputs (DNA-Net averages them), plus
    object_lambda x object_recall_loss when object_weights is given.
object_weights(masks) -> (N, H, W) float32 numpy
    1 / area on each 8-connected target object of each (H, W) mask, 0 elsewhere: every object sums to 1.
object_recall_loss(logits, weights, valid=None) -> scalar tensor
    1 - the mean soft recall of the batch's objects (sum(p * w) / sum(w) with object_weights): a 200 px
    trickle counts as much as a 30,000 px seep, where in the soft IoU it is 0.7 % of the target pixels and
    the network can leave it out at almost no cost.
"""

from __future__ import annotations

import numpy as np
import torch


def soft_iou_loss(logits: torch.Tensor, target: torch.Tensor, smooth: float = 1.0,
                  valid: torch.Tensor | None = None) -> torch.Tensor:
    # float32 even under bf16 autocast: the sums run over ~1e6 pixels.
    p = torch.sigmoid(logits.float())
    t = target.float()
    if valid is not None:
        v = valid.float()
        p, t = p * v, t * v
    inter = (p * t).sum()
    return 1.0 - (inter + smooth) / (p.sum() + t.sum() - inter + smooth)


def object_weights(masks) -> np.ndarray:
    import cv2

    masks = np.asarray(masks)
    out = np.zeros(masks.shape, np.float32)
    for i, m in enumerate(masks):
        n, lab, st, _ = cv2.connectedComponentsWithStats((m > 0).astype(np.uint8), connectivity=8)
        if n > 1:
            inv = np.zeros(n, np.float32)
            inv[1:] = 1.0 / st[1:, cv2.CC_STAT_AREA]
            out[i] = inv[lab]
    return out


def object_recall_loss(logits: torch.Tensor, weights: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
    p = torch.sigmoid(logits.float())
    w = weights.float() if valid is None else weights.float() * valid.float()
    total = w.sum()
    if float(total) <= 0.0:
        return logits.sum() * 0.0  # no object in the batch: no term, but a graph for backward
    return 1.0 - (p * w).sum() / total


def deep_supervision_loss(outputs: list[torch.Tensor], target: torch.Tensor, smooth: float = 1.0,
                          valid: torch.Tensor | None = None, object_weights: torch.Tensor | None = None,
                          object_lambda: float = 0.0) -> torch.Tensor:
    if not outputs:
        raise ValueError("no outputs")
    loss = sum(soft_iou_loss(o, target, smooth, valid) for o in outputs) / len(outputs)
    if object_weights is not None and object_lambda > 0:
        loss = loss + object_lambda * sum(object_recall_loss(o, object_weights, valid) for o in outputs) / len(outputs)
    return loss
