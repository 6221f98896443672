"""HazardArea contract, chips, GeoJSON (RFC 7946) round trip and CSV."""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from levee_inspect.io.hazards import (
    CSV_COLUMNS,
    HazardArea,
    chip_filenames,
    chip_png_bytes,
    default_urgency,
    read_geojson,
    write_chips,
    write_csv,
    write_geojson,
)

STEM = 'frame<&>"ß_é'


def _area(rank=1, **kw):
    lon, lat = 128.6012345, 35.8712345
    d = 1e-5
    base = dict(
        rank=rank, area_id=f"{rank:d}", lon_deg=lon, lat_deg=lat, x_w=352000.5, y_w=3970000.25, z_w=21.5,
        crs="EPSG:32652",
        # clockwise on purpose: the writer must turn it counter-clockwise (RFC 7946 3.1.6)
        outline_lonlat=[[lon - d, lat - d], [lon - d, lat + d], [lon + d, lat + d], [lon + d, lat - d]],
        avg_intensity=7.43, void_fraction=0.6, area_m2=1.8, delta_t_c=-2.5, mean_temp_c=14.25, n_views=2,
        frames=[STEM, "DJI_0002"], best_frame=STEM, score=0.91, urgency="high", class_hint="backflow",
    )
    base.update(kw)
    return HazardArea(**base)


def test_contract_dict_round_trip_and_validation():
    a = _area()
    d = a.to_dict()
    assert d["outline_lonlat"][0] == d["outline_lonlat"][-1]  # ring closed on construction
    assert len(d["outline_lonlat"]) == 5
    b = HazardArea.from_dict(d)
    assert b == a
    d2 = dict(d, region_ids=[3, 4])
    del d2["urgency"]
    c = HazardArea.from_dict(d2)
    assert c.extra == {"region_ids": [3, 4]}
    assert c.urgency == "high"  # Avg 7.43 < 10: the paper's cut
    with pytest.raises(ValueError, match="urgency"):
        _area(urgency="urgent")
    with pytest.raises(ValueError, match="void_fraction"):
        _area(void_fraction=1.5)
    with pytest.raises(ValueError, match="rank"):
        _area(rank=0)
    with pytest.raises(ValueError, match="required"):
        HazardArea.from_dict({"rank": 1, "lon_deg": 1.0, "lat_deg": 2.0})


def test_default_urgency():
    assert default_urgency(9.99) == "high"
    assert default_urgency(10.0) == "medium"
    assert default_urgency(30.0) == "low"
    assert default_urgency(float("nan")) == "medium"


def test_chip_filenames_carry_avg():
    names = chip_filenames(_area(rank=3, area_id="12", avg_intensity=7.43))
    assert names["thermal"] == "r003_a0012_avg7.4_thermal.png"
    assert names["lidar"] == "r003_a0012_avg7.4_lidar.png"
    odd = chip_filenames(_area(rank=12, area_id="../x y/é"))["rgb"]
    assert "/" not in odd and " " not in odd and odd.startswith("r012_") and odd.endswith("_avg7.4_rgb.png")


def test_chip_png_bytes_array_path_and_errors(tmp_path):
    arr = (np.arange(48, dtype=np.uint8).reshape(6, 8))
    png = chip_png_bytes(arr)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    back = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(back, arr)
    (tmp_path / "c.png").write_bytes(png)
    assert chip_png_bytes("c.png", base_dir=tmp_path) == png
    with pytest.raises(ValueError, match="uint8"):
        chip_png_bytes(np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError, match="neither PNG nor JPEG"):
        chip_png_bytes(b"GIF89a....")


def test_geojson_round_trip_rfc7946(tmp_path):
    rgb = np.zeros((10, 12, 3), np.uint8)
    rgb[..., 2] = 200
    areas = [
        _area(rank=2, area_id="7", urgency="medium", avg_intensity=18.0, delta_t_c=float("nan")),
        _area(rank=1, chips={"thermal": np.full((9, 9), 77, np.uint8), "rgb": rgb}),
    ]
    written = write_chips(areas, tmp_path / "chips")
    assert sorted(p.name for p in (tmp_path / "chips").iterdir()) == [
        "r001_a0001_avg7.4_rgb.png", "r001_a0001_avg7.4_thermal.png"]
    path = write_geojson(written, tmp_path / "hazards.geojson")

    def no_nan(s):
        raise AssertionError(f"non-JSON constant {s}")

    doc = json.loads(path.read_text(encoding="utf-8"), parse_constant=no_nan)
    assert doc["type"] == "FeatureCollection" and "crs" not in doc  # RFC 7946 dropped the crs member
    assert [f["properties"]["rank"] for f in doc["features"]] == [1, 2]
    f0 = doc["features"][0]
    assert f0["geometry"]["type"] == "Polygon"
    ring = f0["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and len(ring) == 5
    lon, lat = ring[0]
    assert 128.0 < lon < 129.0 and 35.0 < lat < 36.0  # [lon, lat] order
    area2 = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True))
    assert area2 > 0  # exterior ring counter-clockwise
    p = f0["properties"]
    for key in ("rank", "avg_intensity", "void_fraction", "area_m2", "delta_t_c", "n_views", "frames"):
        assert key in p
    assert p["frames"] == [STEM, "DJI_0002"]
    assert p["chips"] == {"thermal": "chips/r001_a0001_avg7.4_thermal.png", "rgb": "chips/r001_a0001_avg7.4_rgb.png"}
    assert doc["features"][1]["properties"]["delta_t_c"] is None  # NaN -> null
    assert "ß_é" in path.read_text(encoding="utf-8")  # raw UTF-8, not \u escapes

    back = read_geojson(path)
    assert [a.rank for a in back] == [1, 2]
    b1 = back[0]
    orig = written[0]
    for name in ("area_id", "lon_deg", "lat_deg", "x_w", "y_w", "z_w", "crs", "avg_intensity", "void_fraction",
                 "area_m2", "delta_t_c", "mean_temp_c", "n_views", "frames", "best_frame", "score", "urgency",
                 "class_hint"):
        assert getattr(b1, name) == getattr(orig, name), name
    assert sorted(map(tuple, b1.outline_lonlat)) == sorted(map(tuple, orig.outline_lonlat))
    assert b1.chips["thermal"] == orig.chips["thermal"]
    assert math.isnan(back[1].delta_t_c)


def test_point_geometry_without_outline(tmp_path):
    a = _area(outline_lonlat=[])
    path = write_geojson([a], tmp_path / "h.geojson")
    g = json.loads(path.read_text())["features"][0]["geometry"]
    assert g == {"type": "Point", "coordinates": [a.lon_deg, a.lat_deg]}
    assert read_geojson(path)[0].lon_deg == a.lon_deg


def test_csv_columns_and_values(tmp_path):
    areas = [_area(rank=2, area_id="b", urgency="low"), _area(rank=1, area_id="a", delta_t_c=float("nan"))]
    path = write_csv(areas, tmp_path / "hazards.csv")
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [r[0] for r in rows[1:]] == ["1", "2"]
    r = dict(zip(rows[0], rows[1], strict=True))
    assert r["area_id"] == "a" and r["urgency"] == "high"
    assert r["frames"] == f"{STEM};DJI_0002"  # quotes and ß/é intact through csv quoting
    assert float(r["x_w"]) == 352000.5 and float(r["avg_intensity"]) == 7.43
    assert r["delta_t_c"] == ""  # NaN -> empty cell
    assert r["chip_thermal"] == ""
    # byte-identical on rewrite (reruns must produce identical files)
    first = path.read_bytes()
    write_csv(areas, path)
    assert path.read_bytes() == first


def test_write_chips_replaces_folder_and_refuses_foreign(tmp_path):
    d = tmp_path / "chips"
    write_chips([_area(rank=1, chips={"thermal": np.zeros((4, 4), np.uint8)})], d)
    assert [p.name for p in d.iterdir()] == ["r001_a0001_avg7.4_thermal.png"]
    # a rerun with other ranks: the old rank's chip must not linger
    out = write_chips([_area(rank=2, chips={"lidar": np.ones((4, 4), np.uint8)})], d)
    assert [p.name for p in d.iterdir()] == ["r002_a0002_avg7.4_lidar.png"]
    assert out[0].chips == {"lidar": str((d / "r002_a0002_avg7.4_lidar.png").resolve())}
    # chips that already are files inside the folder survive their own rewrite
    again = write_chips(out, d)
    assert chip_png_bytes(again[0].chips["lidar"]) == chip_png_bytes(np.ones((4, 4), np.uint8))
    # two areas with the same rank and id keep both chips
    twins = write_chips([_area(rank=5, chips={"rgb": np.zeros((3, 3, 3), np.uint8)}),
                         _area(rank=5, chips={"rgb": np.ones((3, 3, 3), np.uint8)})], d)
    assert sorted(p.name for p in d.iterdir()) == ["r005_a0005_avg7.4_rgb.png", "r005_a0005_avg7.4_rgb_1.png"]
    assert twins[0].chips["rgb"] != twins[1].chips["rgb"]
    (tmp_path / "hazards.csv").write_text("keep me")
    with pytest.raises(ValueError, match="other files"):
        write_chips([_area()], tmp_path)
    assert (tmp_path / "hazards.csv").read_text() == "keep me"
