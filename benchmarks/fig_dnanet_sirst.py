"""DNA-Net's predictions beside the masks on NUAA-SIRST test images (issue 14, docs/dnanet.md): the first N
images of the split in its own order, then the K with the lowest per-image IoU, each with the truth outline
(red), the prediction above 0.5 (green) and its IoU. Nothing is picked by hand.

  python benchmarks/fig_dnanet_sirst.py --weights runs/nuaa_ctx/best.pt \
      --data ../shared/datasets/nuaa_sirst_v1 --split idx_427/test.txt --out docs/img/dnanet_nuaa_test.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

TILE = 200  # px per tile (images are letterboxed into it)


def _tile(img: np.ndarray, mask: np.ndarray, pred: np.ndarray, title: str) -> np.ndarray:
    g = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    c1, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c2, _ = cv2.findContours(pred.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    f = TILE / max(g.shape[:2])
    g = cv2.resize(g, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
    scale = lambda cs: [np.round(c * f).astype(np.int32) for c in cs]  # noqa: E731
    cv2.drawContours(g, scale(c1), -1, (0, 0, 255), 1)
    cv2.drawContours(g, scale(c2), -1, (0, 255, 0), 1)
    out = np.zeros((TILE + 16, TILE, 3), np.uint8)
    out[16:16 + g.shape[0], : g.shape[1]] = g
    cv2.putText(out, title, (2, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main(argv=None) -> int:
    from levee_inspect.models.infer import SegmentRunner
    from levee_inspect.training.seg_data import SegDataset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="idx_427/test.txt")
    ap.add_argument("--first", type=int, default=8, help="images shown in split order")
    ap.add_argument("--worst", type=int, default=4, help="then the images with the lowest IoU")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    ds = SegDataset(a.data, a.split, role="test")
    runner = SegmentRunner(a.weights, threads=2)
    rows = []
    for i in range(len(ds)):
        img, mask = ds.load(i)
        pred = runner.predict([img])[0] > 0.5
        m = mask > 0
        union = int((m | pred).sum())
        iou = int((m & pred).sum()) / union if union else 1.0
        rows.append((i, iou, img, m, pred))
    shown = rows[: a.first] + sorted(rows[a.first:], key=lambda r: r[1])[: a.worst]
    tiles = [_tile(img, m, pred, f"{ds.ids[i]}  IoU {iou:.2f}" + ("  (worst)" if k >= a.first else ""))
             for k, (i, iou, img, m, pred) in enumerate(shown)]
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.concatenate([np.concatenate(tiles[r:r + 4], 1) for r in range(0, len(tiles), 4)], 0)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.out), grid)
    ious = [r[1] for r in rows]
    print(f"{len(rows)} images; per-image IoU median {np.median(ious):.3f}, below 0.5: {sum(x < 0.5 for x in ious)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
