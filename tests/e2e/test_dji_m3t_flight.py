"""A DJI M3T flight folder end to end: thermal *_T.JPG (8-bit AGC) + RGB *_W.JPG with DJI XMP
and EXIF GPS poses, no lidar/, no POS, no trigger log (levee_inspect.synth.writer_dji).
The poses ingest reads from the XMP must be the simulator's true poses, and the pipeline must find
the hazards in view, where they are."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"

# the tiny e2e scene (tests/e2e/tiny_scene.yaml, seed 11) flown as an M3T: 20 m (thermal GSD 2.6 cm, the
# shipped DNA-Net's), RGB at 0.35 of the 12 MP wide camera, a small factory thermal/wide misalignment,
# and 10 hazards instead of 4 (the M3T's 17 m swath at 20 m sees 6 of them; with 4, only 2)
DJI_SCENE = {"altitude_m": 20.0, "rgb_scale": 0.35, "extrinsic_yaw_deg": 0.3, "extrinsic_offset_px": [2.0, -1.0],
             "n_hazards": 10}


def li(*args):
    return subprocess.run([sys.executable, "-m", "levee_inspect.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=900)


@pytest.fixture(scope="module")
def m3t_flight(tmp_path_factory):
    from levee_inspect.synth.scene import scene_from_dict
    from levee_inspect.synth.writer_dji import write_dji_flight

    base = yaml.safe_load((Path(__file__).with_name("tiny_scene.yaml")).read_text())
    cfg = scene_from_dict({**base, **DJI_SCENE})
    flight = tmp_path_factory.mktemp("m3t") / "flight"
    info = write_dji_flight(cfg, flight, agc="frame")  # DJI's default look: per-frame AGC
    assert info["thermal_frames"] >= 5
    return flight


def _truth_rows(flight: Path) -> dict[str, dict]:
    with open(flight / "truth" / "frames.csv", newline="") as fh:
        return {Path(r["file"]).stem: r for r in csv.DictReader(fh)}


def _angle_deg(Ra, Rb) -> float:
    c = (np.trace(np.asarray(Ra).T @ np.asarray(Rb)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def test_the_folder_is_an_m3t_folder(m3t_flight):
    assert not (m3t_flight / "lidar").exists() and not (m3t_flight / "pos").exists()
    assert not (m3t_flight / "events").exists()
    th = sorted(p.name for p in (m3t_flight / "thermal").iterdir())
    rgb = sorted(p.name for p in (m3t_flight / "rgb").iterdir())
    assert all(n.endswith("_T.JPG") for n in th) and [n[:-6] for n in th] == [n[:-6] for n in rgb]


def test_xmp_poses_are_the_simulators_true_poses(m3t_flight):
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.io.dji_flight import build_dji_frame_table
    from levee_inspect.io.flight import load_flight

    fl = load_flight(m3t_flight)
    rows, skipped, meta = build_dji_frame_table(fl)
    truth = _truth_rows(m3t_flight)
    assert not skipped and len(rows) == len(truth)
    ext = yaml.safe_load((m3t_flight / "truth" / "extrinsics.yaml").read_text())
    m_true = Mounting(fl.thermal_mount.lever_arm_m, tuple(ext["thermal_boresight_true_deg"]))
    errs_m, errs_rgb_deg, errs_nom_deg, errs_true_deg, errs_g = [], [], [], [], []
    for r in rows:
        t = truth[r["stem"]]
        cam = np.array([float(t["cam_x_m"]), float(t["cam_y_m"]), float(t["cam_z_m"])])
        rcam = np.array([float(t["rgb_cam_x_m"]), float(t["rgb_cam_y_m"]), float(t["rgb_cam_z_m"])])
        errs_m += [np.linalg.norm(np.array(r["center_w"]) - cam), np.linalg.norm(np.array(r["rgb_center_w"]) - rcam)]
        imu = np.array([float(t["imu_x_m"]), float(t["imu_y_m"]), float(t["imu_z_m"])])
        rpy = (float(t["roll_deg"]), float(t["pitch_deg"]), float(t["yaw_deg"]))
        errs_rgb_deg.append(_angle_deg(r["rgb_R_wc"], CameraPose.from_pos(imu, *rpy, fl.rgb_mount).R_wc))
        errs_nom_deg.append(_angle_deg(r["R_wc"], CameraPose.from_pos(imu, *rpy, fl.thermal_mount).R_wc))
        errs_true_deg.append(_angle_deg(r["R_wc"], CameraPose.from_pos(imu, *rpy, m_true).R_wc))
        errs_g.append(max(abs(a - float(t[k])) for a, k in zip(
            r["gimbal_rpy_deg"], ("gimbal_roll_deg", "gimbal_pitch_deg", "gimbal_yaw_deg"), strict=True)))
        assert r["t_tir_s"] == pytest.approx(float(t["t_posix_s"]), abs=1e-5) and r["delta_t_s"] == 0.0
        assert r["rel_alt_m"] == pytest.approx(float(t["rel_alt_m"]), abs=1e-3)
    # positions: EXIF GPS rationals (1e-6") and AbsoluteAltitude (mm) -> millimetres
    assert max(errs_m) < 0.005, errs_m
    # orientations: the XMP's angles are the ones the simulator rendered with
    assert max(errs_g) < 1e-9 and max(errs_rgb_deg) < 1e-4 and max(errs_nom_deg) < 1e-4
    # the thermal camera's factory misalignment is not in the XMP: extrinsics has to find it
    assert 0.25 < min(errs_true_deg) and max(errs_true_deg) < 0.6
    t0 = next(iter(truth.values()))
    assert meta["takeoff_h_m"] == pytest.approx(float(t0["abs_alt_m"]) - float(t0["rel_alt_m"]), abs=1e-3)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("m3t_cache")  # shared: the second run reuses the frame stages


@pytest.mark.slow
def test_pipeline_finds_the_hazards_in_view_on_a_dem(m3t_flight, tmp_path, cache_dir):
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing")
    sys.path.insert(0, str(Path(__file__).parent))
    from test_payloads import write_truth_dem

    dem = write_truth_dem(m3t_flight, tmp_path / "dem.tif")
    out = tmp_path / "o"
    r = li("run", m3t_flight, "-c", REPO / "configs" / "base.yaml", "--dem", dem, "--out", out,
           "--cache-dir", cache_dir, "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    assert rec["ingest"]["layout"] == "dji_xmp" and rec["ingest"]["n_pairs"] == len(_truth_rows(m3t_flight))
    assert rec["ingest"]["time_sources"] == {"xmp UTCAtExposure": rec["ingest"]["n_pairs"]}
    assert rec["lidar"]["surface"] == "dem" and rec["rank"]["evidence"].startswith("thermal only")
    assert rec["rank"]["units"] == "relative"
    ev = json.loads(li("evaluate", out, "--truth", m3t_flight / "truth", "--json").stdout.strip().splitlines()[-1])
    assert ev["n_truth_hazards"] >= 5, ev  # hazards in view
    assert ev["recall"] >= 0.75, ev
    # located where they are: the median area point on its hazard's polygon; from the polygon's centroid
    # within a few metres (hazards are metres across: simulator v1 gave 0.17 m median / 1.65 m p95, v2
    # 1.15 m / 2.77 m)
    assert ev["geo_err_to_polygon_median_m"] <= 0.05, ev
    assert ev["geo_err_median_m"] <= 2.0 and ev["geo_err_p95_m"] <= 4.0, ev


@pytest.mark.slow
def test_pipeline_without_a_dem_uses_flat_ground_at_the_xmp_takeoff_height(m3t_flight, tmp_path, cache_dir):
    """The M3T user without LiDAR or DEM: flat ground at AbsoluteAltitude - RelativeAltitude (here the
    levee toe, which the flight line covers, is flat within a few decimetres)."""
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing")
    out = tmp_path / "o"
    r = li("run", m3t_flight, "-c", REPO / "configs" / "base.yaml", "--out", out, "--cache-dir", cache_dir,
           "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    t0 = next(iter(_truth_rows(m3t_flight).values()))
    assert rec["lidar"]["surface"] == "flat"
    assert rec["lidar"]["ground_h_m"] == pytest.approx(float(t0["abs_alt_m"]) - float(t0["rel_alt_m"]), abs=1e-3)
    assert "take-off height" in rec["lidar"]["warning"]
    ev = json.loads(li("evaluate", out, "--truth", m3t_flight / "truth", "--json").stdout.strip().splitlines()[-1])
    assert ev["recall"] >= 0.75, ev
    assert ev["geo_err_to_polygon_median_m"] <= 0.05, ev
    assert ev["geo_err_median_m"] <= 2.0 and ev["geo_err_p95_m"] <= 4.0, ev
