"""Leakage trickles beside DNA-Net's output (issue 14, docs/dnanet.md): for the first N held-out frames
holding a leakage target of >= 3 C contrast, a crop of the enhanced frame with the truth outline (red) and
the prediction above 0.5 (green) for each weights file, and the highest probability on the trickle.

  python benchmarks/fig_dnanet_trickles.py --data TEST --weights W1 [W2 ...] --out docs/img/dnanet_trickles.png
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import cv2
import numpy as np


def main(argv=None) -> int:
    from levee_inspect.models.infer import SegmentRunner
    from levee_inspect.training.seg_data import SegDataset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--weights", nargs="+", required=True)
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    ds = SegDataset(a.data, None, role="test")
    ids = [str(i) for i in ds.ids]
    rows = [r for r in csv.DictReader(open(a.data / "objects.csv"))
            if r["class"] == "leakage" and r["label"] == "target" and float(r["contrast_c"]) >= 3 and r["id"] in ids]
    runners = [SegmentRunner(w, threads=2) for w in a.weights]
    tiles = []
    for row in rows[: a.n]:
        i = ids.index(row["id"])
        img, mask = ds.load(i)
        n, lab, st, _ = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8))
        k = min(range(1, n), key=lambda j: abs(st[j, 4] - int(row["px"])))
        comp = lab == k
        x, y, w, h = st[k, :4]
        cy, cx = y + h // 2, x + w // 2
        y0 = int(np.clip(cy - 64, 0, img.shape[0] - 128))
        x0 = int(np.clip(cx - 96, 0, img.shape[1] - 192))
        sl = (slice(y0, y0 + 128), slice(x0, x0 + 192))
        base = cv2.cvtColor(img[sl], cv2.COLOR_GRAY2BGR)
        cells = [base]
        for wpath, r in zip(a.weights, runners, strict=True):
            p = r.predict([img])[0]
            g = base.copy()
            c1, _ = cv2.findContours(comp[sl].astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(g, c1, -1, (0, 0, 255), 1)
            c2, _ = cv2.findContours((p[sl] > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(g, c2, -1, (0, 255, 0), 1)
            g = cv2.resize(g, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
            cv2.putText(g, f"{Path(wpath).stem}: max p {p[comp].max():.2f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (255, 255, 255), 1, cv2.LINE_AA)
            cells.append(g)
            print(row["id"], row["object"], row["px"], row["contrast_c"], Path(wpath).name, f"max p {p[comp].max():.3f}")
        b = cv2.resize(base, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
        cv2.putText(b, f"{row['id']} {row['object']} {row['contrast_c']} C", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)
        cells[0] = b
        tiles.append(np.concatenate(cells, 1))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.out), np.concatenate(tiles, 0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
