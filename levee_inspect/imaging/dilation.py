"""Conditional dilation of detected regions (paper 3.4).

"If either W_i or H_i [of the region's bounding rectangle] was less than 10 pixels, we chose
to perform a dilation operation of 5 pixels on the mask shape": small regions grow so that
an alignment error of up to about 20 cm (at the paper's 2.68 cm GSD) does not make the
LiDAR/RGB sample miss them. Regions are kept separate (each its own mask), as the paper's
Mask_dilate = (mask_1, ..., mask_i).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class RegionMask:
    """One region: its bounding box in the frame and a bool mask crop of that box."""

    label: int
    x: int
    y: int
    w: int
    h: int
    mask: np.ndarray  # (h, w) bool
    dilated: bool = False

    @property
    def area_px(self) -> int:
        return int(self.mask.sum())

    def full(self, shape: tuple[int, int]) -> np.ndarray:
        out = np.zeros(shape, dtype=bool)
        out[self.y:self.y + self.h, self.x:self.x + self.w] = self.mask
        return out


def sizes_in_px(gsd_m: float, min_size_px: float, dilate_px: float, units: str,
                min_size_m: float, dilate_m: float) -> tuple[int, int]:
    """Thresholds in pixels: as given ("px"), or from metres through the GSD ("m") so that
    other altitudes keep the paper's ground tolerance."""
    if units == "px":
        return int(round(min_size_px)), int(round(dilate_px))
    if gsd_m <= 0:
        raise ValueError("gsd_m must be positive to express dilation in metres")
    return max(1, int(round(min_size_m / gsd_m))), max(0, int(round(dilate_m / gsd_m)))


def regions_from_labels(labels: np.ndarray) -> list[RegionMask]:
    """(H, W) int label image (0 = background) -> RegionMask per label, in label order."""
    out = []
    n = int(labels.max()) if labels.size else 0
    if n == 0:
        return out
    objs = _bboxes(labels, n)
    for lab, (y0, y1, x0, x1) in objs.items():
        crop = labels[y0:y1, x0:x1] == lab
        out.append(RegionMask(lab, x0, y0, x1 - x0, y1 - y0, crop))
    return out


def _bboxes(labels: np.ndarray, n: int) -> dict[int, tuple[int, int, int, int]]:
    from scipy import ndimage

    out = {}
    for i, sl in enumerate(ndimage.find_objects(labels, max_label=n), start=1):
        if sl is not None:
            out[i] = (sl[0].start, sl[0].stop, sl[1].start, sl[1].stop)
    return out


def conditional_dilate(regions: list[RegionMask], shape: tuple[int, int], min_size_px: int = 10,
                       dilate_px: int = 5) -> list[RegionMask]:
    """Dilate (disk of radius dilate_px) every region whose bbox width or height is under
    min_size_px; others are returned unchanged. Crops stay inside the frame."""
    H, W = shape
    out = []
    if dilate_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * dilate_px + 1, 2 * dilate_px + 1))
    for r in regions:
        if dilate_px <= 0 or (r.w >= min_size_px and r.h >= min_size_px):
            out.append(r)
            continue
        x0, y0 = max(0, r.x - dilate_px), max(0, r.y - dilate_px)
        x1, y1 = min(W, r.x + r.w + dilate_px), min(H, r.y + r.h + dilate_px)
        canvas = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
        canvas[r.y - y0:r.y - y0 + r.h, r.x - x0:r.x - x0 + r.w] = r.mask
        grown = cv2.dilate(canvas, k) > 0
        out.append(RegionMask(r.label, x0, y0, x1 - x0, y1 - y0, grown, dilated=True))
    return out


def pack(regions: list[RegionMask]) -> dict[str, np.ndarray]:
    """Regions -> arrays for np.savez (boxes (N, 5) int32, masks concatenated flat)."""
    boxes = np.array([[r.label, r.x, r.y, r.w, r.h] for r in regions], dtype=np.int32).reshape(-1, 5)
    flags = np.array([r.dilated for r in regions], dtype=bool)
    flat = np.concatenate([r.mask.ravel() for r in regions]) if regions else np.zeros(0, dtype=bool)
    return {"boxes": boxes, "dilated": flags, "masks": flat}


def unpack(d) -> list[RegionMask]:
    out, off = [], 0
    flat = d["masks"]
    for (lab, x, y, w, h), dil in zip(d["boxes"], d["dilated"], strict=True):
        m = flat[off:off + w * h].reshape(h, w).astype(bool)
        off += w * h
        out.append(RegionMask(int(lab), int(x), int(y), int(w), int(h), m, bool(dil)))
    return out
