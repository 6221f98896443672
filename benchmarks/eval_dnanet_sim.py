"""DNA-Net on held-out simulated frames (issue 14): IoU, Pd (3-px centroid rule and the overlap rule), Fa, per
season and per target size, beside a threshold on the enhanced frame, and a figure of predictions beside masks.

    .venv/bin/python benchmarks/eval_dnanet_sim.py --weights W.pt --data TEST_DIR [--val-data VAL_DIR]
        [--figure docs/figures/dnanet_v2_test.png] [--threads 1] [--json OUT.json]

TEST_DIR / VAL_DIR: `levee-inspect synth-dataset` folders of seeds nothing was trained or chosen on (the
recipe in configs/train/dnanet_sim_v2.yaml: train seed 0, val seed 1, test seed 2). Every frame of the folder is
evaluated (its own split files are ignored), ignore masks left out of the metrics as in training.
The threshold baseline segments the enhanced frame (the network's own input: percentile stretch, hazard polarity
bright) above a grey level chosen on VAL_DIR (best IoU over 150..250; 200 without VAL_DIR), then drops regions
under 9 px (the label's minimum). The last line printed is JSON.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SIZE_BINS = [(9, 100), (100, 1000), (1000, 10000), (10000, 10**9)]


def _dataset(root: Path, tmp: Path):
    from levee_inspect.training.seg_data import SegDataset

    ids = sorted(p.stem for p in (root / "images").glob("*.tif"))
    split = tmp / f"{root.name}_all.txt"
    split.write_text("\n".join(ids) + "\n")
    return SegDataset(root, split, role="test")


def _seasons(root: Path) -> dict[str, str]:
    with open(root / "samples.csv", newline="") as fh:
        return {r["id"]: r["season"] for r in csv.DictReader(fh)}


def _threshold_pred(img: np.ndarray, level: int) -> np.ndarray:
    from levee_inspect.imaging.regions import label_regions

    m = img > level
    regs, lab = label_regions(m)
    small = [r.label for r in regs if r.area_px < 9]
    if small:
        m &= ~np.isin(lab, small)
    return m


def _size_recall(pred: np.ndarray, gt: np.ndarray, acc: dict) -> None:
    from levee_inspect.imaging.regions import label_regions

    regs, lab = label_regions(gt)
    for r in regs:
        for lo, hi in SIZE_BINS:
            if lo <= r.area_px < hi:
                k = f"{lo}-{hi if hi < 10**9 else 'inf'}"
                n, hit = acc.get(k, (0, 0))
                hit += int(np.count_nonzero(pred & (lab == r.label)) * 2 >= r.area_px)
                acc[k] = (n + 1, hit)


def choose_threshold(val_ds) -> int:
    from levee_inspect.training.metrics import SegMetrics

    best = (-1.0, 200)
    for level in range(150, 251, 10):
        met = SegMetrics()
        for i in range(len(val_ds)):
            img, mask = val_ds.load(i)
            met.update(_threshold_pred(img, level), mask, val_ds.load_ignore(i, mask.shape))
        iou = met.result()["iou"]
        if iou > best[0]:
            best = (iou, level)
    return best[1]


def overlay(img: np.ndarray, gt: np.ndarray, pred: np.ndarray, ignore: np.ndarray | None) -> np.ndarray:
    """BGR: the frame in grey; true positive green, false positive red, missed blue, ignore hatched grey."""
    base = np.repeat(img[..., None], 3, axis=2).astype(np.float32) * 0.7
    col = base.copy()
    tp, fp, fn = pred & gt, pred & ~gt, ~pred & gt
    if ignore is not None:
        fp &= ~ignore
        hatch = ignore & ((np.add.outer(np.arange(img.shape[0]), np.arange(img.shape[1])) // 4) % 2 == 0)
        col[hatch] = (150, 150, 150)
    col[tp] = 0.4 * base[tp] + 0.6 * np.array([60, 220, 60])
    col[fp] = 0.4 * base[fp] + 0.6 * np.array([40, 40, 255])
    col[fn] = 0.4 * base[fn] + 0.6 * np.array([255, 120, 30])
    return np.clip(col, 0, 255).astype(np.uint8)


def main(argv=None) -> int:
    import cv2
    import torch

    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.infer import forward_probs
    from levee_inspect.models.weights_io import load_checkpoint
    from levee_inspect.training.metrics import SegMetrics

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--val-data", type=Path, default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--figure-frames", type=int, default=6)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--flips", type=int, default=1, choices=(1, 2, 4),
                    help="test-time flips averaged (models.infer.forward_probs); 1: one pass")
    ap.add_argument("--bf16", action="store_true",
                    help="also run every frame under bf16 autocast and report its IoU beside fp32 (issue 14: within "
                         "0.5 points); on a CPU without native bf16 this is emulated and slow, but the numbers hold")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    ck = load_checkpoint(a.weights)
    model = build_from_arch(ck["arch"])
    model.load_state_dict(ck["state_dict"])
    model.eval()
    norm = ck["normalisation"]
    with tempfile.TemporaryDirectory() as tmp:
        ds = _dataset(a.data, Path(tmp))
        level = choose_threshold(_dataset(a.val_data, Path(tmp))) if a.val_data else 200
    seasons = _seasons(a.data)
    mets = {k: SegMetrics() for k in ("all", "summer", "winter")}
    mets_bf16 = {k: SegMetrics() for k in ("all", "summer", "winter")}
    t_bf16 = 0.0
    base = {k: SegMetrics() for k in ("all", "summer", "winter")}
    sizes: dict = {}
    base_sizes: dict = {}
    shown = {"summer": [], "winter": []}
    t_net = 0.0
    for i in range(len(ds)):
        img, mask = ds.load(i)
        ign = ds.load_ignore(i, mask.shape)
        ign_b = ign != 0 if ign is not None else None
        t = time.perf_counter()
        prob = forward_probs(model, [img], norm, flips=a.flips)[0]
        t_net += time.perf_counter() - t
        pred = prob > 0.5
        if a.bf16:
            t = time.perf_counter()
            prob16 = forward_probs(model, [img], norm, bf16=True)[0]
            t_bf16 += time.perf_counter() - t
        bpred = _threshold_pred(img, level)
        season = seasons.get(ds.ids[i], "summer")
        gt = mask != 0
        for k in ("all", season):
            mets[k].update(pred, gt, ign)
            if a.bf16:
                mets_bf16[k].update(prob16 > 0.5, gt, ign)
            base[k].update(bpred, gt, ign)
        g = gt & ~ign_b if ign_b is not None else gt
        _size_recall(pred & (~ign_b if ign_b is not None else True), g, sizes)
        _size_recall(bpred & (~ign_b if ign_b is not None else True), g, base_sizes)
        if a.figure and len(shown[season]) < a.figure_frames // 2 and g.any():
            shown[season].append((ds.ids[i], img, gt, pred, ign_b))
    res = {
        "weights": str(a.weights), "data": str(a.data), "n_frames": len(ds),
        "input_scale": norm.get("input_scale", 1.0), "net_s_per_frame": round(t_net / max(len(ds), 1), 4),
        "threads": a.threads, "dnanet": {k: m.result() for k, m in mets.items()},
        "threshold_level": level, "threshold": {k: m.result() for k, m in base.items()},
        "recall_overlap50_by_size_px": {k: round(h / n, 3) for k, (n, h) in sorted(sizes.items())},
        "threshold_recall_overlap50_by_size_px": {k: round(h / n, 3) for k, (n, h) in sorted(base_sizes.items())},
        "targets_by_size_px": {k: n for k, (n, _) in sorted(sizes.items())},
    }
    if a.bf16:
        res["dnanet_bf16"] = {k: m.result() for k, m in mets_bf16.items()}
        res["bf16_s_per_frame"] = round(t_bf16 / max(len(ds), 1), 4)
        res["bf16_iou_minus_fp32_points"] = round(100 * (res["dnanet_bf16"]["all"]["iou"] - res["dnanet"]["all"]["iou"]), 3)
    if a.figure:
        rows = []
        for season in ("summer", "winter"):
            for id_, img, gt, pred, ign in shown[season]:
                tile = np.concatenate([cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), overlay(img, gt, pred, ign)], axis=1)
                tile = cv2.resize(tile, (tile.shape[1] // 2, tile.shape[0] // 2), interpolation=cv2.INTER_AREA)
                cv2.putText(tile, f"{id_} {season}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
                rows.append(tile)
        if rows:
            a.figure.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(a.figure), np.concatenate(rows, axis=0))
            res["figure"] = str(a.figure)
    line = json.dumps(res)
    if a.json:
        a.json.write_text(json.dumps(res, indent=1) + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
