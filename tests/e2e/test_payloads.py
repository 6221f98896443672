"""The payloads people fly: a thermal + RGB flight without LiDAR (DJI M3T/M30T-like) runs on a
DEM given with --dem, or on flat ground at a stated height, and says so per area."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"


def li(*args):
    return subprocess.run([sys.executable, "-m", "levee_inspect.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=900)


def write_truth_dem(flight: Path, path: Path, crs: str | None = None) -> Path:
    """The simulator's truth DSM (truth/dsm.npy: pixel centres at x0 + col*res) as a GeoTIFF,
    reprojected into `crs` when given (any CRS must do)."""
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.warp import calculate_default_transform, reproject

    meta = json.loads((flight / "truth" / "dsm.json").read_text())
    dsm = np.load(flight / "truth" / "dsm.npy").astype(np.float32)
    res = meta["res_m"]
    tr = from_origin(meta["x0_m"] - res / 2, meta["y0_m"] + res / 2, res, res)
    prof = {"driver": "GTiff", "height": dsm.shape[0], "width": dsm.shape[1], "count": 1, "dtype": "float32",
            "crs": meta["crs"], "transform": tr, "nodata": -9999.0}
    if crs is None:
        with rasterio.open(path, "w", **prof) as dst:
            dst.write(dsm, 1)
        return path
    t2, w2, h2 = calculate_default_transform(meta["crs"], crs, dsm.shape[1], dsm.shape[0],
                                             *rasterio.transform.array_bounds(dsm.shape[0], dsm.shape[1], tr))
    out = np.full((h2, w2), -9999.0, np.float32)
    reproject(dsm, out, src_transform=tr, src_crs=meta["crs"], dst_transform=t2, dst_crs=crs, dst_nodata=-9999.0)
    with rasterio.open(path, "w", **dict(prof, crs=crs, transform=t2, width=w2, height=h2)) as dst:
        dst.write(out, 1)
    return path


@pytest.fixture(scope="module")
def no_lidar_flight(tmp_path_factory, tiny_flight):
    root = tmp_path_factory.mktemp("payloads")
    flight = root / "flight"
    shutil.copytree(tiny_flight, flight)
    shutil.rmtree(flight / "lidar")
    return flight


def test_without_lidar_or_dem_the_unknown_ground_is_a_one_line_error(no_lidar_flight, tmp_path):
    r = li("run", no_lidar_flight, "-c", REPO / "configs" / "base.yaml", "--out", tmp_path / "o",
           "--cache-dir", tmp_path / "c", "--no-progress", "--until", "lidar")
    assert r.returncode == 1, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "--dem" in lines[0] and "flat_ground_h_m" in lines[0]


def test_flat_ground_at_a_stated_height_is_used_with_a_warning(no_lidar_flight, tmp_path):
    ground = float(np.median(np.load(no_lidar_flight / "truth" / "dtm.npy")))
    out = tmp_path / "o"
    r = li("run", no_lidar_flight, "-c", REPO / "configs" / "base.yaml", "--out", out, "--cache-dir", tmp_path / "c",
           "--no-progress", "--until", "lidar", "--set", f"lidar.flat_ground_h_m={ground}")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    assert rec["lidar"]["surface"] == "flat" and abs(rec["lidar"]["ground_h_m"] - ground) < 1e-6
    assert "flat ground" in rec["lidar"]["warning"]


@pytest.mark.parametrize("dem_crs", [None, "EPSG:4326"])
def test_dem_in_any_crs_gives_areas_on_their_objects_ranked_on_thermal_evidence(no_lidar_flight, tmp_path, dem_crs):
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing")
    dem = write_truth_dem(no_lidar_flight, tmp_path / "dem.tif", dem_crs)
    out = tmp_path / "o"
    r = li("run", no_lidar_flight, "-c", REPO / "configs" / "base.yaml", "--dem", dem, "--out", out,
           "--cache-dir", tmp_path / "c", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    assert rec["lidar"]["surface"] == "dem"
    assert rec["rank"]["evidence"].startswith("thermal only")
    gj = json.loads((out / "hazards.geojson").read_text())
    pts = [f for f in gj["features"] if f["geometry"]["type"] == "Point"] or gj["features"]
    assert pts, "no area"
    assert all("LiDAR" in f["properties"]["extra"]["missing_evidence"] for f in pts)
    ev = json.loads(li("evaluate", out, "--truth", no_lidar_flight / "truth", "--json").stdout.strip().splitlines()[-1])
    # the DEM carries the ground: every listed point lies on its object when it matches one
    assert ev["geo_err_to_polygon_median_m"] <= 0.05, ev
    assert ev["recall"] >= 0.75, ev


def _drop_rgb(flight: Path) -> None:
    import csv

    shutil.rmtree(flight / "rgb")
    trig = flight / "events" / "triggers.csv"
    rows = list(csv.DictReader(trig.open()))
    with trig.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(r for r in rows if r["camera"] != "rgb")


@pytest.mark.parametrize("lidar", [True, False])
def test_thermal_only_payload_goes_through_the_thermal_pose(tiny_flight, tmp_path, lidar):
    """No RGB camera (and, second case, no LiDAR either: a thermal-only drone on a DEM): align
    and locate go through the thermal camera's own pose, chips come without RGB."""
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing")
    flight = tmp_path / "flight"
    shutil.copytree(tiny_flight, flight)
    _drop_rgb(flight)
    extra = []
    if not lidar:
        shutil.rmtree(flight / "lidar")
        extra = ["--dem", write_truth_dem(flight, tmp_path / "dem.tif")]
    out = tmp_path / "o"
    # the tiny flight is a simulator-v1 render: it runs with the v1 weights it was made for (configs/dnanet_v1.yaml;
    # with the default v2 weights the thermal-only case finds 1 of its 2 hazards in view: docs/dnanet.md)
    r = li("run", flight, "-c", REPO / "configs" / "base.yaml", "-c", REPO / "configs" / "dnanet_v1.yaml", *extra,
           "--out", out, "--cache-dir", tmp_path / "c", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    n_thermal = len(list((flight / "thermal").iterdir()))
    assert rec["stages"]["ingest"]["frames_total"] + len(
        [s for s in rec["skipped"] if s.get("camera") == "thermal"]) == n_thermal
    assert rec["stages"]["ingest"]["frames_total"] >= n_thermal - 2  # NUC-frozen duplicates may go
    assert rec["extrinsics"]["method"].startswith("none")
    chips = sorted(p.name for p in (out / "chips").iterdir())
    assert chips and not any("_rgb" in c for c in chips) and any("_thermal" in c for c in chips)
    ev = json.loads(li("evaluate", out, "--truth", flight / "truth", "--json").stdout.strip().splitlines()[-1])
    assert ev["recall"] >= 0.75, ev
    assert ev["geo_err_to_polygon_median_m"] <= 0.05, ev
