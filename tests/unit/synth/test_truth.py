"""The truth is consistent with the files: masks, poses, time offsets, formats."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
import tifffile
import yaml

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import CameraPose, Mounting


def _rows(p):
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def test_folder_layout_and_formats(tiny_flight):
    out, info = tiny_flight
    fy = yaml.safe_load((out / "flight.yaml").read_text())
    assert fy["rig"] == "aa450_vuepro" and fy["crs"] == "EPSG:32652" and fy["time_system"] == "gps"
    assert fy["thermal_format"] == "flir_tiff"
    # reduced RGB: intrinsics scaled (focal unchanged, pixel size / rgb_scale)
    ov = fy["overrides"]["rgb"]
    assert ov["width"] == round(6252 * 0.08) and ov["height"] == round(4168 * 0.08)
    assert ov["pixel_um"] == pytest.approx(3.74 / 0.08, rel=1e-6)
    assert "thermal" not in fy.get("overrides", {})  # the true misalignment is NOT disclosed
    tifs = sorted((out / "thermal").glob("*.tif"))
    assert len(tifs) == info["thermal_frames"] >= 5
    with tifffile.TiffFile(tifs[0]) as tf:
        page = tf.pages[0]
        a = page.asarray()
        assert a.dtype == np.uint16 and a.shape == (512, 640)
        assert page.tags["Make"].value == "FLIR" and page.tags["Model"].value == "Vue Pro R 640"
        d = json.loads(page.tags["ImageDescription"].value)
        assert d["radiometric"] == {"scale": 0.04, "offset_c": -273.15} and d["simulated"] is True
        assert page.tags["DateTime"].value.startswith("2023:07:24 ")
    t_c = a * 0.04 - 273.15
    assert 5.0 < np.median(t_c) < 60.0  # a summer morning scene
    import piexif

    j = sorted((out / "rgb").glob("*.jpg"))[0]
    ex = piexif.load(str(j))
    assert ex["Exif"][piexif.ExifIFD.DateTimeOriginal].startswith(b"2023:07:24 ")
    assert len(ex["Exif"][piexif.ExifIFD.SubSecTimeOriginal]) == 3
    assert piexif.GPSIFD.GPSLatitude in ex["GPS"]
    img = cv2.imread(str(j))
    assert img.shape[:2] == (ov["height"], ov["width"])
    pos = _rows(out / "pos" / "trajectory.csv")
    t = np.array([float(r["gps_time_s"]) for r in pos])
    assert np.median(np.diff(t)) <= 0.1  # >= 10 Hz
    assert abs(float(pos[0]["lat_deg"]) - 45.85) < 0.01


def test_time_offsets_match_scene(tiny_flight, tiny_cfg):
    out, _ = tiny_flight
    trig = _rows(out / "events" / "triggers.csv")
    t_of = {(r["camera"], r["file"]): float(r["gps_time_s"]) for r in trig}
    frames = _rows(out / "truth" / "frames.csv")
    lo, hi = tiny_cfg.nuc_delay_s
    n_nuc = 0
    for k, r in enumerate(frames):
        dt_logged = t_of[("thermal", r["file"])] - t_of[("rgb", r["rgb_file"])]
        assert dt_logged == pytest.approx(float(r["delta_t_logged_s"]), abs=2e-4)
        nuc = (k % tiny_cfg.nuc_interval_frames) == tiny_cfg.nuc_interval_frames - 1
        assert int(r["nuc_delayed"]) == int(nuc)
        extra = dt_logged - tiny_cfg.trigger_baseline_s
        if nuc:
            n_nuc += 1
            assert lo - 0.02 <= extra <= hi + 0.02
        else:
            assert abs(extra) < 0.02
        # true exposure differs from the logged time by the tagging jitter only
        assert abs(float(r["t_exposure_true_s"]) - float(r["t_trigger_logged_s"])) < 0.02
    assert n_nuc >= 1


def _load_truth_pose(out, row, rig_mount_th):
    ext = yaml.safe_load((out / "truth" / "extrinsics.yaml").read_text())
    m = Mounting(lever_arm_m=tuple(rig_mount_th["lever_arm_m"]), boresight_deg=tuple(ext["thermal_boresight_true_deg"]))
    imu = np.array([float(row["imu_x_m"]), float(row["imu_y_m"]), float(row["imu_z_m"])])
    return CameraPose.from_pos(imu, float(row["roll_deg"]), float(row["pitch_deg"]), float(row["yaw_deg"]), m)


def test_hazard_polygon_projects_onto_its_mask(tiny_flight):
    """Independent path: truth polygon (WGS84) -> CRS -> DSM height -> camera.project -> fillPoly,
    against the mask the renderer made by ray casting."""
    from pyproj import Transformer

    out, _ = tiny_flight
    from pathlib import Path

    rig = yaml.safe_load((Path(__file__).resolve().parents[3] / "configs" / "rigs" / "aa450_vuepro.yaml").read_text())
    cam = CameraModel.from_dict(rig["thermal"])
    fw = Transformer.from_crs("EPSG:4326", "EPSG:32652", always_xy=True)
    gj = json.loads((out / "truth" / "hazards.geojson").read_text())
    hz = [f for f in gj["features"] if f["properties"]["is_hazard"]]
    assert {f["properties"]["class"] for f in hz} >= {"seepage", "piping", "leakage"} or len(hz) >= 3
    dsm = np.load(out / "truth" / "dsm.npy")
    g = json.loads((out / "truth" / "dsm.json").read_text())

    def z_at(x, y):
        c = np.clip(np.round((x - g["x0_m"]) / g["res_m"]).astype(int), 0, dsm.shape[1] - 1)
        r = np.clip(np.round((g["y0_m"] - y) / g["res_m"]).astype(int), 0, dsm.shape[0] - 1)
        return dsm[r, c]

    checked = 0
    for row in _rows(out / "truth" / "frames.csv"):
        pose = _load_truth_pose(out, row, rig["thermal"]["mounting"])
        mask = cv2.imread(str(out / "truth" / "masks" / (row["file"][:-4] + ".png")), 0) > 0
        proj = np.zeros(mask.shape, np.uint8)
        for f in hz:
            lon, lat = np.array(f["geometry"]["coordinates"][0]).T
            x, y = fw.transform(lon, lat)
            P = np.stack([x, y, z_at(np.asarray(x), np.asarray(y))], axis=1)
            uv, front = cam.project(pose.world_to_cam(P))
            if front.all():
                cv2.fillPoly(proj, [np.round(uv * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        proj = proj > 0
        if proj.sum() < 300:
            continue
        # thin trickles are 1-3 px wide, so compare with a 1 px tolerance band both ways
        k = np.ones((3, 3), np.uint8)
        near_proj = cv2.dilate(proj.astype(np.uint8), k) > 0
        near_mask = cv2.dilate(mask.astype(np.uint8), k) > 0
        precision = (mask & near_proj).sum() / max(mask.sum(), 1)
        recall = (proj & near_mask).sum() / proj.sum()
        assert precision > 0.9 and recall > 0.9, (row["file"], precision, recall)
        checked += 1
    assert checked >= 2


def test_truth_extrinsics_homography_matches_boresight(tiny_flight, tiny_cfg):
    out, _ = tiny_flight
    ext = yaml.safe_load((out / "truth" / "extrinsics.yaml").read_text())
    H = np.array(ext["H_thermal_to_rgb"])
    Hn = np.array(ext["H_thermal_to_rgb_nominal"])
    c = np.array([319.5, 255.5, 1.0])
    a = H @ c
    b = Hn @ c
    # thermal px -> rgb px scale at 30 m: (17/19) / (3.74/16) ~ 3.83 RGB px per thermal px
    shift_rgb = (a[:2] / a[2]) - (b[:2] / b[2])
    s = (17.0 / 19.0) / (3.74 / 16.0)
    du, dv = tiny_cfg.extrinsic_offset_px
    assert shift_rgb == pytest.approx([-du * s, -dv * s], abs=0.5 * s)
    # a rotation of extrinsic_yaw_deg between the two images
    def img(Hm, u, v):
        q = Hm @ np.array([u, v, 1.0])
        return q[:2] / q[2]

    seg = img(H, 519.5, 255.5) - img(H, 119.5, 255.5)
    seg_n = img(Hn, 519.5, 255.5) - img(Hn, 119.5, 255.5)
    ang = np.degrees(np.arctan2(seg[1], seg[0]) - np.arctan2(seg_n[1], seg_n[0]))
    assert abs(abs(ang) - tiny_cfg.extrinsic_yaw_deg) < 0.03


def test_pos_and_truth_agree_and_nuc_delay_moves_the_camera(tiny_flight, tiny_cfg):
    """POS interpolated at the logged thermal time finds the true exposure position; at the
    nominal time (RGB + baseline) it is off by nuc_extra * speed: the error eq. (4) removes."""
    from pyproj import Transformer

    out, _ = tiny_flight
    pos = _rows(out / "pos" / "trajectory.csv")
    t = np.array([float(r["gps_time_s"]) for r in pos])
    fw = Transformer.from_crs("EPSG:4326", "EPSG:32652", always_xy=True)
    x, y = fw.transform(np.array([float(r["lon_deg"]) for r in pos]), np.array([float(r["lat_deg"]) for r in pos]))
    seen_nuc = 0
    for r in _rows(out / "truth" / "frames.csv"):
        true_xy = np.array([float(r["imu_x_m"]), float(r["imu_y_m"])])
        t_log = float(r["t_trigger_logged_s"])
        at_log = np.array([np.interp(t_log, t, x), np.interp(t_log, t, y)])
        assert np.linalg.norm(at_log - true_xy) < 0.08  # 2 cm POS noise + a few ms of tag jitter
        t_nom = float(r["t_rgb_s"]) + tiny_cfg.trigger_baseline_s
        at_nom = np.array([np.interp(t_nom, t, x), np.interp(t_nom, t, y)])
        shift = np.linalg.norm(at_nom - true_xy)
        expect = float(r["nuc_extra_s"]) * float(r["speed_mps"])
        assert shift == pytest.approx(expect, abs=0.08)
        if int(r["nuc_delayed"]):
            seen_nuc += 1
            assert shift > 0.3 * 3 * 0.5  # > 0.45 m: tens of thermal pixels at 30 m
    assert seen_nuc >= 1
