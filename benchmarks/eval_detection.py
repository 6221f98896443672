"""Hazard-level figures of the multilevel pipeline on simulated flights with truth (issue 7).

  python benchmarks/eval_detection.py [--flights sample eval_a eval_b eval_c] [--set stage.key=value]...
                                      [--config FILE]... [--cache-dir DIR] [--json] [--no-lidar dem|flat]

`sample` is the committed sample_data/; eval_* are generated once from configs/scenes/eval_*.yaml
into ~/.cache/levee_inspect/eval/ (--data-dir). Winter scenes get configs/winter.yaml layered on base.yaml
and summer scenes the explicit cold polarity (--polarity season, the default), or base.yaml alone, whose
polarity is auto: the pipeline decides from the flight (--polarity auto; docs/polarity.md).
Each flight: `levee-inspect run` then `levee-inspect evaluate --json`; one table row per flight.
--no-lidar: the flight is hard-linked into DATA_DIR/NAME-nolidar without its lidar/ folder (a thermal +
RGB payload) and run on the simulator's truth DSM as a DEM (`dem`, passed with --dem) or on flat ground at
the truth DTM's median height (`flat`); the polarity stage then decides from the thermal frames alone.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
LI = [sys.executable, "-m", "levee_inspect.cli"]


def flight_dir(name: str, root: Path) -> tuple[Path, dict]:
    if name == "sample":
        return REPO / "sample_data", yaml.safe_load((REPO / "configs" / "scenes" / "sample.yaml").read_text())
    scene = REPO / "configs" / "scenes" / f"{name}.yaml"
    d = root / name
    if not (d / ".complete").is_file():
        subprocess.run([*LI, "synth", str(scene), "--out", str(d)], check=True, capture_output=True)
        (d / ".complete").write_text("ok\n")
    return d, yaml.safe_load(scene.read_text())


def without_lidar(fdir: Path, root: Path, name: str) -> Path:
    """fdir hard-linked (copied where a link fails) into root/NAME-nolidar without lidar/, with the
    truth DSM written beside it as NAME-nolidar_dem.tif (pixel centres at x0 + col * res, as truth/dsm.json says)."""
    import numpy as np
    import rasterio
    from rasterio.transform import from_origin

    d = root / f"{name}-nolidar"
    if (d / ".complete").is_file():
        return d
    shutil.rmtree(d, ignore_errors=True)

    def link(src, dst):
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)

    shutil.copytree(fdir, d, ignore=shutil.ignore_patterns("lidar", ".complete"), copy_function=link)
    meta = json.loads((d / "truth" / "dsm.json").read_text())
    dsm = np.load(d / "truth" / "dsm.npy").astype(np.float32)
    res = meta["res_m"]
    prof = {"driver": "GTiff", "height": dsm.shape[0], "width": dsm.shape[1], "count": 1, "dtype": "float32",
            "crs": meta["crs"], "transform": from_origin(meta["x0_m"] - res / 2, meta["y0_m"] + res / 2, res, res),
            "nodata": -9999.0}
    with rasterio.open(d.parent / f"{d.name}_dem.tif", "w", **prof) as dst:
        dst.write(dsm, 1)
    (d / ".complete").write_text("ok\n")
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", nargs="+", default=["sample", "eval_a", "eval_b", "eval_c"])
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--config", dest="configs", action="append", default=[],
                    help="a config file layered after base.yaml (and winter.yaml), e.g. configs/dnanet_v2.yaml")
    ap.add_argument("--cache-dir", default=str(Path.home() / ".cache" / "levee_inspect" / "cache"))
    ap.add_argument("--data-dir", default=str(Path.home() / ".cache" / "levee_inspect" / "eval"))
    ap.add_argument("--out-dir", default=str(Path.home() / ".cache" / "levee_inspect" / "eval_runs"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--polarity", choices=["season", "auto"], default="season",
                    help="season: the scene's season config layered by hand; auto: base.yaml alone")
    ap.add_argument("--pipeline", default=None, help="pipeline name or file passed to levee-inspect run")
    ap.add_argument("--no-lidar", choices=["dem", "flat"], default=None,
                    help="run each flight without its lidar/ folder, on the truth DSM as --dem or on flat ground")
    a = ap.parse_args(argv)
    rows = []
    for name in a.flights:
        fdir, scene = flight_dir(name, Path(a.data_dir))
        extra = []
        if a.no_lidar:
            import numpy as np

            fdir = without_lidar(fdir, Path(a.data_dir), name)
            if a.no_lidar == "dem":
                extra = ["--dem", str(fdir.parent / f"{fdir.name}_dem.tif")]
            else:
                extra = ["--set", f"lidar.flat_ground_h_m={float(np.median(np.load(fdir / 'truth' / 'dtm.npy')))}"]
        cfgs = ["-c", str(REPO / "configs" / "base.yaml")]
        sets = []
        if a.polarity == "season" and scene.get("season") == "winter":
            cfgs += ["-c", str(REPO / "configs" / "winter.yaml")]
        elif a.polarity == "season":
            sets = ["enhance.polarity=cold", "rank.polarity=cold"]
        for cf in a.configs:
            cfgs += ["-c", str(Path(cf).resolve())]
        out = Path(a.out_dir) / (f"{name}-{a.polarity}" + (f"-nolidar-{a.no_lidar}" if a.no_lidar else ""))
        cmd = [*LI, "run", str(fdir), *cfgs, "--out", str(out), "--cache-dir", a.cache_dir, "--no-progress",
               "--executor", "process", "--workers", "2"]
        if a.pipeline:
            cmd += ["--pipeline", a.pipeline]
        cmd += extra
        for s in [*sets, *a.sets]:
            cmd += ["--set", s]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr[-2000:], file=sys.stderr)
            return r.returncode
        ev = subprocess.run([*LI, "evaluate", str(out), "--truth", str(fdir / "truth"), "--json"], capture_output=True,
                            text=True, check=True)
        res = json.loads(ev.stdout.strip().splitlines()[-1])
        run = json.loads((out / "run.json").read_text())
        pol = run.get("polarity") or {}
        res.update(flight=name, altitude_m=scene.get("altitude_m"), season=scene.get("season"), seed=scene.get("seed"),
                   mode=a.polarity, no_lidar=a.no_lidar, polarity_used=(run.get("rank") or {}).get("polarity"),
                   polarity_decided=pol.get("polarity"), polarity_basis=pol.get("basis"),
                   polarity_reason=pol.get("reason"), seconds={k: v.get("seconds") for k, v in run["stages"].items()})
        rows.append(res)
    print(f"{'flight':<14}{'mode':>7}{'pol':>5}{'alt':>5}{'season':>8}{'recall':>8}{'prec':>7}{'F1':>6}{'areas':>7}{'truth':>7}"
          f"{'geo med':>9}{'geo p95':>9}{'small':>7}  funnel (frames > with det > detections > areas)  decoys matched")
    def n(v, w, d=2):
        return f"{v:>{w}.{d}f}" if isinstance(v, (int, float)) else f"{'-':>{w}}"

    for r in rows:
        f = r.get("funnel") or {}
        print(f"{r['flight']:<14}{r['mode']:>7}{str(r['polarity_used']):>5}{r['altitude_m']:>5}{r['season']:>8}{n(r['recall'], 8)}{n(r['precision'], 7)}"
              f"{n(r['f1'], 6)}{r['n_areas']:>7}{r['n_truth_hazards']:>7}{n(r['geo_err_median_m'], 9)}"
              f"{n(r['geo_err_p95_m'], 9)}{n(r.get('geo_err_small_median_m'), 7)}  {f.get('frames')} > "
              f"{f.get('frames_with_detections')} > {f.get('detections')} > {f.get('areas')}  {r.get('matched_decoys')}")
    if a.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
