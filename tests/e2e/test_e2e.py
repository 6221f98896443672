"""End to end: simulate a tiny flight, run the multilevel pipeline, judge it with `evaluate`,
rerun with an export-only change (every upstream stage a cache hit)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"


def li(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", *map(str, args)], capture_output=True, text=True,
                       timeout=900)
    if check and r.returncode != 0:
        raise AssertionError(f"levee-inspect {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return r


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, tiny_flight):
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing (make train-dnanet)")
    root = tmp_path_factory.mktemp("e2e")
    flight = tiny_flight
    out = root / "out"
    cache = root / "cache"
    r = li("run", flight, "-c", REPO / "configs" / "base.yaml", "--out", out, "--cache-dir", cache, "--no-progress")
    return flight, out, cache, r


def test_outputs_and_evaluate_figures(tiny_run):
    flight, out, _cache, _ = tiny_run
    for name in ("hazards.kmz", "hazards.kml", "hazards.geojson", "hazards.csv", "report.html", "run.json"):
        assert (out / name).is_file(), name
    rec = json.loads((out / "run.json").read_text())
    n_thermal = len(list((flight / "thermal").iterdir()))
    ing = rec["stages"]["ingest"]
    assert ing["frames_total"] + len([s for s in rec["skipped"] if s.get("camera") == "thermal"]) == n_thermal
    r = li("evaluate", out, "--truth", flight / "truth", "--json")
    ev = json.loads(r.stdout.strip().splitlines()[-1])
    # a tiny flight has few hazards: every one must be found, and found where it is
    assert ev["n_truth_hazards"] >= 1
    assert ev["recall"] >= 0.75, ev
    assert ev["precision"] >= 0.5, ev
    # every area point lies on (inside) the object it reports; the centroid of an extended seep
    # or backflow can be a metre or two from the part the camera segmented
    assert ev["geo_err_to_polygon_median_m"] <= 0.05, ev
    assert ev["geo_err_median_m"] <= 2.0, ev
    assert ev["funnel"]["areas"] <= ev["funnel"]["detections"]


def test_export_only_change_reruns_export_only(tiny_run):
    flight, out, cache, _ = tiny_run
    out2 = out.parent / "out2"
    li("run", flight, "-c", REPO / "configs" / "base.yaml", "--out", out2, "--cache-dir", cache, "--no-progress",
       "--set", "export.title=second run")
    rec = json.loads((out2 / "run.json").read_text())
    assert {sid: s["cache"] for sid, s in rec["stages"].items() if sid != "export"} == {
        sid: "hit" for sid in rec["stages"] if sid != "export"}
    assert rec["stages"]["export"]["cache"] == "miss"
    a = json.loads((out / "hazards.geojson").read_text())
    b = json.loads((out2 / "hazards.geojson").read_text())
    assert a == b
