"""The Devils River flight (real, non-radiometric FLIR Vue Pro 640 raw counts, thermal-only, no
LiDAR): benchmarks/devils_river_flight.py builds a flight folder of 12 frames; levee_inspect's own
poses put each frame where the Photoscan camera is; ingest + lidar (flat water surface) + enhance run
through it and nothing labels the relative counts in deg C."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def dv(load_benchmark):
    mod = load_benchmark("devils_river_flight")
    if not (mod.dataset_dir() / "devils_cameras.txt").is_file():
        pytest.skip(f"shared dataset absent: {mod.dataset_dir()}")
    return mod


@pytest.fixture(scope="module")
def flight(dv, tmp_path_factory):
    out = tmp_path_factory.mktemp("devils") / "flight"
    summary = dv.build(out, n_frames=12, first=20)
    return out, summary


def test_photoscan_rotation_convention_matches_the_image_motion(dv):
    """The reading of devils_cameras.txt (photogrammetric world -> camera, here turned into OpenCV) is
    the one under which the image content moves the way the cameras do: a point on the water plane
    seen at the centre of frame k is predicted in frame k+1 where phase correlation finds it."""
    import cv2
    import tifffile

    cams = dv.read_cameras(dv.dataset_dir() / "devils_cameras.txt")
    R_EL, c0, _ = dv.levelling(cams)
    up = R_EL[2]
    f_px = dv.FOCAL_MM / dv.PIXEL_UM * 1000.0
    files = sorted((dv.dataset_dir() / "tiff_bias_removed").glob("*.tiff"))[16:26]
    ims = np.array([tifffile.imread(f).astype(np.float32) for f in files])
    med = np.median(ims - ims.mean(axis=(1, 2), keepdims=True), axis=0)

    def norm(a):
        a = cv2.GaussianBlur(a - a.mean() - med, (0, 0), 1.5)
        lo, hi = np.percentile(a, [1, 99])
        return np.clip((a - lo) / (hi - lo), 0, 1).astype(np.float32)

    win = cv2.createHanningWindow((640, 512), cv2.CV_32F)
    errs, moved = [], []
    for a, b, ia, ib in zip(files[:-1], files[1:], ims[:-1], ims[1:], strict=True):
        (dx, dy), resp = cv2.phaseCorrelate(norm(ia), norm(ib), win)
        if resp < 0.08:
            continue
        Ca, Ra = cams[a.stem]
        Cb, Rb = cams[b.stem]
        d = Ra.T @ np.array([0.0, 0.0, 1.0])
        s = (-dv.HEIGHT_M - up @ (Ca - c0)) / (up @ d)
        xc = Rb @ (Ca + s * d - Cb)
        pred = f_px * xc[:2] / xc[2]
        errs.append(np.hypot(*(pred - [dx, dy])))
        moved.append(np.hypot(dx, dy))
    assert len(errs) >= 5
    assert np.median(moved) > 30  # the frames do move (tens of pixels in 2 s)
    assert np.median(errs) < 5.0, errs  # and the geometry predicts it to a few pixels


def test_builder_writes_a_thermal_only_raw_counts_flight(flight):
    out, s = flight
    from levee_inspect.io.flight import load_flight

    fl = load_flight(out)
    assert fl.thermal_format == "raw_counts_tiff"
    assert len(fl.thermal_files) == 12 and not fl.rgb_files and not fl.lidar_files
    assert fl.crs.is_projected
    assert fl.thermal_cam.width == 640 and fl.thermal_cam.height == 512
    t = np.loadtxt(out / "pos" / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.all(np.diff(t[:, 0]) > 0) and np.median(np.diff(t[:, 0])) <= 0.1 + 1e-9  # >= 10 Hz
    trig = (out / "events" / "triggers.csv").read_text().splitlines()
    assert trig[0] == "camera,file,gps_time_s" and len(trig) == 13
    # 20170209_110340 (CST) -> 17:03:40 UTC on Thursday + 18 leap seconds
    row = dict(zip(trig[0].split(","), trig[1].split(","), strict=True))
    hh, mm, ss = int(row["file"][9:11]), int(row["file"][11:13]), int(row["file"][13:15])
    assert float(row["gps_time_s"]) == pytest.approx(4 * 86400 + (hh + 6) * 3600 + mm * 60 + ss + 18)


def test_pipeline_poses_put_the_frames_where_the_photoscan_cameras_are(dv, flight):
    """levee_inspect's Trajectory + CameraPose of each frame against the Photoscan camera: the centre
    in metres (local frame distances between cameras preserved) and two water-plane points seen by
    consecutive Photoscan cameras, projected by the pipeline's poses to where Photoscan sees them."""
    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.io.flight import load_flight
    from levee_inspect.io.pos import Trajectory

    out, s = flight
    fl = load_flight(out)
    traj = Trajectory.from_csv(out / "pos" / "trajectory.csv", fl.crs)
    cams = dv.read_cameras(dv.dataset_dir() / "devils_cameras.txt")
    R_EL, c0, _ = dv.levelling(cams)
    up = R_EL[2]
    cam: CameraModel = fl.thermal_cam
    trig = [ln.split(",") for ln in (out / "events" / "triggers.csv").read_text().splitlines()[1:]]
    poses = [traj.camera_pose_at(float(t), fl.thermal_mount) for _, _, t in trig]
    stems = [Path(f).stem for _, f, _ in trig]
    # pairwise distances between the frames' centres: world (pipeline) == local (Photoscan)
    Cw = np.array([p.center_w for p in poses])
    Cl = np.array([cams[st][0] for st in stems])
    dw = np.linalg.norm(Cw[:, None] - Cw[None], axis=2)
    dl = np.linalg.norm(Cl[:, None] - Cl[None], axis=2)
    assert np.abs(dw - dl).max() < 0.01
    assert dl.max() > 5  # the subset spans metres
    # the height above the water surface (flat_ground_h_m = WATER_H_M) is the fitted one
    assert np.all(np.abs(Cw[:, 2] - dv.WATER_H_M - dv.HEIGHT_M) < 1.5)
    # a water-plane point seen by Photoscan camera k at pixel uv appears in camera k+1 at Photoscan's
    # own projection; the pipeline's pose of frame k+1 projects the same world point there
    uv = np.array([[100.0, 100.0], [540.0, 412.0], [320.0, 256.0]])
    worst = 0.0
    for k in range(len(stems) - 1):
        Ca, Ra = cams[stems[k]]
        Cb, Rb = cams[stems[k + 1]]
        d = Ra.T @ np.vstack([(uv[:, 0] - cam.cx) / cam.fx, (uv[:, 1] - cam.cy) / cam.fy, np.ones(3)])
        sc = -(dv.HEIGHT_M + up @ (Ca - c0)) / (up @ d)
        X_loc = Ca[:, None] + sc * d
        uv_ps, _ = cam.project(((Rb @ (X_loc - Cb[:, None])).T))
        # same point in the pipeline's world: a ray from frame k's pipeline pose onto z = WATER_H_M
        pa, pb = poses[k], poses[k + 1]
        dwld = pa.cam_to_world_dirs(cam.rays(uv))
        t = (dv.WATER_H_M - pa.center_w[2]) / dwld[:, 2]
        Xw = pa.center_w + t[:, None] * dwld
        uv_li, _ = cam.project(pb.world_to_cam(Xw))
        worst = max(worst, float(np.abs(uv_li - uv_ps).max()))
    # the builder levels the local frame: its water plane (parallel to the camera plane, HEIGHT_M
    # below it) is the pipeline's z = WATER_H_M, so the two agree to numerical precision
    assert worst < 0.05, worst


def test_ingest_lidar_enhance_run_and_no_deg_c_for_counts(dv, flight, tmp_path):
    out, _ = flight
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", "run", str(out), "-c", str(REPO / "configs" / "base.yaml"),
                        "-c", str(REPO / "configs" / "winter.yaml"), "--set", f"lidar.flat_ground_h_m={dv.WATER_H_M:g}",
                        "--until", "enhance", "--out", str(tmp_path / "o"), "--no-progress", "--executor", "serial",
                        "--cache-dir", str(tmp_path / "cache")], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    text = (tmp_path / "o" / "run.json").read_text()
    assert "flat ground at 300.00 m" in text
    ing = run["stages"]["ingest"] if "stages" in run else run
    assert "12" in json.dumps(ing)
    # every text artifact written so far: no deg C for the relative counts
    for p in (tmp_path / "o").rglob("*"):
        if p.is_file() and p.suffix in (".json", ".csv", ".txt", ".html", ".kml", ".md"):
            body = p.read_text(errors="replace").replace("not deg C", "")
            assert "°C" not in body and "deg C" not in body, p
