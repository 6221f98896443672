"""DJI XMP / EXIF poses (levee_inspect.io.dji_xmp) and the DJI flight folder's frame table
(levee_inspect.io.dji_flight): synthetic photos, and the real DJI samples' metadata where
../shared is present."""

from __future__ import annotations

import datetime as dt
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from levee_inspect.errors import FrameSkip
from levee_inspect.geometry.pose import CameraPose, Mounting
from levee_inspect.io import dji_xmp as dx
from levee_inspect.synth.writer import exif_dms

REPO = Path(__file__).resolve().parents[3]
SAMPLES = REPO.parent / "shared" / "datasets" / "thermal_rjpeg_samples" / "thermal_parser" / "images"


def needs_samples(fn):
    skip = pytest.mark.skipif(not SAMPLES.is_dir(), reason="../shared/datasets/thermal_rjpeg_samples absent")
    return pytest.mark.shared(skip(fn))



T0 = dt.datetime(2024, 5, 2, 3, 4, 5, 250000)


def make_photo(path: Path, lat=31.2, lon=121.5, abs_alt=52.0, rel_alt=30.0, gimbal=(0.0, -90.0, 45.0),
               flight=(1.0, -2.0, 44.0), t=T0, xmp=True, xmp_latlon=False, utc_tag=True, exif_gps=True,
               exif_offset=None, shape=(48, 64), drop=()) -> Path:
    """A small JPEG with EXIF (time, GPS) and DJI-style XMP, written by the project's own writer helpers."""
    import cv2
    import piexif

    img = np.full((*shape, 3), 128, np.uint8)
    img[: shape[0] // 2] = 90
    ok, buf = cv2.imencode(".jpg", img)
    assert ok


    ex = {"0th": {piexif.ImageIFD.Make: b"levee_inspect-sim", piexif.ImageIFD.Model: b"test"},
          "Exif": {piexif.ExifIFD.DateTimeOriginal: t.strftime("%Y:%m:%d %H:%M:%S").encode(),
                   piexif.ExifIFD.SubSecTimeOriginal: f"{t.microsecond // 1000:03d}".encode()}}
    if exif_offset:
        ex["Exif"][piexif.ExifIFD.OffsetTimeOriginal] = exif_offset.encode()
    if exif_gps:
        ex["GPS"] = {piexif.GPSIFD.GPSLatitudeRef: b"N" if lat >= 0 else b"S", piexif.GPSIFD.GPSLatitude: exif_dms(lat, 1_000_000),
                     piexif.GPSIFD.GPSLongitudeRef: b"E" if lon >= 0 else b"W", piexif.GPSIFD.GPSLongitude: exif_dms(lon, 1_000_000),
                     piexif.GPSIFD.GPSAltitudeRef: 0, piexif.GPSIFD.GPSAltitude: (int(abs_alt * 1000), 1000)}
    o = io.BytesIO()
    piexif.insert(piexif.dump(ex), buf.tobytes(), o)
    data = o.getvalue()
    if xmp:
        tags = dx.xmp_tags_for(lat, lon, abs_alt, rel_alt, gimbal, flight, (0.0, 0.0, 0.0),
                               t, "InfraredCamera", with_latlon=xmp_latlon)
        if not utc_tag:
            tags.pop("UTCAtExposure")
        for k in drop:
            tags.pop(k)
        data = dx.insert_app1(data, dx.XMP_HEADER + dx.dji_xmp_packet(tags, make="levee_inspect-sim", model="test"))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


# ------------------------------------------------------------------------------- the tags
def test_synthetic_xmp_reads_back_every_value(tmp_path):
    p = make_photo(tmp_path / "a_T.JPG", lat=-33.8567123, lon=151.2152967, abs_alt=61.234, rel_alt=40.5,
                   gimbal=(0.12, -87.5, -123.45), flight=(-1.5, 3.25, -120.0), xmp_latlon=True)
    m = dx.read_dji_meta(p)
    assert (m.lat_deg, m.lon_deg) == (pytest.approx(-33.8567123, abs=1e-9), pytest.approx(151.2152967, abs=1e-9))
    assert m.position_source.startswith("xmp")
    assert m.abs_alt_m == pytest.approx(61.234) and m.rel_alt_m == pytest.approx(40.5)
    assert m.takeoff_h_m == pytest.approx(20.734)
    assert (m.gimbal_roll_deg, m.gimbal_pitch_deg, m.gimbal_yaw_deg) == (0.12, -87.5, -123.45)
    assert (m.flight_roll_deg, m.flight_pitch_deg, m.flight_yaw_deg) == (-1.5, 3.25, -120.0)
    assert m.t_s == pytest.approx(T0.replace(tzinfo=dt.timezone.utc).timestamp(), abs=1e-6)
    assert m.time_source == "xmp UTCAtExposure"


def test_position_from_exif_gps_when_the_xmp_has_none_as_on_the_m3t(tmp_path):
    p = make_photo(tmp_path / "b_T.JPG", lat=22.6939917, lon=114.9658667)
    m = dx.read_dji_meta(p)
    assert m.position_source == "exif GPS"
    # 1e-6 arc-second rationals: well below a millimetre
    assert abs(m.lat_deg - 22.6939917) * 111e3 < 1e-3 and abs(m.lon_deg - 114.9658667) * 111e3 < 1e-3


def test_time_falls_back_to_exif_with_its_offset(tmp_path):
    p = make_photo(tmp_path / "c_T.JPG", utc_tag=False, exif_offset="+08:00")
    m = dx.read_dji_meta(p)
    assert m.time_source == "exif DateTimeOriginal"
    want = T0.replace(microsecond=250000, tzinfo=dt.timezone(dt.timedelta(hours=8))).timestamp()
    assert m.t_s == pytest.approx(want, abs=1e-3)


def test_tolerant_parse_of_the_xt_s_packet_and_element_values():
    # the XT S declares xmlns:DJI twice (not well-formed XML) and uses the DJI: prefix
    x = ('<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
         '<rdf:Description rdf:about="DJI Meta Data" xmlns:DJI="http://www.dji.com" xmlns:DJI="http://www.dji.com" '
         'DJI:AbsoluteAltitude="-29.44" DJI:GimbalPitchDegree="+19.90" DJI:GimbalYawDegree="+91.30">'
         '<DJI:RelativeAltitude>+37.70</DJI:RelativeAltitude><other:GimbalRollDegree>5</other:GimbalRollDegree>'
         '</rdf:Description></rdf:RDF></x:xmpmeta>')
    t = dx.parse_dji_tags(x)
    assert t["AbsoluteAltitude"] == "-29.44" and t["GimbalPitchDegree"] == "+19.90"
    assert t["RelativeAltitude"] == "+37.70"
    assert "GimbalRollDegree" not in t  # not a DJI namespace


@pytest.mark.parametrize("case,expect", [
    ({"xmp": False}, "no XMP metadata"),
    ({"drop": ("GimbalPitchDegree",)}, "lacks GimbalPitchDegree"),
    ({"exif_gps": False}, "no position"),
    ({"lat": 0.0, "lon": 0.0}, "no GNSS fix"),
])
def test_incomplete_metadata_is_a_frame_skip_with_the_reason(tmp_path, case, expect):
    p = make_photo(tmp_path / "d_T.JPG", **case)
    with pytest.raises(FrameSkip, match=expect) as ei:
        dx.read_dji_meta(p)
    assert str(p) in str(ei.value)
    assert not dx.has_dji_pose(p) or case.get("exif_gps") is False or case.get("lat") == 0.0


def test_not_a_jpeg_is_a_frame_skip(tmp_path):
    p = tmp_path / "x_T.JPG"
    p.write_bytes(b"II*\x00" + b"\x00" * 100)
    with pytest.raises(FrameSkip, match="not a JPEG"):
        dx.read_xmp_packet(p)
    assert not dx.has_dji_pose(p)


# ------------------------------------------------------------------------------- conventions
def test_nadir_gimbal_is_the_pos_nadir_pose_and_image_top_points_to_yaw():
    for yaw in (0.0, 37.0, 90.0, -135.0):
        g = dx.camera_pose_from_gimbal([1.0, 2.0, 3.0], 0.0, -90.0, yaw)
        p = CameraPose.from_pos(np.array([1.0, 2.0, 3.0]), 0.0, 0.0, yaw % 360.0)
        np.testing.assert_allclose(g.R_wc, p.R_wc, atol=1e-12)
        assert g.R_wc[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)  # optical axis down
        top = -g.R_wc[:, 1]  # image up (-y_cam) in the world
        assert top[:2] == pytest.approx([np.sin(np.radians(yaw)), np.cos(np.radians(yaw))], abs=1e-12)


def test_pitch_zero_looks_at_the_horizon_towards_yaw_and_pitch_tilts_forward():
    g = dx.camera_pose_from_gimbal([0, 0, 0], 0.0, 0.0, 90.0)
    assert g.R_wc[:, 2] == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)  # east, horizontal
    assert g.R_wc[:, 1] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)  # image down = world down
    g = dx.camera_pose_from_gimbal([0, 0, 0], 0.0, -60.0, 0.0)
    ax = g.R_wc[:, 2]
    assert np.degrees(np.arctan2(-ax[2], ax[1])) == pytest.approx(60.0)  # 60 deg below the horizon, north


def test_mounting_is_applied_in_the_gimbal_nadir_body():
    m = Mounting(lever_arm_m=(0.1, 0.0, 0.0), boresight_deg=(0.0, 0.0, 2.0))
    g = dx.camera_pose_from_gimbal([0, 0, 10], 0.0, -90.0, 90.0, m)
    assert g.center_w == pytest.approx([0.1, 0.0, 10.0], abs=1e-12)  # lever arm x = image top = yaw (east)
    p = CameraPose.from_pos(np.array([0, 0, 10.0]), 0.0, 0.0, 90.0, m)
    np.testing.assert_allclose(g.R_wc, p.R_wc, atol=1e-12)


def test_gimbal_angles_round_trip_also_at_gimbal_lock():
    rng = np.random.default_rng(3)
    for _ in range(200):
        r, p, y = rng.uniform(-30, 30), rng.uniform(-89.9, 30), rng.uniform(-179.9, 180)
        got = dx.gimbal_angles(dx.gimbal_body_rotation(r, p, y))
        assert got == pytest.approx((r, p, y), abs=1e-9)
    for y in (-179.0, 0.0, 45.5, 180.0):
        R = dx.gimbal_body_rotation(0.0, -90.0, y)
        r2, p2, y2 = dx.gimbal_angles(R)
        np.testing.assert_allclose(dx.gimbal_body_rotation(r2, p2, y2), R, atol=1e-9)
        assert (r2, p2) == pytest.approx((0.0, -90.0), abs=1e-6) and ((y2 - y + 180) % 360 - 180) == pytest.approx(0)


def test_utm_zone():
    assert dx.utm_crs_for(22.69, 114.97) == "EPSG:32650"
    assert dx.utm_crs_for(-33.86, 151.2) == "EPSG:32756"
    assert dx.utm_crs_for(40.56, -79.76) == "EPSG:32617"


# ------------------------------------------------------------------------------- the frame table
def _flight(tmp: Path, crs="EPSG:32651", extra_yaml=None) -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    fy = {"rig": "dji_m3t", "crs": crs, "thermal_format": "auto", **(extra_yaml or {})}
    (tmp / "flight.yaml").write_text(yaml.safe_dump(fy))
    return tmp


def _shots(root: Path, n=3, dt_s=2.0, rgb=True):
    """n shots 5 m apart going north, T + W pairs (same time), as the M3T names them."""
    from pyproj import Transformer

    tr = Transformer.from_crs("EPSG:32651", "EPSG:4326", always_xy=True)
    e0, n0 = 350000.0, 3450000.0
    for k in range(n):
        lon, lat = tr.transform(e0, n0 + 5.0 * k)
        t = T0 + dt.timedelta(seconds=dt_s * k)
        stem = f"DJI_{t.strftime('%Y%m%d%H%M%S')}_{k + 1:04d}"
        make_photo(root / "thermal" / f"{stem}_T.JPG", lat=lat, lon=lon, abs_alt=50.0 + k, rel_alt=30.0 + k,
                   gimbal=(0.0, -90.0, 0.0), t=t)
        if rgb:
            make_photo(root / "rgb" / f"{stem}_W.JPG", lat=lat, lon=lon, abs_alt=50.0 + k, rel_alt=30.0 + k,
                       gimbal=(0.0, -90.0, 0.0), t=t)
    return e0, n0


def test_frame_table_poses_pairing_velocity_and_skips(tmp_path):
    from levee_inspect.io.dji_flight import build_dji_frame_table, is_dji_layout
    from levee_inspect.io.flight import load_flight

    root = _flight(tmp_path)
    e0, n0 = _shots(root)
    make_photo(root / "thermal" / "DJI_20240502031000_0009_T.JPG", xmp=False)  # stripped by a photo tool
    make_photo(root / "rgb" / "DJI_20240502030405_0001_Z.JPG")  # the tele camera
    fl = load_flight(root)
    assert is_dji_layout(fl)
    rows, skipped, meta = build_dji_frame_table(fl)
    assert [r["stem"][-6:] for r in rows] == ["0001_T", "0002_T", "0003_T"]
    for k, r in enumerate(rows):
        assert r["center_w"] == pytest.approx([e0, n0 + 5.0 * k, 50.0 + k], abs=2e-3)
        assert r["rgb_file"] == r["stem"][:-2] + "_W.JPG" and r["delta_t_s"] == 0.0
        assert np.array(r["R_wc"])[:, 2] == pytest.approx([0, 0, -1], abs=1e-9)
        assert r["pose_source"] == "dji_xmp" and r["takeoff_h_m"] == pytest.approx(20.0)
    # 5 m north and 1 m up every 2 s
    assert rows[1]["velocity_w"] == pytest.approx([0.0, 2.5, 0.5], abs=2e-3)
    assert rows[1]["speed_mps"] == pytest.approx(2.5, abs=2e-3)
    why = {Path(s["file"]).name: s["reason"] for s in skipped}
    assert set(why) == {"DJI_20240502031000_0009_T.JPG", "DJI_20240502030405_0001_Z.JPG"}
    assert "no XMP metadata" in why["DJI_20240502031000_0009_T.JPG"]
    assert "zoom" in why["DJI_20240502030405_0001_Z.JPG"]
    assert meta["takeoff_h_m"] == pytest.approx(20.0) and meta["time_sources"] == {"xmp UTCAtExposure": 3}
    # z from a known take-off height instead of AbsoluteAltitude
    rows2, _, meta2 = build_dji_frame_table(fl, takeoff_h_m=5.0)
    assert [r["center_w"][2] for r in rows2] == pytest.approx([35.0, 36.0, 37.0])
    assert meta2["z_source"].startswith("ingest.dji_takeoff_h_m")


def test_thermal_only_and_unpaired_frames(tmp_path):
    from levee_inspect.io.dji_flight import build_dji_frame_table
    from levee_inspect.io.flight import load_flight

    root = _flight(tmp_path)
    _shots(root, n=2, rgb=False)
    rows, skipped, _ = build_dji_frame_table(load_flight(root))
    assert len(rows) == 2 and rows[0]["rgb_path"] is None and not skipped
    # an RGB photo 5 s away from every thermal frame: the thermal frames are unpaired, with the reason
    make_photo(root / "rgb" / "DJI_20240502030000_0100_W.JPG", t=T0 - dt.timedelta(seconds=5))
    rows, skipped, _ = build_dji_frame_table(load_flight(root))
    assert not rows
    assert all("no RGB partner within 1 s" in s["reason"] for s in skipped if s["camera"] == "thermal")
    assert sum(s["camera"] == "thermal" for s in skipped) == 2


def test_ingest_stage_on_a_dji_flight_writes_its_layout_or_says_no_frame_is_usable(tmp_path):
    """The stage's frame-table step on the DJI layout (the POS layout: tests/stages/test_ingest_stage.py)."""
    from levee_inspect.errors import InputError
    from levee_inspect.stages.ingest import Ingest, IngestConfig

    root = _flight(tmp_path / "f")
    _shots(root, n=2, rgb=False)
    (tmp_path / "o").mkdir()
    res = Ingest(IngestConfig()).run({"flight": root}, tmp_path / "o", {})
    assert res["summary"] == "2 of 2 thermal frames paired (DJI XMP poses)" and len(res["frames"]) == 2
    assert res["run_json"]["ingest"]["layout"] == "dji_xmp"
    info = json.loads((tmp_path / "o" / "flight.json").read_text())
    assert info["layout"] == "dji_xmp" and info["pos_gaps"] == [] and info["has_rgb"] is False
    assert info["pos_z_min_m"] == pytest.approx(20.0) and info["dji"]["takeoff_h_m"] == pytest.approx(20.0)
    assert info["crs"] == "EPSG:32651" and len(info["trajectory_xy"]) == 2
    # an RGB photo 5 s away from both thermal frames: none is usable, one line with the reasons
    make_photo(root / "rgb" / "DJI_20240502030000_0100_W.JPG", t=T0 - dt.timedelta(seconds=5))
    (tmp_path / "o2").mkdir()
    with pytest.raises(InputError) as e:
        Ingest(IngestConfig()).run({"flight": root}, tmp_path / "o2", {})
    msg = str(e.value)
    assert msg.startswith(f"{root}: no usable thermal frame in the DJI flight (3 file(s) skipped: ")
    assert "no RGB partner within 1 s" in msg and "\n" not in msg
    assert msg.endswith("(see the reasons (docs/ingest.md, DJI M3T flight folder))")
    assert not (tmp_path / "o2" / "frames.json").exists()


def test_a_pos_flight_is_not_a_dji_flight(tmp_path):
    from levee_inspect.io.dji_flight import is_dji_layout
    from levee_inspect.io.flight import load_flight

    root = _flight(tmp_path)
    _shots(root, n=1)
    (root / "pos").mkdir()
    (root / "pos" / "trajectory.csv").write_text("gps_time_s,lat_deg,lon_deg,h_m,roll_deg,pitch_deg,yaw_deg\n")
    assert not is_dji_layout(load_flight(root))


@pytest.mark.slow
def test_ingest_stage_records_the_layout_and_skips_in_run_json(tmp_path):
    root = _flight(tmp_path / "f")
    _shots(root)
    make_photo(root / "thermal" / "DJI_20240502031000_0009_T.JPG", xmp=False)
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", "run", str(root), "-c",
                        str(REPO / "configs" / "base.yaml"), "--out", str(out), "--cache-dir", str(tmp_path / "c"),
                        "--no-progress", "--until", "ingest"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())
    ing = rec["ingest"]
    assert ing["layout"] == "dji_xmp" and ing["n_pairs"] == 3 and ing["takeoff_h_m"] == pytest.approx(20.0)
    assert any("no XMP metadata" in s["reason"] for s in rec["skipped"])


# ------------------------------------------------------------------------------- real DJI files
def _exiftool_dump(path: Path) -> dict[str, str]:
    """{CamelCase tag: value} of an ExifTool text dump (UTF-16 with BOM, or UTF-8)."""
    raw = path.read_bytes()
    txt = raw.decode("utf-16") if raw[:2] in (b"\xff\xfe", b"\xfe\xff") else raw.decode("utf-8", "replace")
    out = {}
    for line in txt.splitlines():
        if ":" not in line:
            continue
        k, v = line.split(":", 1)
        out.setdefault(k.strip().replace(" ", ""), v.strip())
    return out


def _dms(s: str) -> float:
    import re

    d, m, sec, hemi = re.match(r"(\d+) deg (\d+)' ([\d.]+)\" ([NSEW])", s).groups()
    v = int(d) + int(m) / 60 + float(sec) / 3600
    return -v if hemi in "SW" else v


@needs_samples
@pytest.mark.parametrize("name", ["DJI_H20T", "DJI_XT2", "DJI_XTS"])
def test_real_dji_xmp_matches_the_exiftool_dump(name):
    jpg = next(SAMPLES.glob(name + ".jp*g"))
    dump = _exiftool_dump(SAMPLES / f"{name}.txt")
    m = dx.read_dji_meta(jpg)
    assert m.abs_alt_m == pytest.approx(float(dump["AbsoluteAltitude"]))
    assert m.rel_alt_m == pytest.approx(float(dump["RelativeAltitude"]))
    for ours, tag in ((m.gimbal_roll_deg, "GimbalRollDegree"), (m.gimbal_pitch_deg, "GimbalPitchDegree"),
                      (m.gimbal_yaw_deg, "GimbalYawDegree"), (m.flight_yaw_deg, "FlightYawDegree"),
                      (m.flight_pitch_deg, "FlightPitchDegree"), (m.flight_roll_deg, "FlightRollDegree")):
        assert ours == pytest.approx(float(dump[tag]), abs=1e-6), tag
    # ExifTool prints GPS to 0.01": 0.3 m
    assert m.lat_deg == pytest.approx(_dms(dump["GPSLatitude"]), abs=1e-5)
    assert m.lon_deg == pytest.approx(_dms(dump["GPSLongitude"]), abs=1e-5)
    t = dt.datetime.strptime(dump["Date/TimeOriginal"][:19], "%Y:%m:%d %H:%M:%S").replace(tzinfo=dt.timezone.utc)
    assert m.t_s == pytest.approx(t.timestamp(), abs=1.0)


@needs_samples
def test_real_h20t_xmp_position_agrees_with_its_exif_gps():
    from levee_inspect.io.rgb import read_rgb_meta

    jpg = SAMPLES / "DJI_H20T.jpg"
    m = dx.read_dji_meta(jpg)
    g = read_rgb_meta(jpg)["gps"]
    assert m.position_source.startswith("xmp")
    assert abs(m.lat_deg - g["lat_deg"]) * 111e3 < 0.05 and abs(m.lon_deg - g["lon_deg"]) * 85e3 < 0.05
    assert g["alt_m"] == pytest.approx(m.abs_alt_m, abs=0.01)


@needs_samples
def test_real_dji_files_without_xmp_are_skipped_with_the_reason():
    """The sample repository's per-model files (M3T, M30T, M4T, H20T, ...) carry no XMP packet."""
    files = sorted(SAMPLES.glob("*/DJI_000*_R.[Jj][Pp][Gg]"))
    assert len(files) == 13
    for jpg in files:
        assert not dx.has_dji_pose(jpg)
        with pytest.raises(FrameSkip, match="no XMP metadata"):
            dx.read_dji_meta(jpg)


@needs_samples
@pytest.mark.parametrize("shot", ["DJI_0001_R", "DJI_0002_R"])
def test_real_m3t_dump_through_the_same_tag_reader(shot):
    """The M3T JPEGs lost their XMP on the way into the sample repository, but its ExifTool dumps
    of them keep the tags: read through meta_from_tags, as from a packet."""
    model = "M3T"
    jpg = SAMPLES / model / f"{shot}.JPG"
    d = _exiftool_dump(SAMPLES / model / f"{shot}.txt")
    tags = {k: d[k] for k in ("AbsoluteAltitude", "RelativeAltitude", "GimbalRollDegree", "GimbalYawDegree",
                              "GimbalPitchDegree", "FlightRollDegree", "FlightYawDegree", "FlightPitchDegree",
                              "UTCAtExposure")}
    exif = {"gps": {"lat_deg": _dms(d["GPSLatitude"]), "lon_deg": _dms(d["GPSLongitude"]), "alt_m": None},
            "t_exif_s": None}
    m = dx.meta_from_tags(tags, exif, jpg)
    assert m.time_source == "xmp UTCAtExposure" and m.position_source == "exif GPS"
    utc = dt.datetime.strptime(d["UTCAtExposure"], "%Y:%m:%d %H:%M:%S.%f").replace(tzinfo=dt.timezone.utc)
    assert m.t_s == pytest.approx(utc.timestamp(), abs=1e-6)
    assert m.takeoff_h_m == pytest.approx(float(d["AbsoluteAltitude"]) - float(d["RelativeAltitude"]))
    if shot == "DJI_0001_R":
        assert (m.gimbal_pitch_deg, m.gimbal_yaw_deg, m.abs_alt_m) == (-6.9, -78.1, 94.182)
        # the real thermal camera's EXIF: the figures of configs/rigs/dji_m3t.yaml
        assert d["FocalLength"].startswith("9.1 mm") and (d["ExifImageWidth"], d["ExifImageHeight"]) == ("640", "512")
        rig = yaml.safe_load((REPO / "configs" / "rigs" / "dji_m3t.yaml").read_text())
        assert (rig["thermal"]["focal_mm"], rig["thermal"]["width"], rig["thermal"]["height"]) == (9.1, 640, 512)
        diag_mm = np.hypot(640, 512) * rig["thermal"]["pixel_um"] * 1e-3
        assert 43.27 / diag_mm == pytest.approx(float(d["ScaleFactorTo35mmEquivalent"]), abs=0.05)


@needs_samples
def test_a_real_dji_r_jpeg_in_a_dji_flight_folder(tmp_path):
    """The H20T sample keeps its XMP: as the one thermal frame of a DJI folder it gets its pose from
    the XMP and its kind (dji_rjpeg) from the radiometric segments."""
    import shutil

    from levee_inspect.io.dji_flight import build_dji_frame_table, is_dji_layout
    from levee_inspect.io.flight import load_flight

    root = _flight(tmp_path / "f", crs=dx.utm_crs_for(40.56, -79.76), extra_yaml={"thermal_format": "dji_rjpeg"})
    (root / "thermal").mkdir()
    shutil.copyfile(SAMPLES / "DJI_H20T.jpg", root / "thermal" / "DJI_0001_T.JPG")
    fl = load_flight(root)
    assert is_dji_layout(fl)
    rows, skipped, meta = build_dji_frame_table(fl)
    assert not skipped and len(rows) == 1
    r = rows[0]
    assert r["thermal_kind"] == "dji_rjpeg" and r["position_source"].startswith("xmp")
    assert r["gimbal_rpy_deg"] == [0.0, -10.5, 32.5] and r["center_w"][2] == pytest.approx(221.404)
    from pyproj import Transformer

    e, n = Transformer.from_crs("EPSG:4326", fl.crs, always_xy=True).transform(-79.7649628, 40.5637811)
    assert r["center_w"][:2] == pytest.approx([e, n], abs=1e-6)
    # 10.5 deg below the horizon, towards 32.5 deg east of north
    ax = np.array(r["R_wc"])[:, 2]
    assert np.degrees(np.arcsin(-ax[2])) == pytest.approx(10.5) and np.degrees(np.arctan2(ax[0], ax[1])) == pytest.approx(32.5)
    assert meta["takeoff_h_m"] == pytest.approx(221.404 - 16.508)
    # (its decoding with the dji extra: tests/unit/io/test_ingest_thermal.py -k dji)


@needs_samples
def test_the_simulators_tags_are_the_real_m3t_tags():
    """Every drone-dji tag the simulated M3T writes is one a real M3T wrote (ExifTool dump)."""
    real = set(_exiftool_dump(SAMPLES / "M3T" / "DJI_0001_R.txt"))
    ours = dx.xmp_tags_for(22.7, 114.9, 94.0, 87.0, (0, -90, 10), (0, 0, 10), (0, 0, 0), T0, "InfraredCamera")
    assert set(ours) <= real, set(ours) - real


def test_info_describes_a_dji_folder(tmp_path):
    from levee_inspect.commands.info import describe

    root = _flight(tmp_path)
    _shots(root)
    d = describe(root)
    assert d["kind"] == "flight", d
    assert d["n_pairs"] == 3 and d["dji"]["layout"] == "dji_xmp" and d["dji"]["takeoff_h_m"] == pytest.approx(20.0)
