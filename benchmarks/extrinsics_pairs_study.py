"""Error of the flight's own extrinsics against the number and choice of calibration pairs (issue 17).

Usage: python benchmarks/extrinsics_pairs_study.py RUN_DIR FLIGHT_DIR [RUN_DIR FLIGHT_DIR ...] [--cache-dir C]
           [--config configs/base.yaml ...] [--sizes 2 3 4 6 8 12 16 24] [--draws 10] [--out study.json]

RUN_DIR is the --out folder of a `levee-inspect run FLIGHT --until lidar` (or later), for the ingest and lidar
cache keys in its run.json. Every frame of the flight whose delta_t is the usual one (the frames the stage may
choose) is registered ONCE as a calibration pair exactly as the extrinsics stage does it
(imaging.calibration._calibrate_pair with the resolved extrinsics config), and its wall seconds are kept. Then
pairs are pooled by imaging.calibration.calibrate_extrinsics itself (the stage's least squares, consensus,
sanity checks and, with extrinsics.boresight on, the boresight fit), with its pair choice and per-pair
registration replaced by the chosen subset and the stored registrations. Subsets of n pairs:

- stage:   the stage's own rule, choose_pairs (the most textured frame per segment of `candidates` frames spread
           along the flight), candidates = max(config candidates, n);
- spread:  n frames evenly spaced over the usable ones;
- texture: the n most textured;
- random:  `draws` seeded random subsets (median and 90th percentile of the errors are reported).

Errors (benchmarks/eval_alignment.extrinsic_errors, thermal px): the pooled H at delta_t = 0 against the true
mount's level map at the flight's height above ground (= truth/extrinsics.yaml's H at 30 m) at the corners (mean)
and the centre, and the fitted boresight's own map at the truth's reference geometry. A flight with fewer usable frames than n skips that n.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _cache_entry(cache_root: Path, stage: str, key: str) -> Path:
    return cache_root / "objects" / stage / key[:2] / key


def load_flight(run_dir: Path, cache_root: Path):
    from levee_inspect.io.artifacts import ingest as ingest_art

    st = json.loads((run_dir / "run.json").read_text())["stages"]
    ing = _cache_entry(cache_root, "ingest", st["ingest"]["key"])
    lidar = _cache_entry(cache_root, "lidar", st["lidar"]["key"])
    return ingest_art.read_frame_list(ing), ingest_art.read_flight_info(ing), lidar


def usable(rows: list[dict], tol: float) -> list[int]:
    dts = np.array([r["delta_t_s"] for r in rows])
    med = float(np.median(dts))
    return [i for i in range(len(rows)) if abs(dts[i] - med) <= tol]


def study_flight(run_dir: Path, flight_dir: Path, cache_root: Path, cfg, sizes, draws: int, seed: int = 17,
                 max_frames: int | None = None, memo_dir: Path | None = None) -> dict:
    import eval_alignment

    from levee_inspect.imaging import calibration as cal

    rows, info, lidar = load_flight(run_dir, cache_root)
    ok = usable(rows, cfg.dt_tolerance_s)
    if max_frames and len(ok) > max_frames:  # a long flight: an evenly spaced subset of its usable frames
        ok = [ok[int(round(k))] for k in np.linspace(0, len(ok) - 1, max_frames)]
    memo, secs = {}, {}
    memo_file = Path(memo_dir) / f"{Path(flight_dir).name}.pkl" if memo_dir else None
    if memo_file is not None and memo_file.exists():  # the registrations of an earlier run (same config)
        memo, secs = pickle.loads(memo_file.read_bytes())
    for i in ok:  # every usable pair once, the stage's own registration
        if rows[i]["stem"] in memo:
            continue
        t0 = time.perf_counter()
        memo[rows[i]["stem"]] = cal._calibrate_pair(rows[i], info, lidar, cfg)
        secs[rows[i]["stem"]] = time.perf_counter() - t0
    if memo_file is not None:
        memo_file.parent.mkdir(parents=True, exist_ok=True)
        memo_file.write_bytes(pickle.dumps((memo, secs)))
    tex = {i: cal.texture_score(cal.thermal_gray(rows[i])) for i in ok}
    # the flight's height above ground: the pooled H is compared with the true mount's map at that height
    agl = float(np.median([rows[i]["center_w"][2] - cal.ground_z_under(rows[i], lidar) for i in ok[::3]]))
    by_stem = {r["stem"]: r for r in rows}
    orig_pair, orig_choose = cal._calibrate_pair, cal.choose_pairs

    def pooled(chosen: list[int]) -> dict:
        cal._calibrate_pair = lambda row, *_a, **_k: memo[row["stem"]]
        cal.choose_pairs = lambda *_a, **_k: (list(chosen), list(chosen))
        try:
            t0 = time.perf_counter()
            ext = cal.calibrate_extrinsics(rows, info, lidar, cfg)
            pool_s = time.perf_counter() - t0
        finally:
            cal._calibrate_pair, cal.choose_pairs = orig_pair, orig_choose
        e = eval_alignment.extrinsic_errors(ext, by_stem, info, flight_dir / "truth", agl_m=agl)
        b = e["boresight"] or {}
        return {"pairs": [rows[i]["stem"] for i in chosen], "H": ext["H_thermal_to_rgb"],
                "boresight_deg": ext["thermal_boresight_deg"], "n_used": sum(1 for p in ext["pairs"] if p["ok"]),
                "method": ext["method"], "corners_px": e["extrinsic_corner_err_px"],
                "centre_px": e["extrinsic_centre_err_px"], "bore_corners_px": b.get("corner_err_px"),
                "bore_centre_px": b.get("centre_err_px"), "pool_s": pool_s}

    rng = np.random.default_rng(seed)
    out = {"flight": str(flight_dir), "n_frames": len(rows), "n_usable": len(ok), "agl_m": agl,
           "pair_s": {"median": float(np.median(list(secs.values()))), "max": float(max(secs.values()))},
           "per_pair": {s: {"ok": memo[s][0]["ok"], "method": memo[s][0]["method"], "s": secs[s],
                            "prior_dev_px": memo[s][0].get("prior_dev_px")} for s in memo},
           "rules": {}}
    for i in ok:  # each registered pair alone: its own error (what pooling averages)
        if memo[rows[i]["stem"]][1] is not None:
            one = pooled([i])
            out["per_pair"][rows[i]["stem"]].update({k: one[k] for k in ("corners_px", "centre_px", "bore_corners_px",
                                                                         "bore_centre_px")})
    for n in sizes:
        if n > len(ok):
            continue
        res = {}
        cand = max(cfg.candidates, n)
        # the stage's rule (over the whole flight; a frame outside the registered subset is registered now)
        chosen = orig_choose(rows, n, cand, cfg.dt_tolerance_s)[0]
        for i in chosen:
            if rows[i]["stem"] not in memo:
                memo[rows[i]["stem"]] = cal._calibrate_pair(rows[i], info, lidar, cfg)
        res["stage"] = pooled(chosen)
        res["spread"] = pooled([ok[int(round(k))] for k in np.linspace(0, len(ok) - 1, n)])
        res["texture"] = pooled(sorted(sorted(ok, key=lambda i: -tex[i])[:n]))
        rnd = [pooled(sorted(int(v) for v in rng.choice(ok, n, replace=False))) for _ in range(draws)]
        res["random"] = {k: {"median": float(np.median([r[k] for r in rnd if r[k] is not None] or [np.nan])),
                             "p90": float(np.percentile([r[k] for r in rnd if r[k] is not None] or [np.nan], 90))}
                         for k in ("corners_px", "centre_px", "bore_corners_px", "bore_centre_px")}
        out["rules"][str(n)] = res
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="RUN_DIR FLIGHT_DIR [RUN_DIR FLIGHT_DIR ...]")
    ap.add_argument("--cache-dir", required=True)
    ap.add_argument("-c", "--config", action="append", default=None)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--sizes", type=int, nargs="+", default=[2, 3, 4, 6, 8, 12, 16, 24])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--max-frames", type=int, default=None, help="register at most this many usable frames "
                                                                  "(evenly spaced; for long flights)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--memo", default=None, help="folder to keep each flight's pair registrations in (pickle) and "
                                                 "reuse them from (only with the same config)")
    a = ap.parse_args(argv)
    if len(a.pairs) % 2:
        ap.error("give RUN_DIR FLIGHT_DIR pairs")
    from levee_inspect.config import resolve_config
    from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path

    repo = Path(__file__).resolve().parents[1]
    pipe = load_pipeline(resolve_pipeline_path("multilevel"))
    cfg = resolve_config(pipe.config_classes(), a.config or [repo / "configs" / "base.yaml"],
                         ["extrinsics.boresight=true", *a.sets], pipeline_name=pipe.name).stages["extrinsics"]
    results = []
    for run_dir, flight_dir in zip(a.pairs[::2], a.pairs[1::2], strict=True):
        r = study_flight(Path(run_dir), Path(flight_dir), Path(a.cache_dir), cfg, a.sizes, a.draws,
                         max_frames=a.max_frames, memo_dir=a.memo)
        results.append(r)
        print(f"== {flight_dir} ({r['agl_m']:.1f} m above ground): {r['n_usable']} usable pairs of {r['n_frames']}, "
              f"{sum(p['ok'] for p in r['per_pair'].values())} registered; pair s median {r['pair_s']['median']:.2f}")
        for stem, p in r["per_pair"].items():
            if "corners_px" in p:
                print(f"  pair {stem} {p['method']:4s} alone: H corners {p['corners_px']:.2f} centre {p['centre_px']:.2f}"
                      f" | boresight corners {p['bore_corners_px'] or float('nan'):.2f} centre "
                      f"{p['bore_centre_px'] or float('nan'):.2f}  ({p['s']:.2f} s)")
        for n, res in r["rules"].items():
            for rule in ("stage", "spread", "texture"):
                x = res[rule]
                print(f"  n={n:>2} {rule:7s} used {x['n_used']:>2}  H corners {x['corners_px']:.2f} centre "
                      f"{x['centre_px']:.2f} | boresight corners {x['bore_corners_px'] or float('nan'):.2f} centre "
                      f"{x['bore_centre_px'] or float('nan'):.2f}  pool {x['pool_s']:.2f}s")
            q = res["random"]
            print(f"  n={n:>2} random  median (p90): H corners {q['corners_px']['median']:.2f} "
                  f"({q['corners_px']['p90']:.2f}) centre {q['centre_px']['median']:.2f} | boresight corners "
                  f"{q['bore_corners_px']['median']:.2f} ({q['bore_corners_px']['p90']:.2f}) centre "
                  f"{q['bore_centre_px']['median']:.2f}")
    if a.out:
        Path(a.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
