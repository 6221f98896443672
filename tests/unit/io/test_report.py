"""report.html: self-contained (no http(s), images inline), escaped text, a correct overview plot, Chromium load."""

from __future__ import annotations

import base64
import html
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from levee_inspect.io.hazards import HazardArea
from levee_inspect.io.report import URGENCY_COLOURS_BGR, render_overview_png, write_report

STEM = 'frame<&>"ß_é'
CRS = "EPSG:32652"
X0, Y0 = 352000.0, 3970000.0  # raster top-left corner (north-up, 0.5 m cells, 200 x 400 cells)


def _lonlat(x, y):
    from pyproj import Transformer

    return Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(x, y)


def _areas():
    out = []
    for i, (dx, dy, urg) in enumerate([(40.0, -30.0, "high"), (120.0, -60.0, "medium"), (170.0, -80.0, "low")]):
        x, y = X0 + dx, Y0 + dy
        lon, lat = _lonlat(x, y)
        ring = [list(_lonlat(x + a, y + b)) for a, b in [(-2, -2), (2, -2), (2, 2), (-2, 2), (-2, -2)]]
        out.append(HazardArea(
            rank=i + 1, area_id=STEM if i == 0 else str(i), lon_deg=lon, lat_deg=lat, x_w=x, y_w=y, z_w=20.0,
            crs=CRS, outline_lonlat=ring, avg_intensity=4.0 + 10 * i, void_fraction=0.4, area_m2=16.0,
            delta_t_c=-2.0, mean_temp_c=11.0, n_views=1, frames=[STEM], best_frame=STEM, score=1.0,
            urgency=urg, chips={"thermal": np.full((30, 30), 200, np.uint8), "rgb": np.zeros((30, 30, 3), np.uint8)},
        ))
    return out


def _overview():
    raster = np.tile(np.linspace(50.0, 200.0, 400), (200, 1))  # west-east ramp
    raster[100:120, 200:240] = 0.0  # a void (water) 20 x 40 cells: x 100..120 m, y -50..-60 m
    raster[0:10, 0:10] = np.nan
    path = np.array([[X0 + 5.0 + t, Y0 - 50.0] for t in np.linspace(0.0, 190.0, 40)])
    return {
        "title": f"Flight <script>alert(1)</script> {STEM}", "flight": "demo", "crs": CRS,
        "raster": raster, "raster_kind": "intensity", "raster_geotransform": (X0, 0.5, 0.0, Y0, 0.0, -0.5),
        "flight_path_xy": path,
        "funnel": {"frames": 256, "frames_with_detections": 45, "detections": 60, "areas": 3},
        "skipped": [{"stage": "ingest", "file": "thermal/bad<1>.tif", "reason": "truncated TIFF & no data"}],
        "stages": [{"name": "ingest", "cache": "hit", "seconds": 0.12}],
    }


def _decode(data_uri_b64: str) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(base64.b64decode(data_uri_b64), np.uint8), cv2.IMREAD_COLOR)


def test_report_self_contained_and_escaped(tmp_path):
    path = write_report(_areas(), tmp_path / "report.html", _overview())
    s = path.read_text(encoding="utf-8")
    without_data = re.sub(r"data:image/(png|jpeg);base64,[A-Za-z0-9+/=]+", "DATA", s)
    assert not re.search(r"https?:|//[a-z]", without_data, re.I)  # no external references at all
    srcs = re.findall(r'src="([^"]*)"', s)
    assert len(srcs) == 1 + 3 * 2  # overview + 2 chips per area
    assert all(x.startswith("data:image/png;base64,") for x in srcs)
    assert "<link" not in s and "<script" not in s and "@import" not in s and "url(" not in s
    assert "Content-Security-Policy" in s and "default-src 'none'" in s
    # text from files is escaped, never raw
    assert STEM not in s and html.escape(STEM, quote=True) in s
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in s
    assert "thermal/bad&lt;1&gt;.tif" in s and "truncated TIFF &amp; no data" in s
    # funnel and ranked table
    for n in ("256", "45", "60"):
        assert f"<td>{n}</td>" in s
    assert s.count('id="area-') == 3
    chip = _decode(srcs[1].split(",", 1)[1])
    assert chip.shape == (30, 30, 3) and int(chip[0, 0, 0]) == 200


def test_overview_plot_geometry():
    areas = _areas()
    ov = _overview()
    img = cv2.imdecode(np.frombuffer(render_overview_png(areas, ov), np.uint8), cv2.IMREAD_COLOR)
    H, W = img.shape[:2]
    assert max(H, W) == 1400
    # recover the view transform from the raster corners: the raster spans x 0..200 m, y 0..-100 m
    # with a 3 % margin of the larger extent (200 m) on every side -> 6 m; 212 m over 1400 px.
    px_m = 212.0 / 1400.0

    def to_px(x, y):
        return int(round((x - (X0 - 6.0)) / px_m)), int(round(((Y0 + 6.0) - y) / px_m))

    # the void renders black (LiDAR intensity: 0 = no return); the path runs through it at y = -50,
    # so look at its lower part
    c, r = to_px(X0 + 115.0, Y0 - 57.0)
    assert img[r, c].max() < 10
    # ground renders by the 0..p99 stretch: 95 of ~199 -> ~122 grey, and brighter to the east
    c, r = to_px(X0 + 60.0, Y0 - 90.0)
    assert 105 < int(img[r, c, 1]) < 140
    c2, r2 = to_px(X0 + 190.0, Y0 - 90.0)
    assert int(img[r2, c2, 1]) > 240
    # each area's dot is drawn in its urgency colour at its world position
    for a in areas:
        c, r = to_px(a.x_w, a.y_w)
        assert np.abs(img[r, c].astype(int) - np.array(URGENCY_COLOURS_BGR[a.urgency])).max() < 40, a.urgency
    # the flight path is cyan (BGR 255, 255, 0) where no area sits
    c, r = to_px(X0 + 80.0, Y0 - 50.0)
    assert tuple(int(v) for v in img[r, c]) == (255, 255, 0)


def test_report_without_raster_or_areas(tmp_path):
    s = write_report([], tmp_path / "r.html", {}).read_text()
    assert "No areas." in s and "No funnel recorded." in s
    assert len(re.findall(r'src="data:image/png;base64,', s)) == 1


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
          "--disable-background-networking", "--disable-component-update", "--disable-sync"]
# The browser itself phones home (time, updates, accounts) even with the flags above; these hosts are
# Chromium's own, never the page's.
_BROWSER_HOSTS = re.compile(r"^https?://([a-z0-9-]+\.)*(google\.com|googleapis\.com|gvt1\.com|gstatic\.com)[/:]")


def _page_requests(browser, page, tmp_path, tag):
    netlog = tmp_path / f"netlog_{tag}.json"
    proc = subprocess.run(
        [browser, *_FLAGS, f"--user-data-dir={tmp_path / ('profile_' + tag)}", f"--log-net-log={netlog}",
         "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=90,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    urls = set(re.findall(r'"url":"([^"]+)"', netlog.read_text(errors="replace")))
    return proc.stdout, {u for u in urls if u.startswith(("http:", "https:", "ws:", "wss:", "ftp:"))
                         and not _BROWSER_HOSTS.match(u)}


@pytest.mark.skipif(_chromium() is None, reason="chromium not installed")
def test_report_loads_in_headless_chromium_without_requests(tmp_path):
    browser = _chromium()
    page = write_report(_areas(), tmp_path / "report.html", _overview())
    dom, requests = _page_requests(browser, page, tmp_path, "report")
    assert requests == set()
    assert 'id="overview-img"' in dom and dom.count('id="area-') == 3
    assert "Ranked areas" in dom and html.escape(STEM, quote=False) in dom
    # control: the same probe does see a page that fetches (so the check above can fail)
    canary = tmp_path / "canary.html"
    canary.write_text('<!DOCTYPE html><html><body><img src="http://127.0.0.1:9/canary.png"></body></html>')
    _dom, requests = _page_requests(browser, canary, tmp_path, "canary")
    assert "http://127.0.0.1:9/canary.png" in requests


def test_overview_accepts_a_geometry_raster():
    from levee_inspect.geometry.rasters import Raster

    ov = _overview()
    as_obj = dict(ov, raster=Raster(ov["raster"], X0, Y0, 0.5, CRS))
    del as_obj["raster_geotransform"]
    assert render_overview_png(_areas(), as_obj) == render_overview_png(_areas(), ov)
