"""Thermal readers: fixtures built here, and the real FLIR / DJI files in ../shared/datasets."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from ingest_helpers import datasets_or_skip, tiff_description, write_jpeg, write_tiff

from levee_inspect.errors import FrameSkip
from levee_inspect.io.thermal import detect_thermal_kind, read_thermal


# --- TIFF ---------------------------------------------------------------------------------------
def test_tiff_default_scale(tmp_path):
    counts = np.array([[7329, 7454], [8000, 0]], dtype=np.uint16)
    fr = read_thermal(write_tiff(tmp_path / "a.tif", counts))
    assert fr.temp_c.dtype == np.float32 and fr.temp_c.shape == (2, 2)
    np.testing.assert_allclose(fr.temp_c, counts * 0.04 - 273.15, atol=1e-3)
    assert fr.meta["kind"] == "tiff" and fr.meta["radiometric"] is True
    assert fr.meta["scale_source"] == "config"
    assert abs(fr.temp_c[0, 0] - 20.01) < 1e-3


def test_tiff_configurable_scale(tmp_path):
    counts = np.full((3, 4), 3000, dtype=np.uint16)
    fr = read_thermal(write_tiff(tmp_path / "a.tif", counts), tiff_scale=0.01, tiff_offset_c=-10.0)
    np.testing.assert_allclose(fr.temp_c, 20.0, atol=1e-4)


def test_tiff_image_description_wins(tmp_path):
    counts = np.full((3, 4), 1000, dtype=np.uint16)
    p = write_tiff(tmp_path / "s.tif", counts, description=tiff_description(0.02, -5.0))
    fr = read_thermal(p)
    np.testing.assert_allclose(fr.temp_c, 15.0, atol=1e-4)
    assert fr.meta["scale_source"] == "ImageDescription" and fr.meta["scale"] == 0.02


def test_tiff_wrong_dtype_is_skip_naming_file(tmp_path):
    p = write_tiff(tmp_path / "float.tif", np.zeros((4, 4), dtype=np.float32))
    with pytest.raises(FrameSkip) as ei:
        read_thermal(p)
    msg = ei.value.one_line()
    assert "float.tif" in msg and "uint16" in msg and "float32" in msg and "\n" not in msg


def test_truncated_tiff_is_skip(tmp_path):
    p = write_tiff(tmp_path / "t.tif", np.full((64, 64), 7000, dtype=np.uint16))
    p.write_bytes(p.read_bytes()[:200])
    with pytest.raises(FrameSkip, match="t.tif"):
        read_thermal(p)


# --- JPEGs --------------------------------------------------------------------------------------
def test_zero_byte_jpeg(tmp_path):
    p = tmp_path / "zero.jpg"
    p.write_bytes(b"")
    with pytest.raises(FrameSkip, match=r"zero\.jpg.*0 bytes"):
        read_thermal(p)


def test_corrupt_jpeg(tmp_path):
    p = tmp_path / "junk.jpg"
    p.write_bytes(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00" + bytes(range(256)) * 4)
    with pytest.raises(FrameSkip, match="junk.jpg"):
        read_thermal(p)


def test_truncated_jpeg(tmp_path):
    img = (np.arange(64 * 80) % 251).astype(np.uint8).reshape(64, 80)
    p = write_jpeg(tmp_path / "cut.jpg", np.dstack([img] * 3))
    data = p.read_bytes()
    p.write_bytes(data[: len(data) - 300])
    with pytest.raises(FrameSkip, match=r"cut\.jpg.*truncated"):
        read_thermal(p)


def test_8bit_jpeg_accepted_with_warning(tmp_path):
    import cv2

    img = np.tile(np.arange(0, 256, 4, dtype=np.uint8), (48, 1))
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 100])
    p = tmp_path / "grey.jpg"
    p.write_bytes(buf.tobytes())
    fr = read_thermal(p)
    assert fr.meta["kind"] == "jpeg_8bit" and fr.meta["radiometric"] is False
    assert any("temperatures unknown" in w for w in fr.meta["warnings"])
    assert fr.temp_c.shape == (48, 64)
    assert np.abs(fr.temp_c - img).max() <= 3  # grey levels, not degrees


def _jpeg_with_app(payload_marker: int, payload: bytes) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", np.zeros((8, 8), np.uint8))
    data = buf.tobytes()
    seg = b"\xff" + bytes([payload_marker]) + struct.pack(">H", len(payload) + 2) + payload
    return data[:2] + seg + data[2:]


def test_rjpeg_without_radiometric_data(tmp_path):
    # A FLIR APP1 segment whose FFF container has no raw-data record.
    fff = b"FFF\x00" + b"\x00" * 16 + struct.pack(">III", 100, 64, 0) + b"\x00" * 32
    app1 = b"FLIR\x00\x01\x00\x00" + fff
    p = tmp_path / "noraw.jpg"
    p.write_bytes(_jpeg_with_app(0xE1, app1))
    assert detect_thermal_kind(p) == "flir_rjpeg"
    with pytest.raises(FrameSkip) as ei:
        read_thermal(p)
    assert "noraw.jpg" in str(ei.value) and "radiometric" in str(ei.value)


def test_dji_thermal_name_without_raw_segments(tmp_path):
    img = np.zeros((16, 16, 3), np.uint8)
    p = write_jpeg(tmp_path / "DJI_0001_T.JPG", img, make="DJI", model="M3T")
    with pytest.raises(FrameSkip, match="DJI_0001_T.JPG.*without radiometric data"):
        read_thermal(p)


# --- real files ---------------------------------------------------------------------------------
def _source_rows(root: Path):
    """Per-file table of SOURCE.md: (file, format, raw min, raw max, R1, B, F, O, R2)."""
    rows = []
    for line in (root / "SOURCE.md").read_text(encoding="utf-8").splitlines():
        if not line.startswith("| `"):
            continue
        c = [x.strip() for x in line.split("|")]
        if len(c) < 9 or "u16" not in c[5]:
            continue
        lo, hi = (float(v) for v in c[6].split("–"))
        planck = None if "n/a" in c[7] else tuple(float(v) for v in c[7].split(" / "))
        rows.append((c[1].strip("`"), c[3], lo, hi, planck))
    return rows


@pytest.mark.shared
def test_every_flir_file_reads_and_matches_planck():
    """Every FLIR-FFF file reads; with emissivity 1 its min / max temperature equals the plain
    Planck inverse T = B / ln(R1 / (R2 (raw + O)) + F) of the raw min / max found by the
    dataset's own probe, up to flyr's atmospheric correction (< 3 C at <= 20 m). Where flyr
    parses the file itself, the file-parameter temperatures are exactly flyr's celsius."""
    import flyr

    root = datasets_or_skip("thermal_rjpeg_samples")
    rows = [r for r in _source_rows(root) if r[1].startswith("FLIR FFF")]
    assert len(rows) == 33
    n_flyr = 0
    for name, _fmt, lo, hi, (r1, b, f, o, r2) in rows:
        own = read_thermal(root / name)
        try:
            ref = flyr.unpack(str(root / name)) if "XT" not in name and "zenmuse" not in name else None
            ref_c = None if ref is None else ref.celsius
        except Exception:  # noqa: BLE001 - flyr cannot parse 3 of the files (see next test)
            ref = ref_c = None
        if ref_c is not None:
            np.testing.assert_allclose(own.temp_c, ref_c.astype(np.float32), atol=1e-3, err_msg=name)
            n_flyr += 1
        fr = read_thermal(root / name, emissivity=1.0)
        assert fr.meta["kind"] == "flir_rjpeg", name
        assert fr.meta["planck"]["r1"] == pytest.approx(r1, rel=1e-4), name
        assert fr.meta["planck"]["o"] == pytest.approx(o), name

        def planck(raw, r1=r1, b=b, f=f, o=o, r2=r2):
            return b / np.log(r1 / (r2 * (raw + o)) + f) - 273.15

        t = fr.temp_c
        assert np.isfinite(t).all(), name
        assert abs(float(t.min()) - planck(lo)) < 3.0, name
        assert abs(float(t.max()) - planck(hi)) < 3.0, name
    assert n_flyr == 30


@pytest.mark.shared
def test_flir_files_flyr_cannot_index():
    """Zenmuse XT2 / XTR (little-endian FFF) and the ThermaCAM EX320 file (big-endian records)."""
    root = datasets_or_skip("thermal_rjpeg_samples")
    xt2 = read_thermal(root / "thermal_parser/images/DJI_XT2.jpg")
    assert xt2.temp_c.shape == (512, 640) and xt2.meta["emissivity"] == pytest.approx(1.0)
    assert xt2.meta["object_distance_m"] == pytest.approx(20.0)
    assert 15 < float(np.median(xt2.temp_c)) < 45
    ex = read_thermal(root / "irimage_wikimedia_flir/sample_images/07 - BillHotFlashThermography.jpg")
    assert ex.temp_c.shape == (240, 320) and ex.meta["planck"]["b"] == pytest.approx(1448.2, rel=1e-4)


@pytest.mark.shared
def test_dji_rjpegs():
    """Each DJI R-JPEG either decodes (dji-thermal-cli installed) to a plausible 640x512 /
    1280x1024 frame, or is a FrameSkip that says the DJI Thermal SDK is needed."""
    root = datasets_or_skip("thermal_rjpeg_samples")
    rows = [r for r in _source_rows(root) if r[1].startswith("DJI R-JPEG")]
    assert len(rows) == 15
    try:
        import dji_thermal_cli  # noqa: F401

        have = True
    except ImportError:
        have = False
    for name, *_ in rows:
        p = root / name
        assert detect_thermal_kind(p) == "dji_rjpeg", name
        if not have:
            with pytest.raises(FrameSkip, match="DJI Thermal SDK"):
                read_thermal(p)
            continue
        fr = read_thermal(p)
        assert fr.temp_c.shape in ((512, 640), (1024, 1280)), name
        assert -40 < float(np.median(fr.temp_c)) < 80, name
        assert fr.meta["camera_model"].startswith("DJI")


@pytest.mark.shared
def test_flir_overrides_go_through_flyr():
    import flyr

    root = datasets_or_skip("thermal_rjpeg_samples")
    p = root / "thermimage/IR_2412.jpg"
    ref = flyr.unpack(str(p)).adjust_metadata(emissivity=0.9, reflected_apparent_temperature=273.15 + 5.0)
    fr = read_thermal(p, emissivity=0.9, reflected_temp_c=5.0)
    np.testing.assert_allclose(fr.temp_c, ref.celsius.astype(np.float32), atol=1e-3)
    assert fr.meta["emissivity"] == pytest.approx(0.9) and fr.meta["reflected_temp_c"] == pytest.approx(5.0)
    base = read_thermal(p)
    # a lower emissivity means the same radiance came from a hotter object
    assert float(np.median(fr.temp_c)) > float(np.median(base.temp_c))
