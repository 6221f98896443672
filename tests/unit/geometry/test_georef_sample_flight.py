"""Georeferencing on the simulator's sample flight (sample_data/, skipped while it is absent).

With the TRUE poses (truth/frames.csv) and the TRUE thermal mounting (truth/extrinsics.yaml),
the centroid pixel of each hazard seen whole in a frame, cast onto the truth DSM, must land within
0.2 m of the centre of its truth polygon; and build_frame_table must read the flight with no skip.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
SAMPLE = REPO / "sample_data"


def _sample_or_skip() -> Path:
    if not (SAMPLE / "flight.yaml").is_file() or not (SAMPLE / "truth" / "frames.csv").is_file():
        pytest.skip("sample_data/ (simulated flight with truth) not present")
    return SAMPLE


def _truth_dsm(root: Path):
    from pyproj import CRS

    from levee_inspect.geometry.rasters import Raster

    meta = json.loads((root / "truth" / "dsm.json").read_text())
    z = np.load(root / "truth" / "dsm.npy")
    res = float(meta["res_m"])
    # dsm.json gives cell centres; Raster wants the north-west corner
    return Raster(
        z.astype(np.float32),
        float(meta["x0_m"]) - res / 2,
        float(meta["y0_m"]) + res / 2,
        res,
        CRS.from_user_input(meta["crs"]),
    )


def _truth_polygons(root: Path, crs):
    from pyproj import Transformer
    from shapely.geometry import Polygon

    tr = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    out = []
    for f in json.loads((root / "truth" / "hazards.geojson").read_text())["features"]:
        if not f["properties"].get("is_hazard"):
            continue
        lon, lat = np.asarray(f["geometry"]["coordinates"][0]).T
        e, n = tr.transform(lon, lat)
        out.append((f["properties"]["id"], Polygon(np.stack([e, n], 1))))
    return out


def test_sample_flight_frame_table_has_no_skip():
    root = _sample_or_skip()
    from levee_inspect.io.events import read_triggers
    from levee_inspect.io.flight import load_flight
    from levee_inspect.io.frames import build_frame_table
    from levee_inspect.io.pos import Trajectory

    fl = load_flight(root)
    tr = Trajectory.from_csv(fl.pos_path, fl.crs)
    rows, skipped = build_frame_table(fl, tr, read_triggers(fl.triggers_path))
    assert skipped == []
    assert len(rows) == len(fl.thermal_files) > 0
    truth = {r["file"]: r for r in csv.DictReader(open(root / "truth" / "frames.csv", newline=""))}
    for r in rows:
        t = truth[r["stem"] + ".tif"]
        assert r["rgb_file"] == t["rgb_file"]
        assert r["delta_t_s"] == pytest.approx(float(t["delta_t_logged_s"]), abs=1e-3)


def hazard_errors(root: Path) -> dict[str, list[float]]:
    """Per truth hazard id: the georeferencing errors (m) of its whole-in-frame sightings."""
    import cv2
    import yaml
    from shapely.geometry import Point

    from levee_inspect.geometry.georef import pixel_to_world
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.io.flight import load_flight

    fl = load_flight(root)
    ext = yaml.safe_load((root / "truth" / "extrinsics.yaml").read_text())
    mount = Mounting(
        lever_arm_m=fl.thermal_mount.lever_arm_m,
        boresight_deg=tuple(float(v) for v in ext["thermal_boresight_true_deg"]),
    )
    dsm = _truth_dsm(root)
    polys = _truth_polygons(root, fl.crs)
    assert polys
    cam = fl.thermal_cam
    errors: dict[str, list[float]] = {}
    for t in csv.DictReader(open(root / "truth" / "frames.csv", newline="")):
        imu = np.array([float(t["imu_x_m"]), float(t["imu_y_m"]), float(t["imu_z_m"])])
        pose = CameraPose.from_pos(
            imu, float(t["roll_deg"]), float(t["pitch_deg"]), float(t["yaw_deg"]), mount
        )
        np.testing.assert_allclose(
            pose.center_w, [float(t["cam_x_m"]), float(t["cam_y_m"]), float(t["cam_z_m"])], atol=2e-3
        )
        mask = cv2.imread(
            str(root / "truth" / "masks" / (Path(t["file"]).stem + ".png")), cv2.IMREAD_GRAYSCALE
        )
        if mask is None or not mask.any():
            continue
        n, lab, stats, cents = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8), connectivity=8)
        for k in range(1, n):
            x, y, w, h, area = stats[k]
            if x <= 1 or y <= 1 or x + w >= cam.width - 1 or y + h >= cam.height - 1 or area < 20:
                continue  # cut by the frame edge: its centroid is not the hazard's
            xyz = pixel_to_world(cam, pose, cents[k][None, :], dsm)[0]
            assert np.isfinite(xyz).all()
            p = Point(xyz[0], xyz[1])
            hid, poly = min(polys, key=lambda ip: ip[1].distance(p))
            gsd = cam.gsd_m(float(t["cam_z_m"]) - xyz[2])
            if abs(area * gsd * gsd - poly.area) > 0.25 * poly.area:
                continue  # partly hidden (by a tree, a roof) or merged with a neighbour
            c = poly.centroid
            errors.setdefault(hid, []).append(float(np.hypot(xyz[0] - c.x, xyz[1] - c.y)))
    return errors


def test_hazard_centres_georeference_within_0p2m():
    root = _sample_or_skip()
    errors = hazard_errors(root)
    assert errors, "no hazard seen whole in any frame"
    worst = {h: max(v) for h, v in errors.items()}
    assert max(worst.values()) < 0.2, worst


def hazard_pixel_distances(root: Path) -> tuple[int, float, int]:
    """(pixels tested, worst distance m to the nearest truth hazard polygon, hazards hit)."""
    import cv2
    import yaml
    from shapely import STRtree, points

    from levee_inspect.geometry.georef import pixel_to_world
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.io.flight import load_flight

    fl = load_flight(root)
    ext = yaml.safe_load((root / "truth" / "extrinsics.yaml").read_text())
    mount = Mounting(
        lever_arm_m=fl.thermal_mount.lever_arm_m,
        boresight_deg=tuple(float(v) for v in ext["thermal_boresight_true_deg"]),
    )
    dsm = _truth_dsm(root)
    polys = [p for _, p in _truth_polygons(root, fl.crs)]
    tree = STRtree(polys)
    n_px, worst, seen = 0, 0.0, set()
    for t in csv.DictReader(open(root / "truth" / "frames.csv", newline="")):
        mask = cv2.imread(
            str(root / "truth" / "masks" / (Path(t["file"]).stem + ".png")), cv2.IMREAD_GRAYSCALE
        )
        if mask is None or not mask.any():
            continue
        imu = np.array([float(t["imu_x_m"]), float(t["imu_y_m"]), float(t["imu_z_m"])])
        pose = CameraPose.from_pos(
            imu, float(t["roll_deg"]), float(t["pitch_deg"]), float(t["yaw_deg"]), mount
        )
        vv, uu = np.nonzero(mask)
        sel = slice(None, None, 3)
        uv = np.stack([uu[sel], vv[sel]], 1).astype(float)
        xyz = pixel_to_world(fl.thermal_cam, pose, uv, dsm)
        assert np.isfinite(xyz).all()
        pts = points(xyz[:, 0], xyz[:, 1])
        idx = tree.query_nearest(pts, return_distance=True, all_matches=False)
        d = idx[1]
        seen.update(int(i) for i in np.unique(idx[0][1]))
        n_px += len(pts)
        worst = max(worst, float(d.max()))
    return n_px, worst, len(seen)


def test_every_hazard_pixel_lands_on_its_polygon():
    """Stronger and covering hazards cut by the frame edge too: every hazard-mask pixel, cast
    with the true pose onto the truth DSM, lies within 0.2 m of a truth hazard polygon."""
    root = _sample_or_skip()
    n_px, worst, n_seen = hazard_pixel_distances(root)
    assert n_px > 0 and n_seen > 0
    assert worst < 0.2, worst
