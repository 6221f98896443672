"""write_outputs: every field output written, all pointing at the same chip files."""

from __future__ import annotations

import csv
import json
import re
import zipfile

import numpy as np
import pytest

from levee_inspect.io.hazards import HazardArea
from levee_inspect.io.outputs import write_outputs


def _areas():
    out = []
    for i in range(2):
        lon, lat = 128.6 + i * 1e-4, 35.87
        out.append(HazardArea(rank=i + 1, area_id=str(10 + i), lon_deg=lon, lat_deg=lat, avg_intensity=3.25 + i,
                              urgency="high", frames=["DJI_0001"], best_frame="DJI_0001",
                              chips={"thermal": np.full((12, 12), 90 + i, np.uint8),
                                     "lidar": np.full((12, 12), 5, np.uint8)}))
    return out


def test_write_outputs_all(tmp_path):
    out = tmp_path / "demo"
    w = write_outputs(_areas(), out, "demo", flight_path_lonlat=[[128.599, 35.869], [128.601, 35.871]])
    assert set(w) == {"chips", "geojson", "csv", "kml", "kmz", "report"}
    chips = sorted(p.name for p in (out / "chips").iterdir())
    assert "r001_a0010_avg3.2_thermal.png" in chips and "r002_a0011_avg4.2_lidar.png" in chips
    feats = json.loads((out / "hazards.geojson").read_text())["features"]
    assert feats[0]["properties"]["chips"]["thermal"] == "chips/r001_a0010_avg3.2_thermal.png"
    with open(out / "hazards.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[1]["chip_lidar"] == "chips/r002_a0011_avg4.2_lidar.png"
    kml = (out / "hazards.kml").read_text()
    for s in re.findall(r'<img src="([^"]+)"', kml):
        assert (out / s).is_file()
    with zipfile.ZipFile(out / "hazards.kmz") as z:
        assert "files/r002_a0011_avg4.2_thermal.png" in z.namelist()
        assert (out / "chips" / "r002_a0011_avg4.2_thermal.png").read_bytes() == \
            z.read("files/r002_a0011_avg4.2_thermal.png")
    rep = (out / "report.html").read_text()
    assert rep.count("data:image/png;base64,") == 1 + 4


def test_write_outputs_subset_and_unknown(tmp_path):
    w = write_outputs(_areas(), tmp_path, "t", formats=("geojson", "csv"))
    assert set(w) == {"geojson", "csv"} and not (tmp_path / "chips").exists()
    with pytest.raises(ValueError, match="unknown output formats"):
        write_outputs(_areas(), tmp_path, "t", formats=("pdf",))
