"""Frame statistics of simulated thermal frames against real ones (docs/simulator.md, "Realism").

    .venv/bin/python benchmarks/sim_realism.py --data ../shared/datasets --dataset DIR \\
        [--flight LABEL=DIR ...] [--make-flights WORKDIR] [--sample sample_data] \\
        [--json OUT.json] [--figure docs/img/sim_realism.png]   (also writes <figure>_crops.png: 1:1 crops)

Every frame, real or simulated, goes through the same 8-bit percentile stretch
(levee_inspect.synth.realism.agc8, 0.5-99.5 %) before its statistics are taken: power-spectrum
slope, gradient kurtosis, Laplacian (Immerkaer) noise / IQR, fraction of perfectly flat 8x8 blocks,
Sobel edge density. Real: devils_river_vuepro (115 FLIR Vue Pro 640 raw frames, ~10 m) and
hit_uav_nadir_subset (61 nadir 8-bit frames, 60-130 m). A simulated set is "inside" for a statistic
when its median lies within [lowest p10, highest p90] of the two real folders.
--make-flights WORKDIR simulates a 40 m and a 25 m flight (60 m of levee, one line, summer 10:30,
seed 31/32: held out, never tuned on) into WORKDIR and measures them too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from levee_inspect.synth.realism import STATS, agc8, frame_stats  # noqa: E402

FLIGHT_SCENE = {"strip_length_m": 60, "strip_width_m": 140, "n_lines": 1, "coverage_center_m": -21.0,
                "rgb_scale": 0.05, "lidar_points_target": 20000, "season": "summer", "time_of_day": 10.5,
                "n_hazards": 6, "n_decoys": 6, "nuc_interval_frames": 6}


def _tif_temps(folder: Path, n: int | None = None) -> list[np.ndarray]:
    import tifffile

    files = sorted(folder.glob("*.tif"))
    if n:
        files = files[:n]
    return [tifffile.imread(str(p)).astype(np.float64) for p in files]


def real_sets(data: Path) -> dict[str, list[np.ndarray]]:
    import tifffile

    dev = [tifffile.imread(str(p)).astype(np.float64)
           for p in sorted((data / "devils_river_vuepro" / "tiff_bias_removed").glob("*.tif*"))]
    hit = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE).astype(np.float64)
           for p in sorted((data / "hit_uav_nadir_subset" / "images").glob("*.jpg"))]
    return {"devils_river_vuepro": dev, "hit_uav_nadir_subset": hit}


def make_flights(work: Path) -> dict[str, Path]:
    from levee_inspect.synth.scene import scene_from_dict
    from levee_inspect.synth.writer import write_flight

    out = {}
    for label, alt, seed in (("flight_40m", 40, 31), ("flight_25m", 25, 32)):
        d = work / label
        if not (d / "truth" / "labels.csv").is_file():
            write_flight(scene_from_dict({**FLIGHT_SCENE, "altitude_m": alt, "seed": seed}), d, log=lambda *a: None)
        out[label] = d / "thermal"
    return out


def summarise(frames: list[np.ndarray]) -> dict:
    rows = [frame_stats(f) for f in frames]
    return {k: [round(float(v), 5) for v in np.percentile([r[k] for r in rows], [10, 50, 90])] for k in STATS} | {
        "n": len(rows)}


def table(res: dict) -> str:
    real = [k for k in res if k in ("devils_river_vuepro", "hit_uav_nadir_subset")]
    lo = {s: min(res[r][s][0] for r in real) for s in STATS}
    hi = {s: max(res[r][s][2] for r in real) for s in STATS}
    head = "| frames | n | " + " | ".join(STATS) + " |\n|---|---|" + "---|" * len(STATS) + "\n"
    lines = []
    for name, r in res.items():
        cells = []
        for s in STATS:
            p10, med, p90 = r[s]
            fmt = "{:.4f}" if s in ("flat_block_fraction", "noise_to_iqr", "edge_density") else "{:.2f}"
            mark = "" if name in real else (" ok" if lo[s] <= med <= hi[s] else " OUT")
            cells.append(f"{fmt.format(med)} ({fmt.format(p10)}-{fmt.format(p90)}){mark}")
        lines.append(f"| {name} | {r['n']} | " + " | ".join(cells) + " |")
    spread = "| real spread | | " + " | ".join(f"{lo[s]:.4g} .. {hi[s]:.4g}" for s in STATS) + " |"
    return head + "\n".join(lines) + "\n" + spread + "\n"


def figure(real: dict, sims: dict, path: Path) -> None:
    """2 real + 2 of each simulated set, same stretch, 320x256 tiles with labels."""
    tiles = []
    for name, fr in list(real.items()) + list(sims.items()):
        picks = [fr[len(fr) // 5], fr[(3 * len(fr)) // 5]] if len(fr) > 1 else fr[:1] * 2
        for f in picks:
            t = cv2.resize(agc8(f), (320, 256), interpolation=cv2.INTER_AREA)
            t = cv2.cvtColor(t, cv2.COLOR_GRAY2BGR)
            cv2.rectangle(t, (0, 0), (320, 18), (0, 0, 0), -1)
            cv2.putText(t, name, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (80, 220, 255), 1, cv2.LINE_AA)
            tiles.append(t)
    rows = [np.hstack(tiles[i:i + 4]) for i in range(0, len(tiles) - len(tiles) % 4, 4)]
    if len(tiles) % 4:
        rest = tiles[len(tiles) - len(tiles) % 4:]
        rest += [np.zeros_like(tiles[0])] * (4 - len(rest))
        rows.append(np.hstack(rest))
    cv2.imwrite(str(path), np.vstack(rows))
    # the same frames at full resolution: a 256 x 256 crop from the centre of one frame per set
    crops = []
    for name, fr in list(real.items()) + list(sims.items()):
        f = agc8(fr[(3 * len(fr)) // 5] if len(fr) > 1 else fr[0])
        h, w = f.shape
        c = cv2.cvtColor(f[h // 2 - 128:h // 2 + 128, w // 2 - 128:w // 2 + 128], cv2.COLOR_GRAY2BGR)
        cv2.rectangle(c, (0, 0), (256, 16), (0, 0, 0), -1)
        cv2.putText(c, name[:34], (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.36, (80, 220, 255), 1, cv2.LINE_AA)
        crops.append(c)
    while len(crops) % 4:
        crops.append(np.zeros_like(crops[0]))
    grid = np.vstack([np.hstack(crops[i:i + 4]) for i in range(0, len(crops), 4)])
    cv2.imwrite(str(path.with_name(path.stem + "_crops.png")), grid)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "datasets"))
    ap.add_argument("--dataset", action="append", default=[], help="LABEL=DIR of a synth-dataset (images/*.tif)")
    ap.add_argument("--flight", action="append", default=[], help="LABEL=DIR of a simulated flight")
    ap.add_argument("--make-flights", default=None, help="simulate the 40 m and 25 m flights here")
    ap.add_argument("--sample", default=None, help="sample_data folder (measured as committed)")
    ap.add_argument("--n", type=int, default=120, help="at most this many frames of each dataset")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figure", default=None)
    a = ap.parse_args()
    data = Path(a.data)
    if not (data / "devils_river_vuepro").is_dir():
        print(f"error: {data}: no devils_river_vuepro (give --data ../shared/datasets)", file=sys.stderr)
        return 2
    real = real_sets(data)
    sims: dict[str, list[np.ndarray]] = {}
    for spec in a.dataset:
        label, d = spec.split("=", 1)
        sims[label] = _tif_temps(Path(d) / "images", a.n)
    flights = {}
    for spec in a.flight:
        label, d = spec.split("=", 1)
        flights[label] = Path(d) / "thermal"
    if a.make_flights:
        flights.update(make_flights(Path(a.make_flights)))
    if a.sample:
        import csv

        labels = Path(a.sample) / "truth" / "labels.csv"  # written by simulator v2 (with its sim_version); v1 has none
        ver = next(csv.DictReader(labels.open())).get("sim_version", "2") if labels.is_file() else "1"
        flights[f"sample_data (v{ver})"] = Path(a.sample) / "thermal"
    for label, d in flights.items():
        sims[label] = _tif_temps(d)
    res = {k: summarise(v) for k, v in real.items()} | {k: summarise(v) for k, v in sims.items()}
    print(table(res))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    if a.figure:
        figure(real, sims, Path(a.figure))
    return 0


if __name__ == "__main__":
    sys.exit(main())
