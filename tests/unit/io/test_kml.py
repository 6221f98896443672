"""KMZ/KML: valid zip + XML, ranked styled placemarks, escaped names intact, embedded chips, atomic write."""

from __future__ import annotations

import html
import re
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from levee_inspect.io import kml as kml_mod
from levee_inspect.io.hazards import HazardArea
from levee_inspect.io.kml import URGENCY_COLOURS_KML, write_kml, write_kmz

NS = {"k": "http://www.opengis.net/kml/2.2"}
STEM = 'frame<&>"ß_é'


def _areas():
    out = []
    for i, urg in enumerate(["high", "medium", "low"]):
        lon, lat = 128.60 + i * 1e-4, 35.87
        d = 1e-5
        chips = {"thermal": np.full((20, 20), 40 * (i + 1), np.uint8)}
        if i == 0:
            chips["rgb"] = np.zeros((20, 20, 3), np.uint8)
            chips["lidar"] = np.full((20, 20), 3, np.uint8)
        out.append(HazardArea(
            rank=i + 1, area_id=STEM if i == 0 else f"a{i}", lon_deg=lon, lat_deg=lat,
            outline_lonlat=[[lon - d, lat - d], [lon + d, lat - d], [lon + d, lat + d], [lon - d, lat + d]],
            avg_intensity=5.0 + 10 * i, void_fraction=0.5, area_m2=2.0, delta_t_c=-3.0, mean_temp_c=12.0,
            n_views=2, frames=[STEM, "DJI_0007"], best_frame=STEM, score=1.0 - i / 10, urgency=urg,
            class_hint="backflow & <well>",
        ))
        out[-1].chips = chips
    return out[::-1]  # writer must sort by rank


def _doc(kmz_path):
    with zipfile.ZipFile(kmz_path) as z:
        assert z.testzip() is None
        names = z.namelist()
        root = ET.fromstring(z.read("doc.kml"))
    return names, root


def test_kmz_structure_order_colours_and_escaping(tmp_path):
    path = write_kmz(_areas(), tmp_path / "hazards.kmz", title=f"Flight {STEM}",
                     flight_path_lonlat=[[128.599, 35.869, 40.0], [128.601, 35.871, 40.0], [128.603, 35.872, 41.0]])
    names, root = _doc(path)
    assert names[0] == "doc.kml"
    doc = root.find("k:Document", NS)
    assert doc.find("k:name", NS).text == f"Flight {STEM}"  # XML-escaped in the file, intact after parsing

    styles = {s.get("id"): s for s in doc.iter("{%s}Style" % NS["k"])}
    pms = [p for p in doc.iter("{%s}Placemark" % NS["k"]) if p.find("k:MultiGeometry", NS) is not None]
    assert [p.find("k:name", NS).text for p in pms] == ["#1 Avg 5.0", "#2 Avg 15.0", "#3 Avg 25.0"]
    for pm, urg in zip(pms, ["high", "medium", "low"], strict=True):
        st = styles[pm.find("k:styleUrl", NS).text.lstrip("#")]
        assert st.find("k:IconStyle/k:color", NS).text == URGENCY_COLOURS_KML[urg]
        assert st.find("k:LineStyle/k:color", NS).text == URGENCY_COLOURS_KML[urg]
        assert st.find("k:IconStyle/k:Icon/k:href", NS).text == "files/icon.png"
    assert URGENCY_COLOURS_KML == {"high": "ff0000ff", "medium": "ff008cff", "low": "ff00ffff"}

    first = pms[0]
    data = {d.get("name"): d.find("k:value", NS).text for d in first.iter("{%s}Data" % NS["k"])}
    assert data["area_id"] == STEM and data["best_frame"] == STEM
    assert data["frames"] == f"{STEM};DJI_0007"
    assert data["class_hint"] == "backflow & <well>"
    assert float(data["avg_intensity"]) == 5.0

    ring = first.find("k:MultiGeometry/k:Polygon/k:outerBoundaryIs/k:LinearRing/k:coordinates", NS).text.split()
    assert len(ring) == 5 and ring[0] == ring[-1]
    pt = first.find("k:MultiGeometry/k:Point/k:coordinates", NS).text.split(",")
    assert float(pt[0]) == pytest.approx(128.60) and float(pt[1]) == pytest.approx(35.87)  # lon, lat order

    desc = first.find("k:description", NS).text
    # the description is HTML; text from files is HTML-escaped inside it and comes back intact
    assert html.escape(STEM, quote=True) in desc
    assert STEM not in desc
    assert "backflow &amp; &lt;well&gt;" in desc
    srcs = re.findall(r'<img src="([^"]+)"', desc)
    assert srcs == ["files/r001_frame_avg5.0_thermal.png", "files/r001_frame_avg5.0_rgb.png",
                    "files/r001_frame_avg5.0_lidar.png"]
    for s in srcs:
        assert s in names
    assert "files/r002_a1_avg15.0_thermal.png" in names and "files/r003_a2_avg25.0_thermal.png" in names

    line = [p for p in doc.iter("{%s}LineString" % NS["k"])]
    assert len(line) == 1 and len(line[0].find("k:coordinates", NS).text.split()) == 3

    with zipfile.ZipFile(path) as z:
        chip = z.read("files/r001_frame_avg5.0_lidar.png")
    import cv2

    img = cv2.imdecode(np.frombuffer(chip, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img.shape == (20, 20) and int(img[0, 0]) == 3


def test_control_characters_do_not_break_xml(tmp_path):
    a = _areas()[0]
    a.best_frame = "bad\x01name\x1f"
    a.area_id = "x\x00y"
    names, root = _doc(write_kmz([a], tmp_path / "h.kmz", title="t\x07"))
    data = {d.get("name"): d.find("k:value", NS).text for d in root.iter("{%s}Data" % NS["k"])}
    assert data["best_frame"] == "bad\ufffdname\ufffd"
    assert data["area_id"] == "x\ufffdy"


def test_plain_kml_links_chips_relatively(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    path = write_kml(_areas(), out / "hazards.kml", title="t", chip_dir=out / "chips")
    root = ET.parse(path).getroot()
    descs = [d.text for d in root.iter("{%s}description" % NS["k"]) if d.text and "<img" in d.text]
    srcs = [s for d in descs for s in re.findall(r'<img src="([^"]+)"', d)]
    assert len(srcs) == 5
    for s in srcs:
        assert s.startswith("chips/") and (out / s).is_file()
    assert (out / "chips" / "icon.png").is_file()


def test_kmz_write_is_atomic_when_writer_fails(tmp_path, monkeypatch):
    path = tmp_path / "hazards.kmz"
    write_kmz(_areas()[:1], path, title="old")
    old = path.read_bytes()
    calls = {"n": 0}
    real = zipfile.ZipFile.writestr

    def failing(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:  # after doc.kml and the icon went in: a half-written archive
            raise OSError(28, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(kml_mod.zipfile.ZipFile, "writestr", failing)
    with pytest.raises(OSError, match="No space"):
        write_kmz(_areas(), path, title="new")
    assert path.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["hazards.kmz"]


def test_kmz_is_deterministic(tmp_path):
    a = write_kmz(_areas(), tmp_path / "a.kmz", title="t").read_bytes()
    b = write_kmz(_areas(), tmp_path / "b.kmz", title="t").read_bytes()
    with zipfile.ZipFile(tmp_path / "a.kmz") as za, zipfile.ZipFile(tmp_path / "b.kmz") as zb:
        assert za.namelist() == zb.namelist()
        for n in za.namelist():
            if n != "doc.kml":  # simplekml numbers element ids process-wide, so only doc.kml ids differ
                assert za.read(n) == zb.read(n)
        strip = re.compile(rb' id="[^"]*"|<styleUrl>#[^<]*</styleUrl>')
        assert strip.sub(b"", za.read("doc.kml")) == strip.sub(b"", zb.read("doc.kml"))
    assert len(a) > 0 and len(b) > 0


_WRITER = r"""
import sys, numpy as np
from levee_inspect.io.hazards import HazardArea
from levee_inspect.io.kml import write_kmz
import cv2
rng = np.random.default_rng(int(sys.argv[2]))
# pre-encoded, incompressible chips: most of each loop is spent inside the file write, where a kill lands
png = cv2.imencode(".png", rng.integers(0, 255, (700, 700, 3), np.uint8))[1].tobytes()
areas = [HazardArea(rank=i + 1, area_id=str(i), lon_deg=128.6, lat_deg=35.87, urgency="high",
                    chips={"rgb": png}) for i in range(8)]
print("ready", flush=True)
while True:
    write_kmz(areas, sys.argv[1], title="t")
"""


def test_kmz_survives_sigkill_mid_write(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "hazards.kmz"
    write_kmz(_areas(), path, title="old")
    for k in range(4):
        p = subprocess.Popen([sys.executable, "-c", _WRITER, str(path), str(k)], stdout=subprocess.PIPE)
        assert p.stdout.readline().strip() == b"ready"
        time.sleep(0.25 + 0.13 * k)  # somewhere inside a write
        p.send_signal(signal.SIGKILL)
        p.wait()
        with zipfile.ZipFile(path) as z:  # always a complete archive: the old one or a new one
            assert z.testzip() is None and z.namelist()[0] == "doc.kml"
            ET.fromstring(z.read("doc.kml"))
    leftovers = [q.name for q in tmp_path.iterdir() if q.name != "hazards.kmz"]
    assert all(n.startswith(".hazards.kmz.") and n.endswith(".tmp") for n in leftovers)
