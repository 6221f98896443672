"""How large an object DNA-Net still segments whole: IoU on a bright square of growing size (issue 14).

    .venv/bin/python benchmarks/probe_dnanet_extent.py --weights A.pt [B.pt ...] [--json OUT.json]

A 640x512 enhanced frame (uint8, hazard polarity bright) of noise around grey 60 (sd 6) holds one square at its
centre, grey 255, 180 or 120 (sd 3), of side 40 to 320 px; the figure is the IoU of the thresholded (0.5)
prediction with the square. A network that only sees a small neighbourhood finds the edges of a large uniform
object but not its interior: the IoU then falls with the side. Summer shadows, canopies and roofs are 100-300 px
across at 20-30 m, so this is what the summer IoU of docs/dnanet.md runs into. Deterministic (seed 0).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SIDES = (40, 80, 120, 160, 240, 320)
LEVELS = (255, 180, 120)


def probe(weights: str) -> dict:
    import torch

    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.infer import forward_probs
    from levee_inspect.models.weights_io import load_checkpoint

    ck = load_checkpoint(weights)
    model = build_from_arch(ck["arch"])
    model.load_state_dict(ck["state_dict"])
    model.eval()
    rng = np.random.default_rng(0)
    out: dict = {}
    with torch.inference_mode():
        for level in LEVELS:
            row = {}
            for side in SIDES:
                img = np.clip(rng.normal(60, 6, (512, 640)), 0, 255).astype(np.uint8)
                y0, x0 = 256 - side // 2, 320 - side // 2
                img[y0:y0 + side, x0:x0 + side] = np.clip(rng.normal(level, 3, (side, side)), 0, 255).astype(np.uint8)
                pred = forward_probs(model, [img], ck["normalisation"])[0] > 0.5
                gt = np.zeros_like(pred)
                gt[y0:y0 + side, x0:x0 + side] = True
                row[str(side)] = round(float((pred & gt).sum() / (pred | gt).sum()), 3)
            out[str(level)] = row
    return {"weights": str(weights), "levels": len(ck["arch"]["nb_filter"]),
            "input_scale": ck["normalisation"].get("input_scale", 1.0), "iou_by_grey_and_side_px": out}


def main(argv=None) -> int:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", nargs="+", required=True)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    res = [probe(w) for w in a.weights]
    for r in res:
        print(f"{Path(r['weights']).name} ({r['levels']} levels, input_scale {r['input_scale']})")
        print("  grey  " + "  ".join(f"{s:>5d}" for s in SIDES) + "   (side, px)")
        for level, row in r["iou_by_grey_and_side_px"].items():
            print(f"  {level:>4s}  " + "  ".join(f"{row[str(s)]:5.2f}" for s in SIDES))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
