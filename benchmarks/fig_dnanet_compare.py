"""Two DNA-Net weights side by side on the held-out frames where the first misses most target pixels (issue 14).

    .venv/bin/python benchmarks/fig_dnanet_compare.py --a A.pt --b B.pt --data TEST_DIR --out FIG.png [--n 4]
        [--season summer|winter|all] [--order missed|false_alarm]

Rows: the n frames of TEST_DIR (a `levee-inspect synth-dataset` folder of a seed nothing was trained or chosen
on) with the most target pixels that A leaves out (`--order missed`, the default) or the most pixels A marks
outside every target (`--order false_alarm`), ignore pixels excluded, in that order. Columns: the enhanced
frame, A's overlay, B's overlay (green hit, red false alarm, blue missed, hatched ignore: eval_dnanet_sim's
colours), each with that frame's IoU. The last line printed is JSON (ids, per-frame IoU and false-alarm pixels
of both).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))


def _load(weights):
    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(weights)
    model = build_from_arch(ck["arch"])
    model.load_state_dict(ck["state_dict"])
    return model.eval(), ck["normalisation"]


def main(argv=None) -> int:
    import cv2
    import torch
    from eval_dnanet_sim import _dataset, _seasons, overlay

    from levee_inspect.models.infer import forward_probs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", required=True)
    ap.add_argument("--b", required=True)
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--season", choices=("summer", "winter", "all"), default="summer")
    ap.add_argument("--order", choices=("missed", "false_alarm"), default="missed")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    (ma, na), (mb, nb) = _load(a.a), _load(a.b)
    seasons = _seasons(a.data)
    with tempfile.TemporaryDirectory() as tmp:
        ds = _dataset(a.data, Path(tmp))
    rows = []
    with torch.inference_mode():
        for i in range(len(ds)):
            if a.season != "all" and seasons.get(ds.ids[i]) != a.season:
                continue
            img, mask = ds.load(i)
            ign = ds.load_ignore(i, mask.shape)
            ign = ign != 0 if ign is not None else np.zeros(mask.shape, bool)
            gt = (mask != 0) & ~ign
            pa = (forward_probs(ma, [img], na)[0] > 0.5) & ~ign
            bad = gt & ~pa if a.order == "missed" else pa & ~gt
            rows.append((int(bad.sum()), i, pa))
    rows.sort(key=lambda r: -r[0])
    tiles, record = [], []
    with torch.inference_mode():
        for _missed, i, pa in rows[: a.n]:
            img, mask = ds.load(i)
            ign = ds.load_ignore(i, mask.shape)
            ign = ign != 0 if ign is not None else np.zeros(mask.shape, bool)
            gt = (mask != 0) & ~ign
            pb = (forward_probs(mb, [img], nb)[0] > 0.5) & ~ign
            ious = [float((p & gt).sum() / max((p | gt).sum(), 1)) for p in (pa, pb)]
            cols = [cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), overlay(img, gt, pa, ign), overlay(img, gt, pb, ign)]
            for k, (col, text) in enumerate(zip(cols, [ds.ids[i], f"{Path(a.a).stem} IoU {ious[0]:.2f}",
                                                         f"{Path(a.b).stem} IoU {ious[1]:.2f}"], strict=True)):
                cols[k] = cv2.putText(col.copy(), text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
            tile = np.concatenate(cols, axis=1)
            tiles.append(cv2.resize(tile, (tile.shape[1] // 2, tile.shape[0] // 2), interpolation=cv2.INTER_AREA))
            record.append({"id": ds.ids[i], "iou_a": round(ious[0], 3), "iou_b": round(ious[1], 3),
                           "false_px_a": int((pa & ~gt).sum()), "false_px_b": int((pb & ~gt).sum())})
    a.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.out), np.concatenate(tiles, axis=0))
    print(json.dumps({"a": str(a.a), "b": str(a.b), "frames": record, "figure": str(a.out)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
