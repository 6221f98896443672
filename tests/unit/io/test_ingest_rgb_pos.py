"""RGB EXIF / reduced decode, POS trajectory interpolation and validation, trigger log."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from ingest_helpers import CRS, north_track, write_jpeg, write_pos

from levee_inspect.errors import FrameSkip, InputError
from levee_inspect.io.events import read_triggers
from levee_inspect.io.pos import Trajectory
from levee_inspect.io.rgb import choose_reduce, read_rgb, read_rgb_meta, read_rgb_time


# --- RGB ----------------------------------------------------------------------------------------
def test_rgb_time_and_gps(tmp_path):
    img = np.random.default_rng(0).integers(0, 255, (64, 96, 3), dtype=np.uint8)
    p = write_jpeg(tmp_path / "a.jpg", img, dto="2024:07:01 10:20:30", subsec="25", gps=(36.5, 129.25, 150.0))
    t = read_rgb_time(p)
    ref = dt.datetime(2024, 7, 1, 10, 20, 30, 250000, tzinfo=dt.timezone.utc).timestamp()
    assert t == pytest.approx(ref, abs=1e-6)
    m = read_rgb_meta(p)
    assert (m["width"], m["height"]) == (96, 64)
    assert m["gps"]["lat_deg"] == pytest.approx(36.5, abs=1e-6)
    assert m["gps"]["lon_deg"] == pytest.approx(129.25, abs=1e-6)
    assert m["gps"]["alt_m"] == pytest.approx(150.0)
    assert m["make"] == "CHC"


def test_rgb_without_exif_time(tmp_path):
    p = write_jpeg(tmp_path / "b.jpg", np.zeros((8, 8, 3), np.uint8), dto=None, subsec=None)
    assert read_rgb_time(p) is None
    assert read_rgb_meta(p)["capture_time"] is None


def test_choose_reduce():
    # RGB at 0.70 cm, thermal at 2.68 cm: 1/2 (1.4 cm) and 1/4 (2.8 cm > 2.68) -> 2
    assert choose_reduce(0.0070, 0.0268) == 2
    assert choose_reduce(0.0070, 0.0280) == 4
    assert choose_reduce(0.0030, 0.0268) == 8
    assert choose_reduce(0.05, 0.0268) == 1


def test_read_rgb_reduced(tmp_path):
    img = np.zeros((64, 96, 3), np.uint8)
    img[:, 48:] = (0, 0, 255)  # right half red (BGR)
    p = write_jpeg(tmp_path / "c.jpg", img)
    for r in (1, 2, 4, 8):
        bgr, meta = read_rgb(p, reduce=r)
        assert bgr.shape == (64 // r, 96 // r, 3) and bgr.dtype == np.uint8
        assert meta["reduce"] == r
        assert bgr[:, -1, 2].mean() > 200 and bgr[:, 0, 2].mean() < 50
    with pytest.raises(ValueError):
        read_rgb(p, reduce=3)


def test_rgb_bad_files(tmp_path):
    z = tmp_path / "zero.jpg"
    z.write_bytes(b"")
    with pytest.raises(FrameSkip, match="zero.jpg"):
        read_rgb_meta(z)
    noisy = np.random.default_rng(1).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    p = write_jpeg(tmp_path / "cut.jpg", noisy)
    p.write_bytes(p.read_bytes()[:-100])
    with pytest.raises(FrameSkip, match=r"cut\.jpg.*truncated"):
        read_rgb(p)


# --- POS ----------------------------------------------------------------------------------------
def _traj(tmp_path, yaw, t=None, **kw):
    t = np.arange(0.0, 10.0 + 1e-9, 0.1) if t is None else t
    lat, lon, h = north_track(t)
    z = np.zeros_like(t)
    p = write_pos(
        tmp_path / "pos.csv", t, lat, lon, h, z + kw.get("roll", 0.0), z, np.broadcast_to(yaw, t.shape)
    )
    return Trajectory.from_csv(p, CRS)


def test_position_linear_and_velocity(tmp_path):
    tr = _traj(tmp_path, 0.0)
    xyz0, *_ = tr.pose_at(0.0)
    xyz1, roll, pitch, yaw, vel = tr.pose_at(5.05)
    d = xyz1 - xyz0
    assert d[1] == pytest.approx(15.15, rel=2e-3)  # 3 m/s north (track built with 111 km / deg)
    assert abs(d[0]) < 0.1
    assert vel[1] == pytest.approx(3.0, rel=3e-3) and abs(vel[0]) < 0.05
    assert xyz1[2] == pytest.approx(130.0)
    # world = UTM 52N easting / northing of the WGS84 point
    from pyproj import Transformer

    e, n = Transformer.from_crs("EPSG:4326", CRS, always_xy=True).transform(129.0, 36.0)
    assert xyz0[0] == pytest.approx(e, abs=1e-6) and xyz0[1] == pytest.approx(n, abs=1e-6)


def test_slerp_across_yaw_wrap(tmp_path):
    t = np.array([0.0, 1.0, 2.0])
    lat, lon, h = north_track(t)
    z = np.zeros(3)
    p = write_pos(tmp_path / "w.csv", t, lat, lon, h, z, z, np.array([358.0, 2.0, 6.0]))
    tr = Trajectory.from_csv(p, CRS)
    _, _, _, yaw, _ = tr.pose_at(0.5)
    assert min(yaw, 360 - yaw) == pytest.approx(0.0, abs=1e-6)  # not 180
    _, _, _, yaw, _ = tr.pose_at(0.25)
    assert yaw == pytest.approx(359.0, abs=1e-6)
    _, _, _, yaw, _ = tr.pose_at(1.5)
    assert yaw == pytest.approx(4.0, abs=1e-6)


def test_slerp_attitude_combined(tmp_path):
    t = np.array([0.0, 1.0])
    lat, lon, h = north_track(t)
    p = write_pos(
        tmp_path / "a.csv",
        t,
        lat,
        lon,
        h,
        np.array([0.0, 4.0]),
        np.array([0.0, -2.0]),
        np.array([359.0, 1.0]),
    )
    tr = Trajectory.from_csv(p, CRS)
    _, roll, pitch, yaw, _ = tr.pose_at(0.5)
    assert roll == pytest.approx(2.0, abs=0.02) and pitch == pytest.approx(-1.0, abs=0.02)
    assert min(yaw, 360 - yaw) < 0.05


def test_pos_outside_and_gap(tmp_path):
    t = np.concatenate([np.arange(0.0, 5.0, 0.1), np.arange(8.0, 10.0, 0.1)])
    tr = _traj(tmp_path, 0.0, t=t)
    assert len(tr.gaps) == 1 and tr.gaps[0]["dt_s"] == pytest.approx(3.1)
    assert tr.gaps[0]["line"] == 52  # header is line 1, sample 50 (t=8.0) is line 52
    with pytest.raises(FrameSkip, match=r"pos\.csv.*inside a POS gap"):
        tr.pose_at(6.0)
    with pytest.raises(FrameSkip, match=r"pos\.csv.*outside the POS trajectory"):
        tr.pose_at(10.5)
    tr.pose_at(4.85)  # just before the gap is fine


def test_pos_duplicate_and_decreasing(tmp_path):
    t = np.array([0.0, 0.1, 0.1, 0.3, 0.2, 0.5])
    lat, lon, h = north_track(np.arange(6.0))
    z = np.zeros(6)
    p = write_pos(tmp_path / "bad.csv", t, lat, lon, h, z, z, z)
    with pytest.raises(InputError) as ei:
        Trajectory.from_csv(p, CRS)
    msg = ei.value.one_line()
    assert "bad.csv" in msg and "line 4 (duplicate" in msg and "line 6 (decreasing" in msg and "\n" not in msg


def test_pos_missing_column_and_missing_file(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("gps_time_s,lat_deg,lon_deg,h_m,roll_deg,pitch_deg\n0,36,129,100,0,0\n")
    with pytest.raises(InputError, match="x.csv.*yaw_deg"):
        Trajectory.from_csv(p, CRS)
    with pytest.raises(InputError, match="not found"):
        Trajectory.from_csv(tmp_path / "none.csv", CRS)
    p.write_text(
        "gps_time_s,lat_deg,lon_deg,h_m,roll_deg,pitch_deg,yaw_deg\n0,36,129,100,0,0,0\n1,36,abc,1,0,0,0\n"
    )
    with pytest.raises(InputError, match="line 3"):
        Trajectory.from_csv(p, CRS)


def test_camera_pose_at_uses_mounting(tmp_path):
    from levee_inspect.geometry.pose import Mounting

    tr = _traj(tmp_path, 90.0)  # heading east
    pose = tr.camera_pose_at(2.0, Mounting(lever_arm_m=(1.0, 0.0, 0.0)))
    xyz, *_ = tr.pose_at(2.0)
    np.testing.assert_allclose(pose.center_w - xyz, [1.0, 0.0, 0.0], atol=1e-9)  # 1 m forward = east
    # nadir camera: optical axis points down
    np.testing.assert_allclose(pose.R_wc[:, 2], [0, 0, -1], atol=1e-9)


# --- triggers -----------------------------------------------------------------------------------
def test_triggers_ok_and_bad(tmp_path):
    p = tmp_path / "triggers.csv"
    p.write_text("camera,file,gps_time_s\nthermal,a.tif,10.5\nrgb,b.jpg,10.45\n")
    tr = read_triggers(p)
    assert [(t.camera, t.file, t.gps_time_s, t.line) for t in tr] == [
        ("thermal", "a.tif", 10.5, 2),
        ("rgb", "b.jpg", 10.45, 3),
    ]
    p.write_text("camera,file,gps_time_s\nlidar,a.tif,1\n")
    with pytest.raises(InputError, match="triggers.csv: line 2: camera"):
        read_triggers(p)
    p.write_text("camera,file,gps_time_s\nthermal,a.tif,x\n")
    with pytest.raises(InputError, match="line 2"):
        read_triggers(p)
    p.write_text("camera,file,gps_time_s\nthermal,a.tif,1\nthermal,a.tif,2\n")
    with pytest.raises(InputError, match="line 3.*already triggered on line 2"):
        read_triggers(p)
    p.write_text("camera,gps_time_s\nthermal,1\n")
    with pytest.raises(InputError, match="file"):
        read_triggers(p)
