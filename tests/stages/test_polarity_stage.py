"""The polarity stage on real pipeline runs: the sample flight (summer) decides cold, a tiny
winter flight decides warm; the evidence is in run.json; enhance with polarity auto gives the
same images as the explicit polarity, and an explicit override still wins."""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
LI = [sys.executable, "-m", "levee_inspect.cli"]


def _run(flight, out, cache, *extra):
    r = subprocess.run([*LI, "run", str(flight), "-c", str(REPO / "configs" / "base.yaml"), "--out", str(out),
                        "--cache-dir", str(cache), "--no-progress", "--executor", "serial", *extra],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((out / "run.json").read_text())


def _enhanced_digests(cache: Path) -> dict[str, set[str]]:
    """polarity recorded in each enhance entry -> the digests of its enhanced.png files."""
    out: dict[str, set[str]] = {}
    for png in (cache / "objects" / "enhance").rglob("enhanced.png"):
        out.setdefault(png.parent.name, set()).add(hashlib.sha256(png.read_bytes()).hexdigest())
    return out


def test_sample_flight_decides_cold_from_water_and_ground(tmp_path):
    rec = _run(REPO / "sample_data", tmp_path / "out", tmp_path / "cache", "--until", "enhance")
    d = rec["polarity"]
    assert d["polarity"] == "cold" and d["basis"] == "water_vs_ground" and d["strength"] == "strong"
    ev = d["evidence"]
    assert ev["n_water_px"] >= 200 and ev["n_ground_px"] >= 500
    assert ev["seep_water_c"] < ev["ground_median_c"] - 3.0 and ev["f_cold"] > 0.5 > ev["f_warm"]
    assert "water is colder" in rec["stages"]["polarity"]["summary"]
    assert rec["config"]["enhance"]["polarity"] == "auto"
    # the explicit polarity the decision stands for gives byte-identical enhanced frames
    n_auto = sum(len(v) for v in _enhanced_digests(tmp_path / "cache").values())
    before = {h for v in _enhanced_digests(tmp_path / "cache").values() for h in v}
    rec2 = _run(REPO / "sample_data", tmp_path / "out2", tmp_path / "cache", "--until", "enhance",
                "--set", "enhance.polarity=cold")
    assert rec2["stages"]["enhance"]["cache"] == "miss"  # its own config changed ...
    after = {h for v in _enhanced_digests(tmp_path / "cache").values() for h in v}
    assert after == before and len(before) == n_auto == 22  # ... and its output did not
    # an explicit override wins over the decision
    _run(REPO / "sample_data", tmp_path / "out3", tmp_path / "cache", "--until", "enhance",
         "--set", "enhance.polarity=warm")
    warm = {h for v in _enhanced_digests(tmp_path / "cache").values() for h in v} - before
    assert len(warm) == 22


@pytest.mark.slow
def test_tiny_winter_flight_decides_warm(tmp_path):
    scene = yaml.safe_load((REPO / "tests" / "e2e" / "tiny_scene.yaml").read_text())
    scene.update(seed=12, season="winter", time_of_day=12.0)
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    flight = tmp_path / "flight"
    r = subprocess.run([*LI, "synth", str(tmp_path / "scene.yaml"), "--out", str(flight)], capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = _run(flight, tmp_path / "out", tmp_path / "cache", "--until", "polarity")
    d = rec["polarity"]
    assert d["polarity"] == "warm" and d["strength"] == "strong", d["reason"]
    assert d["evidence"]["seep_water_c"] > d["evidence"]["ground_p90_c"]
    # configs/winter.yaml stays an explicit override and agrees
    cfg = yaml.safe_load((REPO / "configs" / "winter.yaml").read_text())
    assert cfg["enhance"]["polarity"] == cfg["rank"]["polarity"] == "warm"


def _without_lidar(src: Path, dst: Path) -> Path:
    """A copy of a simulated flight without its lidar/ folder (a thermal + RGB payload)."""
    import shutil

    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("lidar"))
    return dst


def test_sample_flight_without_lidar_decides_from_the_thermal_frames_and_says_so(tmp_path):
    import numpy as np

    flight = _without_lidar(REPO / "sample_data", tmp_path / "flight")
    h = float(np.median(np.load(flight / "truth" / "dtm.npy")))
    rec = _run(flight, tmp_path / "out", tmp_path / "cache", "--until", "polarity",
               "--set", f"lidar.flat_ground_h_m={h}")
    assert rec["lidar"]["surface"] == "flat"
    d = rec["polarity"]
    # summer, the strip over the land side: no water body in view, no frozen ground; the compact anomalies
    assert d["polarity"] == "cold" and d["basis"] == "compact_anomalies", d["reason"]
    tw = d["evidence"]["thermal_water"]
    # the v2 render's smooth patches (asphalt, a well cover) pass the texture test in some frames, but no tail of
    # theirs is strong enough to decide (>= 1 % of the body beyond k sigma): the decision does not rest on them
    assert d["evidence"]["water_source"] == "thermal_texture"
    assert tw["frames_with_body"] == 0 or max(tw["f_cold"], tw["f_warm"]) < tw["thresholds"]["min_tail_share"], tw
    assert tw["radiometric"] and tw["ground_median"] > 20.0
    assert "no LiDAR" in rec["stages"]["polarity"]["summary"]


@pytest.mark.slow
def test_tiny_winter_flight_without_lidar_decides_warm_from_frozen_ground(tmp_path):
    import numpy as np

    scene = yaml.safe_load((REPO / "tests" / "e2e" / "tiny_scene.yaml").read_text())
    scene.update(seed=12, season="winter", time_of_day=12.0)
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    r = subprocess.run([*LI, "synth", str(tmp_path / "scene.yaml"), "--out", str(tmp_path / "full")],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    flight = _without_lidar(tmp_path / "full", tmp_path / "flight")
    h = float(np.median(np.load(flight / "truth" / "dtm.npy")))
    rec = _run(flight, tmp_path / "out", tmp_path / "cache", "--until", "polarity",
               "--set", f"lidar.flat_ground_h_m={h}")
    d = rec["polarity"]
    assert d["polarity"] == "warm" and d["basis"] == "frozen_ground", d["reason"]
    assert d["evidence"]["thermal_water"]["ground_median"] < -2.0


@pytest.mark.shared
def test_devils_river_subset_without_lidar_decides_warm_from_the_thermal_water_body(tmp_path, load_benchmark):
    """12 real frames (20-31) of the Devils River (winter, non-radiometric, no LiDAR): base.yaml
    alone (polarity auto) decides warm from the river's own warm tail (the groundwater plume)."""
    dv = load_benchmark("devils_river_flight")
    if not (dv.dataset_dir() / "devils_cameras.txt").is_file():
        pytest.skip(f"shared dataset absent: {dv.dataset_dir()}")
    flight = tmp_path / "flight"
    dv.build(flight, n_frames=12, first=20)
    rec = _run(flight, tmp_path / "out", tmp_path / "cache", "--until", "polarity",
               "--set", "lidar.flat_ground_h_m=300")
    d = rec["polarity"]
    assert d["polarity"] == "warm" and d["basis"] == "thermal_water" and d["strength"] == "strong", d["reason"]
    tw = d["evidence"]["thermal_water"]
    assert not tw["radiometric"] and tw["frames_with_body"] >= 8
    assert tw["f_warm"] > 2 * tw["f_cold"] and tw["f_warm"] > 0.02
