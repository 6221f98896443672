"""Frames of the synth-dataset profile "winter_decoys" as the network sees them (issue 14).

    .venv/bin/python benchmarks/fig_sim_winter_decoys.py --data DIR --out FIG.png [--n 8] [--cols 4]

DIR: a `levee-inspect synth-dataset ... --winter-decoys M` folder. The first n frames of the profile (ids after
the mixed ones, in order: nothing is picked), each enhanced the pipeline's way (percentile stretch, warm
polarity: warm is bright), with the target outline in green and ignore pixels hatched; the caption gives the
altitude and the largest object in view.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--cols", type=int, default=4)
    a = ap.parse_args(argv)
    from levee_inspect.training.seg_data import read_radiometric_tiff, to_uint8

    root = Path(a.data)
    rows = [r for r in csv.DictReader(open(root / "samples.csv")) if r.get("profile") == "winter_decoys"][: a.n]
    if not rows:
        print(f"error: {root}/samples.csv lists no winter_decoys frames (make it with --winter-decoys M)")
        return 2
    biggest: dict[str, tuple[str, int]] = {}
    for o in csv.DictReader(open(root / "objects.csv")):
        px = int(o["px"])
        if px > biggest.get(o["id"], ("", -1))[1]:
            biggest[o["id"]] = (o["class"], px)
    tiles = []
    for r in rows:
        sid = r["id"]
        img = to_uint8(read_radiometric_tiff(root / "images" / f"{sid}.tif"), polarity="warm")
        tgt = cv2.imread(str(root / "masks" / f"{sid}.png"), cv2.IMREAD_GRAYSCALE) > 127
        ign = cv2.imread(str(root / "ignore" / f"{sid}.png"), cv2.IMREAD_GRAYSCALE) > 127
        rgb = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        yy, xx = np.mgrid[0:img.shape[0], 0:img.shape[1]]
        hatch = ign & (((xx + yy) // 6) % 2 == 0)
        rgb[hatch] = (rgb[hatch] * 0.4 + np.array([255, 255, 255]) * 0.6).astype(np.uint8)
        cs, _ = cv2.findContours(tgt.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(rgb, cs, -1, (0, 200, 0), 3)
        cls, px = biggest.get(sid, ("none", 0))
        cap = f"{sid}  {float(r['altitude_m']):.0f} m  {float(r['time_of_day']):.1f} h  largest: {cls} {px} px"
        tile = cv2.resize(rgb, (320, 256), interpolation=cv2.INTER_AREA)
        tile[:18] = (tile[:18] * 0.3).astype(np.uint8)
        cv2.putText(tile, cap, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.36, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    while len(tiles) % a.cols:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.vstack([np.hstack(tiles[i:i + a.cols]) for i in range(0, len(tiles), a.cols)])
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.out), grid)
    print(f"wrote {a.out} ({len(rows)} frames)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
