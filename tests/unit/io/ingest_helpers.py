"""Small, fast fixtures built in the test: radiometric TIFFs, EXIF JPEGs, a POS CSV, a tiny flight."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from levee_inspect.synth.writer import exif_dms

# imported by conftest.py (fixtures) and by the ingest tests (builders)

DATASETS = Path(__file__).resolve().parents[3] / ".." / "shared" / "datasets"
RIG = "aa450_vuepro"
CRS = "EPSG:32652"
LAT0, LON0 = 36.0, 129.0


def datasets_or_skip(sub: str) -> Path:
    p = DATASETS / sub
    if not p.is_dir():
        pytest.skip(f"shared dataset {sub} not present at {p}")
    return p


def write_tiff(path: Path, arr: np.ndarray, description: str | None = None) -> Path:
    import tifffile

    tifffile.imwrite(str(path), arr, description=description)
    return path


def write_jpeg(
    path: Path,
    img: np.ndarray,
    dto: str | None = "2024:07:01 10:20:30",
    subsec: str | None = "250",
    gps: tuple[float, float, float] | None = None,
    make: str = "CHC",
    model: str = "AA450",
) -> Path:
    import cv2
    import piexif

    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    data = buf.tobytes()
    zeroth = {piexif.ImageIFD.Make: make.encode(), piexif.ImageIFD.Model: model.encode()}
    exif: dict = {}
    if dto is not None:
        exif[piexif.ExifIFD.DateTimeOriginal] = dto.encode()
    if subsec is not None:
        exif[piexif.ExifIFD.SubSecTimeOriginal] = subsec.encode()
    gps_ifd: dict = {}
    if gps is not None:
        lat, lon, alt = gps
        gps_ifd = {
            piexif.GPSIFD.GPSLatitudeRef: b"N" if lat >= 0 else b"S",
            piexif.GPSIFD.GPSLatitude: exif_dms(lat, 10000),
            piexif.GPSIFD.GPSLongitudeRef: b"E" if lon >= 0 else b"W",
            piexif.GPSIFD.GPSLongitude: exif_dms(lon, 10000),
            piexif.GPSIFD.GPSAltitude: (int(round(alt * 100)), 100),
            piexif.GPSIFD.GPSAltitudeRef: 0,
        }
    exif_bytes = piexif.dump({"0th": zeroth, "Exif": exif, "GPS": gps_ifd})
    out = bytearray()
    import io

    bio = io.BytesIO()
    piexif.insert(exif_bytes, data, bio)
    out = bio.getvalue()
    path.write_bytes(out)
    return path


def north_track(t_s: np.ndarray, speed_mps: float = 3.0, h_m: float = 130.0, yaw_deg=0.0):
    """WGS84 lat/lon of a straight track from (LAT0, LON0) along yaw at speed (approximate metres)."""
    d = speed_mps * (t_s - t_s[0])
    yaw = np.radians(np.broadcast_to(yaw_deg, t_s.shape))
    north = d * np.cos(yaw)
    east = d * np.sin(yaw)
    lat = LAT0 + north / 111_000.0
    lon = LON0 + east / (111_000.0 * np.cos(np.radians(LAT0)))
    return lat, lon, np.full_like(t_s, h_m)


def write_pos(path: Path, t_s, lat, lon, h, roll, pitch, yaw) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["gps_time_s,lat_deg,lon_deg,h_m,roll_deg,pitch_deg,yaw_deg"]
    for row in zip(t_s, lat, lon, h, roll, pitch, yaw, strict=True):
        lines.append(",".join(f"{v:.9f}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def tiny_flight(tmp_path) -> dict:
    """A 30 s flight north at 3 m/s, 10 Hz POS, thermal TIFF every 2 s, RGB 50 ms earlier, plus
    one of each bad case. Returns dict(root, expected_rows, expected_skips)."""
    root = tmp_path / "flight"
    for d in ("thermal", "rgb", "lidar", "pos", "events"):
        (root / d).mkdir(parents=True)
    (root / "flight.yaml").write_text(
        f'rig: {RIG}\ncrs: "{CRS}"\ntime_system: gps\nthermal_format: flir_tiff\n'
        "overrides:\n  rgb: {width: 96, height: 64, pixel_um: 243.75}\n"
    )
    t = np.arange(1000.0, 1030.0 + 1e-9, 0.1)
    lat, lon, h = north_track(t)
    z = np.zeros_like(t)
    write_pos(root / "pos" / "trajectory.csv", t, lat, lon, h, z, z, z)
    trig = ["camera,file,gps_time_s"]
    counts = np.full((16, 20), int((20.0 + 273.15) / 0.04), dtype=np.uint16)
    rgb = np.zeros((64, 96, 3), dtype=np.uint8)
    good = []
    for k, tt in enumerate(np.arange(1002.0, 1028.1, 2.0)):
        name = f"T{k:03d}.tif"
        write_tiff(root / "thermal" / name, counts + k)
        write_jpeg(root / "rgb" / f"R{k:03d}.jpg", rgb + k)
        trig.append(f"thermal,{name},{tt:.3f}")
        trig.append(f"rgb,R{k:03d}.jpg,{tt - 0.05:.3f}")
        good.append(name)
    # bad cases
    write_tiff(root / "thermal" / "no_trigger.tif", counts)
    trig.append("thermal,missing.tif,1010.5")
    write_tiff(root / "thermal" / "late.tif", counts)
    trig.append("thermal,late.tif,1040.0")  # after the POS ends
    write_tiff(root / "thermal" / "lonely.tif", counts)
    trig.append("thermal,lonely.tif,1029.5")  # nearest RGB 1.55 s away
    (root / "thermal" / "empty.tif").write_bytes(b"")
    trig.append("thermal,empty.tif,1011.0")
    write_tiff(root / "thermal" / "float.tif", counts.astype(np.float32))
    trig.append("thermal,float.tif,1013.0")
    cut = write_tiff(root / "thermal" / "cut.tif", counts)
    cut.write_bytes(cut.read_bytes()[:300])
    trig.append("thermal,cut.tif,1015.0")
    (root / "events" / "triggers.csv").write_text("\n".join(trig) + "\n")
    return {
        "root": root,
        "good": good,
        "skips": {
            "no_trigger.tif": "no trigger",
            "missing.tif": "names a missing file",
            "late.tif": "outside the POS",
            "lonely.tif": "no RGB partner",
            "empty.tif": "empty file",
            "float.tif": "must be uint16",
            "cut.tif": "truncated TIFF",
        },
    }


def tiff_description(scale: float, offset_c: float) -> str:
    return json.dumps({"radiometric": {"scale": scale, "offset_c": offset_c}})
