"""Eight-connected clustering of a segmentation mask into regions (paper 3.4, last step).

Public API
----------
Region(label, area_px, bbox, centroid)   bbox = (x, y, w, h) px, centroid = (x, y) px (column, row)
label_regions(mask) -> (regions: list[Region], labels: (H, W) int32)
    mask (H, W) bool (or 0/non-0); labels 0 = background, 1..N = region ids matching Region.label.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Region:
    label: int
    area_px: int
    bbox: tuple[int, int, int, int]  # x, y, w, h in pixels
    centroid: tuple[float, float]  # x (column), y (row) in pixels


def label_regions(mask: np.ndarray) -> tuple[list[Region], np.ndarray]:
    """Eight-connected components of (H, W) bool mask -> (regions sorted by label, (H, W) int32 labels)."""
    import cv2

    arr = np.asarray(mask)
    if arr.ndim != 2:
        raise ValueError(f"expected a (H, W) mask, got shape {arr.shape}")
    binary = (arr != 0).astype(np.uint8)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(binary, connectivity=8, ltype=cv2.CV_32S)
    regions = []
    for lab in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[lab])
        regions.append(
            Region(
                label=lab,
                area_px=area,
                bbox=(x, y, w, h),
                centroid=(float(centroids[lab, 0]), float(centroids[lab, 1])),
            )
        )
    return regions, labels.astype(np.int32, copy=False)
