"""The flight-level water-plume detector (imaging/water_plume.py, stages/plume.py): synthetic
mosaics with a water body and a plume at its bank; per-frame offset levelling; the steps the stage
calls (frames sampled through ortho's poses and boresight fit, the water source chosen by evidence,
the plumes.json area records); the export of the plume areas (GeoJSON / KML / report); and the
stage on the 12-frame Devils River subset (real, non-radiometric; marked `shared`).

Run as a script on a finished run folder to measure a run and draw the figure of docs/devils_river.md:
    python tests/stages/test_plume_stage.py RUN_OUT [--figure docs/img/devils_plume.png]
It prints the water_plume areas, their overlap with the heuristic plume region of
benchmarks/devils_river_flight.py (classify_areas' rule, repeated in heuristic_plume below) and
where the other plume areas lie."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.rasters import Raster
from levee_inspect.imaging import water_plume as wp

REPO = Path(__file__).resolve().parents[2]
CELL = 0.1


def _scene(plume: float = 0.0, seed: int = 0, shape=(300, 220), bank_col: int = 150, radius: int = 30):
    """Land (textured, values 20 +- 3) west of col 40 and east of bank_col; a river of 10 +- 0.05
    between; optionally a half disc of `plume` (+ warm / - cold) against the east bank."""
    import cv2

    rng = np.random.default_rng(seed)
    rows, cols = shape
    land = 20 + cv2.GaussianBlur(rng.normal(0, 12, shape).astype(np.float32), (0, 0), 1.5)
    v = land.copy()
    water = np.zeros(shape, bool)
    water[:, 40:bank_col] = True
    v[water] = (10 + rng.normal(0, 0.05, water.sum())).astype(np.float32)
    rr, cc = np.mgrid[:rows, :cols]
    disc = water & ((rr - rows // 2) ** 2 + (cc - bank_col) ** 2 <= radius ** 2)
    v[disc] += plume
    v[:5] = np.nan  # an unseen strip, as at a mosaic's edge
    return v.astype(np.float32), water, disc


def test_warm_plume_at_the_bank_is_found_with_its_area_and_place():
    cfg = wp.PlumeConfig()
    v, water_true, disc = _scene(plume=1.0)
    water, info = wp.water_from_thermal(v, CELL, cfg)
    assert info["source"] == "thermal"
    inter = (water & water_true).sum()
    assert inter / water_true[5:].sum() > 0.95 and (water & ~water_true).sum() / water_true.sum() < 0.05
    labels, found = wp.find_plumes(v, water, CELL, "warm", cfg)
    assert len(found) == 1
    p = found[0]
    true_m2 = disc.sum() * CELL ** 2
    assert abs(p["area_m2"] - true_m2) / true_m2 < 0.2, (p["area_m2"], true_m2)
    rr, cc = np.nonzero(labels == 1)
    tr, tc = np.nonzero(disc)
    assert abs(rr.mean() - tr.mean()) < 3 and abs(cc.mean() - tc.mean()) < 3
    assert p["sign"] == "warm" and p["bank_m"] <= cfg.bank_m
    assert p["contrast"] == pytest.approx(1.0, abs=0.25) and p["level"] == pytest.approx(10.0, abs=0.05)
    ring = wp.outline_cells(labels == 1)
    assert len(ring) >= 4 and ring[:, 1].min() >= 40 - 1


def test_uniform_water_gives_no_plume_and_the_wrong_sign_is_not_found():
    cfg = wp.PlumeConfig()
    v, _w, _d = _scene(plume=0.0, seed=1)
    water, _ = wp.water_from_thermal(v, CELL, cfg)
    assert water.sum() * CELL ** 2 > 200
    for pol in ("warm", "cold", "both"):
        assert wp.find_plumes(v, water, CELL, pol, cfg)[1] == []
    v, _w, _d = _scene(plume=1.0, seed=2)
    water, _ = wp.water_from_thermal(v, CELL, cfg)
    assert wp.find_plumes(v, water, CELL, "cold", cfg)[1] == []


def test_cold_polarity_finds_a_cold_plume_and_both_finds_it_too():
    cfg = wp.PlumeConfig()
    v, _w, disc = _scene(plume=-0.8, seed=3)
    water, _ = wp.water_from_thermal(v, CELL, cfg)
    labels, found = wp.find_plumes(v, water, CELL, "cold", cfg)
    assert len(found) == 1 and found[0]["sign"] == "cold" and found[0]["contrast"] < -0.5
    true_m2 = disc.sum() * CELL ** 2
    assert abs(found[0]["area_m2"] - true_m2) / true_m2 < 0.2
    assert wp.find_plumes(v, water, CELL, "warm", cfg)[1] == []
    assert [d["sign"] for d in wp.find_plumes(v, water, CELL, "both", cfg)[1]] == ["cold"]


def test_a_plume_away_from_the_bank_or_too_small_is_not_reported():
    cfg = wp.PlumeConfig()
    v, water, _d = _scene(plume=0.0, seed=4)
    rr, cc = np.mgrid[: v.shape[0], : v.shape[1]]
    mid = (rr - 150) ** 2 + (cc - 95) ** 2 <= 25 ** 2  # mid-river, 3.5 m from either bank
    small = (rr - 60) ** 2 + (cc - 149) ** 2 <= 8 ** 2  # at the bank, 2 m2 < min_area_m2
    v = v.copy()
    v[mid | small] += 1.0
    found = wp.find_plumes(v, water, CELL, "warm", cfg)[1]
    assert found == []
    found = wp.find_plumes(v, water, CELL, "warm", cfg.model_copy(update={"bank_m": 5.0}))[1]
    assert len(found) == 1 and found[0]["area_m2"] > 15


def test_levelling_recovers_per_frame_offsets():
    rng = np.random.default_rng(5)
    field = rng.normal(0, 1, 4000).astype(np.float32)
    true = rng.normal(0, 8, 10)
    true -= true.mean()
    samples = []
    for i in range(10):
        idx = np.arange(i * 300, i * 300 + 1000)  # 70 % overlap with the next frame
        val = field[idx] + true[i] + rng.normal(0, 0.2, idx.size)
        samples.append(wp.FrameSamples(idx, val.astype(np.float32), np.zeros(idx.size, np.float32)))
    off, info = wp.level_offsets(samples)
    off2, _i = wp.level_offsets(samples, cols=400)
    np.testing.assert_allclose(off2, off)
    assert info["pairs"] >= 9
    np.testing.assert_allclose(off, true, atol=0.1)
    grid = wp.work_grid((0, 0, 400 * CELL, 10 * CELL), CELL)
    vals, win = wp.compose(grid, samples, off)
    seen = np.isfinite(vals.ravel())
    assert np.abs(vals.ravel()[seen] - field[: seen.size][seen]).max() < 1.0


def test_export_writes_plumes_as_their_own_kind(tmp_path):
    """plumes.json -> HazardArea records of kind water_plume, ranked P1.. after the spots, in the
    GeoJSON, the KML and the report; relative flights never say deg C."""
    from levee_inspect.io.artifacts import plume as plume_art
    from levee_inspect.io.hazards import HazardArea
    from levee_inspect.io.outputs import write_outputs
    from levee_inspect.stages.export import Export, ExportConfig

    v, water, _d = _scene(plume=30.0, seed=6)
    labels, found = wp.find_plumes(v, water, CELL, "warm", wp.PlumeConfig())
    ring = [[-100.99, 29.9], [-100.9899, 29.9], [-100.9899, 29.9001], [-100.99, 29.9]]
    rec = {"units": "relative", "polarity": "warm", "enabled": True, "water": {"source": "thermal", "water_m2": 300.0},
           "areas": [{"rank": 1, "area_id": "plume_01", "kind": "water_plume", "sign": "warm", "center_w": [1.0, 2.0, 3.0],
                      "lon_deg": -100.98995, "lat_deg": 29.90005, "outline_lonlat": ring, "area_m2": found[0]["area_m2"],
                      "contrast": found[0]["contrast"], "peak_contrast": found[0]["peak"], "level": found[0]["level"],
                      "spread": found[0]["spread"], "excess_sigma": found[0]["excess_sigma"], "score": found[0]["score"],
                      "bank_m": 0.1, "frames": ["f1", "f2"], "frame_shares": [1.0, 0.4], "best_frame": "f1",
                      "water_source": "thermal", "urgency": "medium"}]}
    plume_art.write_plumes(tmp_path, rec, v, water, labels)
    plumes = Export(ExportConfig())._plume_areas(tmp_path, {"crs": "EPSG:32614"})
    assert len(plumes) == 1 and plumes[0].extra["kind"] == "water_plume" and plumes[0].chips["thermal"].ndim == 3
    spot = HazardArea(rank=1, area_id="7", lon_deg=-100.9898, lat_deg=29.9002, area_m2=0.1, urgency="high", crs="EPSG:32614")
    out = write_outputs([plumes[0], spot], tmp_path / "out", "t")
    feats = json.loads(out["geojson"].read_text())["features"]
    assert [f["properties"].get("extra", {}).get("kind") for f in feats] == [None, "water_plume"]
    pp = feats[1]["properties"]
    assert pp["rank"] == 1 and pp["class_hint"] == "water_plume" and pp["frames"] == ["f1", "f2"]
    ex = pp["extra"]
    assert ex["water_source"] == "thermal" and ex["sign"] == "warm" and ex["contrast"] == pytest.approx(pp["delta_t_c"])
    assert "relative" in ex["contrast_units"] and "not deg C" in ex["units"] and "seen in 2 frames" in ex["evidence"]
    kml = out["kml"].read_text()
    assert "Water plume P1" in kml and "<Data name=\"kind\">" in kml
    html = out["report"].read_text()
    assert 'id="plume-1"' in html and 'id="area-1"' in html and "Water plumes" in html
    assert "deg C against" not in html


# --------------------------------------------------------------------- the steps the stage calls:
# frames through ortho's poses, the water source by evidence, the plumes.json area records

X0, Y0 = 500000.0, 4000030.0  # EPSG:32652, the sample flight's zone
CRS = "EPSG:32652"


def _grid(shape=(300, 220)):
    return wp.work_grid((X0, Y0 - shape[0] * CELL, X0 + shape[1] * CELL, Y0), CELL)


def _lidar(water: np.ndarray | None, shape=(300, 220), cell: float = 0.5) -> dict:
    """LiDAR rasters at `cell` over the grid: every cell returns alike, except voids (no return)
    where `water` (on the working grid) is."""
    k = int(round(cell / CELL))
    nr, nc = shape[0] // k, shape[1] // k
    void = np.zeros((nr, nc), bool) if water is None else water[: nr * k, : nc * k].reshape(nr, k, nc, k).all(axis=(1, 3))
    count = np.where(void, 0, 10).astype(np.int32)
    inten = np.where(void, np.nan, 0.5).astype(np.float32)

    def r(a):
        return Raster(a, X0, Y0, cell, CRS)

    return {"dsm_m": r(np.zeros((nr, nc), np.float32)), "intensity": r(inten), "count": r(count),
            "void": r(void), "water_count": r(np.zeros((nr, nc), np.int32))}


def test_lidar_water_cells_are_the_water_when_the_surface_is_lidar():
    cfg = wp.PlumeConfig()
    v, water_true, _disc = _scene(seed=1)
    grid = _grid()
    covered = np.isfinite(v)
    water, info = wp.select_water(cfg, _lidar(water_true), "lidar", grid, np.zeros(v.shape, np.float32), v, covered)
    assert info["source"] == "lidar" and "tried_first" not in info
    inside = (water & water_true).sum() / (water_true & covered).sum()
    assert inside > 0.95 and (water & ~water_true).sum() < 0.02 * water_true.sum()
    assert info["water_m2"] == pytest.approx(water.sum() * CELL ** 2)
    # the water's level and spread come with the mask: the river is 10 +- 0.05
    assert info["level_median"] == pytest.approx(10.0, abs=0.05) and 0 < info["spread"] < 0.2


def test_a_source_without_evidence_falls_through_to_the_thermal_rule_and_says_so():
    cfg = wp.PlumeConfig()
    v, water_true, _disc = _scene(seed=2)
    grid = _grid()
    covered = np.isfinite(v)
    z = np.zeros(v.shape, np.float32)
    water, info = wp.select_water(cfg, _lidar(None), "lidar", grid, z, v, covered)
    assert info["source"] == "thermal" and len(info["tried_first"]) == 1
    assert info["tried_first"][0].startswith("lidar: 0.0 m2 of LiDAR water cells")
    assert (water & water_true).sum() / (water_true & covered).sum() > 0.95
    # asked for lidar only: no fall-through, an empty mask and no level
    water, info = wp.select_water(cfg.model_copy(update={"water_source": "lidar"}), _lidar(None), "lidar", grid,
                                  z, v, covered)
    assert info["source"] == "lidar" and not water.any() and "level_median" not in info
    # a DEM that does not reach under the mosaic has no low area: thermal, with the DEM's try recorded
    _w, info = wp.select_water(cfg, _lidar(None), "dem", grid, np.full(v.shape, np.nan, np.float32), v, covered)
    assert info["source"] == "thermal" and info["tried_first"] == ["dem: no low area"]
    # a DEM 2 m lower under the river: the DEM's low area is the water
    water, info = wp.select_water(cfg, _lidar(None), "dem", grid, np.where(water_true, -2.0, 0.0).astype(np.float32),
                                  v, covered)
    assert info["source"] == "dem" and (water == (water_true & covered)).mean() > 0.99
    # water_source thermal ignores the LiDAR's water cells
    _w, info = wp.select_water(cfg.model_copy(update={"water_source": "thermal"}), _lidar(water_true), "lidar",
                               grid, z, v, covered)
    assert info["source"] == "thermal" and "tried_first" not in info


def test_area_records_carry_the_outline_in_both_crs_the_frames_and_the_urgency():
    from levee_inspect.geometry.georef import to_wgs84

    cfg = wp.PlumeConfig()
    v, water_true, disc = _scene(plume=1.0, seed=3)
    grid = _grid()
    labels, found = wp.find_plumes(v, water_true & np.isfinite(v), CELL, "warm", cfg)
    assert len(found) == 1
    n = grid.rows * grid.cols
    east = np.flatnonzero((np.arange(n) % grid.cols) >= 110)  # frame "b" sees the east half
    samples = [wp.FrameSamples(np.arange(n), np.zeros(n, np.float32), np.ones(n, np.float32)),
               wp.FrameSamples(east, np.zeros(east.size, np.float32), np.zeros(east.size, np.float32))]
    _vals, winner = wp.compose(grid, samples)
    z = np.full(v.shape, 3.0, np.float32)
    z[labels == 1] = np.nan  # no height under the plume: the median height stands in
    recs = wp.area_records(found, labels, grid, z, 7.5, samples, winner, ["a", "b"], CRS, "thermal",
                           cfg.model_copy(update={"high_area_m2": 1e6}), kind="water_plume")
    assert len(recs) == 1
    a = recs[0]
    assert (a["rank"], a["area_id"], a["kind"], a["sign"], a["water_source"]) == (1, "plume_01", "water_plume",
                                                                                   "warm", "thermal")
    assert a["urgency"] == "medium" and a["area_m2"] == round(found[0]["area_m2"], 3)
    assert a["frames"] == ["a", "b"] and a["frame_shares"] == [1.0, 1.0] and a["best_frame"] == "b"
    # the point: the plume's cell centre, at z_med; lon/lat its WGS84 position
    r, c = found[0]["cell"]
    assert a["center_w"] == pytest.approx([X0 + (c + 0.5) * CELL, Y0 - (r + 0.5) * CELL, 7.5])
    lon, lat, _h = to_wgs84(CRS, [a["center_w"]])
    assert (a["lon_deg"], a["lat_deg"]) == pytest.approx((lon[0], lat[0]), abs=1e-12)
    # the outline: around the disc in the flight CRS, the same ring closed in lon/lat
    ring = np.asarray(a["outline_w"])
    tr, tc = np.nonzero(disc)
    assert len(ring) >= 4 and abs(ring[:, 0].mean() - (X0 + (tc.mean() + 0.5) * CELL)) < 1.0
    ll = a["outline_lonlat"]
    assert len(ll) == len(ring) + 1 and ll[0] == ll[-1]
    lon, lat, _h = to_wgs84(CRS, np.c_[ring, np.zeros(len(ring))])
    np.testing.assert_allclose(np.asarray(ll[:-1]), np.c_[lon, lat], atol=1e-12)
    high = wp.area_records(found, labels, grid, z, 7.5, samples, winner, ["a", "b"], CRS, "thermal",
                           cfg.model_copy(update={"high_area_m2": 1.0}), kind="water_plume")
    assert high[0]["urgency"] == "high"
    assert wp.area_records([], labels * 0, grid, z, 7.5, samples, winner, ["a", "b"], CRS, "thermal", cfg,
                           kind="water_plume") == []


def _nadir_frame(x: float, y: float, h: float):
    """A nadir camera at (x, y, h): image x east, image y south."""
    R_wc = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    img = np.tile(np.arange(160, dtype=np.float32), (128, 1))  # value = image column
    return np.array([x, y, h]), R_wc, img


def test_sample_frames_goes_through_the_boresight_correction_and_skips_frames_out_of_view():
    cam = CameraModel(width=160, height=128, focal_m=0.01, pixel_size_m=17e-6, cx=79.5, cy=63.5)
    grid = wp.work_grid((X0, Y0 - 30.0, X0 + 30.0, Y0), CELL)
    z = np.zeros(grid.shape, np.float32)
    cx, cy, h = X0 + 15.0, Y0 - 15.0, 20.0
    frames = [_nadir_frame(cx, cy, h), _nadir_frame(X0 + 500.0, cy, h)]
    plain = wp.sample_frames(grid, z, cam, iter(frames), 0.0, 0.0, 0.0)
    zero = wp.sample_frames(grid, z, cam, iter(frames), 0.0, 0.0, 0.0, [0.0, 0.0, 0.0])
    assert len(plain) == 2 and plain[1].idx.size == 0  # the second frame sees none of the grid
    np.testing.assert_array_equal(plain[0].idx, zero[0].idx)
    np.testing.assert_array_equal(plain[0].val, zero[0].val)
    # the footprint: h x width / fx wide, centred under the camera; the value is the image column
    xy = grid.xy_of(plain[0].idx // grid.cols, plain[0].idx % grid.cols)
    width = h * cam.width / cam.fx
    assert np.ptp(xy[:, 0]) == pytest.approx(width, abs=3 * CELL)
    assert xy[:, 0].mean() == pytest.approx(cx, abs=CELL) and xy[:, 1].mean() == pytest.approx(cy, abs=CELL)
    u = (xy[:, 0] - cx) / h * cam.fx + cam.cx
    assert np.median(np.abs(plain[0].val - u)) < 0.5
    # a 3 deg boresight about the camera's y axis (image down = south) turns the view east by
    # h tan 3 deg: the corrected frame lands that far east on the grid
    turned = wp.sample_frames(grid, z, cam, iter(frames[:1]), 0.0, 0.0, 0.0, [0.0, 3.0, 0.0])
    xy_t = grid.xy_of(turned[0].idx // grid.cols, turned[0].idx % grid.cols)
    shift = xy_t[:, 0].mean() - xy[:, 0].mean()
    assert shift == pytest.approx(h * np.tan(np.deg2rad(3.0)), rel=0.1)
    assert abs(xy_t[:, 1].mean() - xy[:, 1].mean()) < CELL


# --------------------------------------------------------------------- the Devils River subset


def _builder():
    spec = importlib.util.spec_from_file_location("devils_river_flight", REPO / "benchmarks" / "devils_river_flight.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def heuristic_plume(a: np.ndarray, res: float) -> np.ndarray:
    """The plume region of benchmarks/devils_river_flight.py classify_areas (its stated rule, on
    the run's thermal_ortho.tif)."""
    return _builder().heuristic_water_plume(a, res)[3]


def measure(run_out: Path, plume_entry: Path | None = None, figure: Path | None = None) -> dict:
    """Overlap of the run's water_plume areas (hazards.geojson outlines, or plumes.json of a plume
    cache entry) with the heuristic plume region, on the ortho mosaic's grid."""
    import cv2
    import rasterio
    from pyproj import CRS, Transformer

    with rasterio.open(run_out / "thermal_ortho.tif") as ds:
        a = ds.read(1).astype(np.float32)
        tr, crs = ds.transform, ds.crs.to_wkt()
    res = tr.a
    heur = heuristic_plume(a, res)
    if plume_entry is not None:
        polys = [(p["rank"], np.asarray(p["outline_w"]), p) for p in json.loads((plume_entry / "plumes.json").read_text())["areas"]]
    else:
        to_w = Transformer.from_crs(CRS.from_epsg(4326), CRS.from_wkt(crs), always_xy=True)
        feats = json.loads((run_out / "hazards.geojson").read_text())["features"]
        polys = []
        for f in feats:
            if (f["properties"].get("extra") or {}).get("kind") != "water_plume":
                continue
            ll = np.asarray(f["geometry"]["coordinates"][0])
            props = dict(f["properties"], contrast=f["properties"]["extra"]["contrast"])
            polys.append((props["rank"], np.c_[to_w.transform(ll[:, 0], ll[:, 1])], props))
    inv = ~tr
    out = {"heuristic_plume_m2": float(heur.sum() * res * res), "areas": []}
    union = np.zeros(a.shape, np.uint8)
    for rank, xy, props in polys:
        px = np.array([inv @ (x, y) for x, y in xy], np.float64)
        m = np.zeros(a.shape, np.uint8)
        cv2.fillPoly(m, [np.round(px).astype(np.int32)], 1)
        union |= m
        ov = float((m.astype(bool) & heur).sum() * res * res)
        am = float(m.sum() * res * res)
        out["areas"].append({"rank": rank, "area_m2": props.get("area_m2"), "outline_m2": am, "overlap_m2": ov,
                             "overlap_pct_of_area": 100 * ov / max(am, 1e-9), "contrast": props.get("contrast"),
                             "frames": len(props.get("frames", []))})
    ov = float((union.astype(bool) & heur).sum() * res * res)
    out.update(overlap_m2=ov, overlap_pct_of_heuristic=100 * ov / max(out["heuristic_plume_m2"], 1e-9),
               overlap_pct_of_areas=100 * ov / max(float(union.sum() * res * res), 1e-9),
               areas_overlapping=sum(x["overlap_m2"] > 0 for x in out["areas"]),
               areas_elsewhere=[x["rank"] for x in out["areas"] if x["overlap_m2"] == 0])
    if figure is not None:
        fin = np.isfinite(a)
        lo, hi = np.percentile(a[fin], [1, 99.5])
        g = np.clip((np.nan_to_num(a, nan=lo) - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
        vis = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
        vis[~fin] = (90, 90, 90)
        hh = heur & ~union.astype(bool)
        vis[hh] = (0.55 * vis[hh] + [0, 60, 130]).astype(np.uint8)  # orange tint: the heuristic only
        cs, _ = cv2.findContours(heur.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(vis, cs, -1, (0, 140, 255), 3)
        for rank, xy, _p in polys:
            px = np.round(np.array([inv @ (x, y) for x, y in xy])).astype(np.int32)
            cv2.polylines(vis, [px], True, (255, 255, 0), 5, cv2.LINE_AA)
            c = px.mean(axis=0).astype(int)
            cv2.putText(vis, f"P{rank}", (int(c[0]) + 30, int(c[1])), cv2.FONT_HERSHEY_SIMPLEX, 3.0, (0, 0, 0), 12)
            cv2.putText(vis, f"P{rank}", (int(c[0]) + 30, int(c[1])), cv2.FONT_HERSHEY_SIMPLEX, 3.0, (255, 255, 0), 5)
        sc = 1400 / max(vis.shape[:2])
        vis = cv2.resize(vis, None, fx=sc, fy=sc, interpolation=cv2.INTER_AREA)
        if plume_entry is not None and (plume_entry / "plume_grid.npz").exists():
            # right: the plume stage's levelled working mosaic, water mask blue, plumes orange
            with np.load(plume_entry / "plume_grid.npz") as z:
                v, w, lab = z["values"], z["water"], z["labels"]
            f2 = np.isfinite(v)
            lo, hi = np.percentile(v[f2], [1, 99.5])
            g2 = np.clip((np.nan_to_num(v, nan=lo) - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
            p2 = cv2.cvtColor(g2, cv2.COLOR_GRAY2BGR)
            p2[~f2] = (90, 90, 90)
            p2[w & (lab == 0)] = (0.55 * p2[w & (lab == 0)] + [110, 45, 0]).astype(np.uint8)
            p2[lab > 0] = (0.45 * p2[lab > 0] + [0, 90, 150]).astype(np.uint8)
            p2 = cv2.resize(p2, (vis.shape[1], vis.shape[0]), interpolation=cv2.INTER_AREA)
            vis = np.hstack([vis, np.full((vis.shape[0], 12, 3), 255, np.uint8), p2])
        cv2.imwrite(str(figure), vis)
    return out


@pytest.mark.shared
def test_devils_river_subset_plume_comes_out_at_the_east_bank(tmp_path):
    """12 real frames (20-31) with the plume in view: thermal-only, relative counts, winter config
    and the flat water surface of docs/devils_river.md; the plume stage finds a warm water_plume at
    the bank, over the heuristic plume region, and writes no deg C."""
    dv = _builder()
    if not (dv.dataset_dir() / "devils_cameras.txt").is_file():
        pytest.skip(f"shared dataset absent: {dv.dataset_dir()}")
    flight = tmp_path / "flight"
    dv.build(flight, n_frames=12, first=20)
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", "run", str(flight), "-c", str(REPO / "configs" / "base.yaml"),
                        "-c", str(REPO / "configs" / "winter.yaml"), "--set", "lidar.flat_ground_h_m=300",
                        "--until", "plume", "--out", str(out), "--cache-dir", str(tmp_path / "cache"), "--no-progress",
                        "--executor", "serial"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((out / "run.json").read_text())["plume"]
    assert rec["units"] == "relative" and rec["polarity"] == "warm" and rec["water"]["source"] == "thermal"
    assert rec["levelling"]["pairs"] >= 11 and rec["water"]["water_m2"] > 150
    areas = rec["areas"]
    assert 1 <= len(areas) <= 2
    top = areas[0]
    assert top["sign"] == "warm" and top["area_m2"] >= 10 and top["bank_m"] <= 1.0 and top["contrast"] > 0
    entry = next(p.parent for p in (tmp_path / "cache" / "objects" / "plume").rglob("plumes.json"))
    m = measure(out, entry)
    assert m["areas"][0]["overlap_pct_of_area"] > 50, m
    assert "deg C" not in json.dumps(rec)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="measure a run's water_plume areas against the heuristic plume")
    ap.add_argument("run_out", type=Path)
    ap.add_argument("--entry", type=Path, default=None, help="a plume cache entry (plumes.json) instead of the GeoJSON")
    ap.add_argument("--figure", type=Path, default=None)
    a = ap.parse_args()
    print(json.dumps(measure(a.run_out, a.entry, a.figure), indent=1))
