"""LiDAR rasters, sampling-gap fill, ray-DSM georeferencing, world->pixel, rendering, WGS84."""

from __future__ import annotations

import numpy as np
import pytest

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.georef import (
    from_wgs84,
    pixel_to_world,
    render_raster_in_frame,
    to_wgs84,
    world_to_pixel,
)
from levee_inspect.geometry.pose import CameraPose, Mounting
from levee_inspect.geometry.rasters import Raster, fill_sampling_gaps, grid_for_bounds, rasterize_lidar
from levee_inspect.io.lidar import LidarChunk

E0, N0 = 500_000.0, 4_000_000.0


def chunk(x, y, z, inten, cls):
    n = len(x)
    return LidarChunk(
        np.asarray(x, float),
        np.asarray(y, float),
        np.asarray(z, float),
        (np.asarray(inten) * 255).astype(np.uint16),
        np.asarray(inten, np.float32),
        np.asarray(cls, np.uint8),
        np.full(n, np.nan),
        np.ones(n, np.uint8),
        np.ones(n, np.uint8),
        "t",
    )


# --- rasters ------------------------------------------------------------------------------------
def test_grid_and_cell_lookup():
    x0, y0, rows, cols = grid_for_bounds((10.2, 20.1, 13.9, 21.95), 0.5)
    assert (x0, y0, rows, cols) == (10.0, 22.0, 4, 8)
    r = Raster(np.arange(rows * cols, dtype=np.float32).reshape(rows, cols), x0, y0, 0.5)
    rr, cc = r.cell_of(np.array([[10.01, 21.99], [13.99, 20.01]]))
    assert (rr.tolist(), cc.tolist()) == ([0, 3], [0, 7])
    np.testing.assert_allclose(r.xy_of([0], [0]), [[10.25, 21.75]])
    assert np.isnan(r.sample(np.array([[9.0, 21.0]]))[0])
    # bilinear between the centres of cells 0 and 1 of row 0
    assert r.sample(np.array([[10.5, 21.75]]))[0] == pytest.approx(0.5)


def test_rasterize_dsm_dtm_intensity_count():
    # two chunks; cell (0,0) gets ground z=1 (i=0.2) and a canopy return z=5 (i=0.8)
    c1 = chunk([E0 + 0.1, E0 + 0.2], [N0 + 1.9, N0 + 1.8], [1.0, 5.0], [0.2, 0.8], [2, 1])
    c2 = chunk([E0 + 1.5, E0 + 0.3], [N0 + 1.5, N0 + 1.7], [2.0, 1.2], [0.5, 0.5], [9, 2])
    r = rasterize_lidar([c1, c2], (E0, N0, E0 + 2, N0 + 2), 1.0)
    assert r.count.values.tolist() == [[3, 1], [0, 0]]
    assert r.dsm_m.values[0, 0] == pytest.approx(5.0) and r.dsm_m.values[0, 1] == pytest.approx(2.0)
    assert np.isnan(r.dsm_m.values[1, 0])
    assert r.intensity_mean.values[0, 0] == pytest.approx(0.5)  # (0.2 + 0.8 + 0.5) / 3
    assert np.isnan(r.intensity_mean.values[1, 1])
    assert r.dtm_source == "ground_class"
    assert r.dtm_m.values[0, 0] == pytest.approx(1.1)  # mean of ground returns 1.0 and 1.2
    assert r.dtm_m.values[1, 1] == pytest.approx(1.1)  # filled from the nearest ground cell
    assert r.water_count.values[0, 1] == 1 and r.ground_count.values[0, 0] == 2
    assert r.void_fraction() == pytest.approx(0.5)


def test_morphological_dtm_without_ground_class():
    rng = np.random.default_rng(0)
    n = 40_000
    x = E0 + rng.uniform(0, 40, n)
    y = N0 + rng.uniform(0, 40, n)
    z = 0.05 * (x - E0)  # gentle slope
    tree = (np.hypot(x - E0 - 20, y - N0 - 20) < 2.0) & (rng.random(n) < 0.7)
    z = np.where(tree, z + 8.0, z)
    r = rasterize_lidar(
        [chunk(x, y, z, np.full(n, 0.5), np.ones(n))], (E0, N0, E0 + 40, N0 + 40), 1.0, dtm_window_m=7.0
    )
    assert r.dtm_source == "morphological"
    truth = 0.05 * (r.dsm_m.xy_of(*np.mgrid[0:40, 0:40])[..., 0] - E0)
    assert np.nanmax(r.dsm_m.values) > 8.0  # the tree is in the DSM
    assert np.nanmax(np.abs(r.dtm_m.values - truth)) < 0.6  # and not in the DTM


def test_fill_sampling_gaps_keeps_true_voids():
    rng = np.random.default_rng(1)
    cell = 0.1
    n = 8_000  # 40 returns / m2 on 10 m x 20 m except a 4 m x 4 m pond: 0.4 per 10 cm cell
    x = E0 + rng.uniform(0, 20, n)
    y = N0 + rng.uniform(0, 10, n)
    pond = (np.abs(x - E0 - 10) < 2) & (np.abs(y - N0 - 5) < 2)
    x, y = x[~pond], y[~pond]
    inten = np.full(len(x), 0.6, np.float32)
    r = rasterize_lidar(
        [chunk(x, y, np.zeros(len(x)), inten, np.ones(len(x)))], (E0, N0, E0 + 20, N0 + 10), cell
    )
    assert r.void_fraction() > 0.5  # at 10 cm most cells are empty
    filled, void = fill_sampling_gaps(r.intensity_mean, r.count)
    xy = r.count.xy_of(*np.mgrid[0 : r.count.shape[0], 0 : r.count.shape[1]])
    in_pond = (np.abs(xy[..., 0] - E0 - 10) < 1.5) & (np.abs(xy[..., 1] - N0 - 5) < 1.5)
    away = (np.abs(xy[..., 0] - E0 - 10) > 3.5) | (np.abs(xy[..., 1] - N0 - 5) > 3.5)
    interior = (xy[..., 0] > E0 + 1) & (xy[..., 0] < E0 + 19) & (xy[..., 1] > N0 + 1) & (xy[..., 1] < N0 + 9)
    assert void[in_pond].all() and np.isnan(filled.values[in_pond]).all()
    assert void[away & interior].mean() < 0.01
    np.testing.assert_allclose(filled.values[away & interior & ~void], 0.6, atol=1e-5)


def test_raster_npz_roundtrip(tmp_path):
    from pyproj import CRS

    r = Raster(np.random.default_rng(0).random((3, 4)).astype(np.float32), E0, N0, 0.25, CRS.from_epsg(32652))
    r.save_npz(tmp_path / "r.npz")
    q = Raster.load_npz(tmp_path / "r.npz")
    np.testing.assert_array_equal(q.values, r.values)
    assert (q.x0, q.y0, q.cell_m, q.crs.to_epsg()) == (E0, N0, 0.25, 32652)


# --- georeferencing -----------------------------------------------------------------------------
def synthetic_dsm(cell=0.05, n=1200):
    rows, cols = np.mgrid[0:n, 0:n]
    xx, yy = cols * cell, rows * cell
    z = 10 + 0.5 * np.sin(xx / 3) + 0.3 * np.cos(yy / 2) + 0.05 * xx
    return Raster(z.astype(np.float32), E0 - 30, N0 + 30, cell)


CAM = CameraModel(640, 512, 0.019, 17e-6, 321.3, 254.1, (-0.12, 0.03, 0.0008, -0.0006, 0.0))


def pose(alt=45.0, roll=2.0, pitch=-3.0, yaw=37.0):
    return CameraPose.from_pos(
        np.array([E0, N0, alt]), roll, pitch, yaw, Mounting((0.06, 0, 0.1), (0.5, 0.3, 1.0))
    )


def test_pixel_world_pixel_round_trip_under_0p1px():
    dsm = synthetic_dsm()
    uv = np.random.default_rng(0).uniform([0, 0], [639, 511], (3000, 2))
    for yaw in (37.0, 359.5, 181.0):
        p = pose(yaw=yaw)
        xyz = pixel_to_world(CAM, p, uv, dsm)
        assert np.isfinite(xyz).all()
        assert np.abs(xyz[:, 2] - dsm.sample(xyz[:, :2])).max() < 1e-4  # on the surface
        uv2, vis = world_to_pixel(CAM, p, xyz)
        assert vis.all()
        assert np.linalg.norm(uv2 - uv, axis=1).max() < 0.1


def test_nadir_centre_pixel_hits_below_camera():
    flat = Raster(np.full((400, 400), 5.0, np.float32), E0 - 20, N0 + 20, 0.1)
    p = CameraPose.from_pos(np.array([E0, N0, 35.0]), 0, 0, 90.0)
    xyz = pixel_to_world(CAM, p, np.array([[CAM.cx, CAM.cy]]), flat)[0]
    np.testing.assert_allclose(xyz, [E0, N0, 5.0], atol=1e-6)
    # image top = forward: heading east, the top edge of the image lies east of the camera
    top = pixel_to_world(CAM, p, np.array([[CAM.cx, 0.0]]), flat)[0]
    assert top[0] - E0 == pytest.approx(30.0 * CAM.cy * CAM.pixel_size_m / CAM.focal_m, rel=0.05)
    # gsd (paper eq. 1): one pixel = 30 m * 17 um / 19 mm = 2.68 cm on the ground
    a = pixel_to_world(CAM, p, np.array([[CAM.cx, CAM.cy], [CAM.cx + 1, CAM.cy]]), flat)
    assert np.linalg.norm(a[1] - a[0]) == pytest.approx(CAM.gsd_m(30.0), rel=0.02)


def test_holes_and_trees():
    z = np.full((400, 400), 2.0, np.float32)
    z[190:210, 190:210] = 12.0  # a 2 m tree crown right below the camera
    dsm = Raster(z, E0 - 20, N0 + 20, 0.1)
    p = CameraPose.from_pos(np.array([E0 + 0.05, N0 - 0.05, 40.0]), 0, 0, 0)
    centre = np.array([[CAM.cx, CAM.cy]])
    assert pixel_to_world(CAM, p, centre, dsm)[0, 2] == pytest.approx(12.0)  # first surface: the crown
    z2 = z.copy()
    z2[190:210, 190:210] = np.nan  # a void: the ray goes through and finds nothing below
    got = pixel_to_world(CAM, p, centre, Raster(z2, E0 - 20, N0 + 20, 0.1))
    assert np.isnan(got).all()
    z3 = np.full((400, 400), np.nan, np.float32)
    assert np.isnan(pixel_to_world(CAM, p, centre, Raster(z3, E0 - 20, N0 + 20, 0.1))).all()


def test_render_intensity_matches_projection():
    dsm = synthetic_dsm(cell=0.05, n=1000)
    rows, cols = np.mgrid[0:1000, 0:1000]
    inten = ((rows // 40 + cols // 40) % 2).astype(np.float32)  # 2 m checkerboard
    inten[500:540, 500:540] = np.nan  # a void
    vals = dsm.with_values(inten)
    small = CameraModel(160, 128, 0.019, 68e-6, 79.5, 63.5)
    p = CameraPose.from_pos(np.array([E0 - 5, N0 + 5, 40.0]), 1.0, -1.0, 20.0)
    img = render_raster_in_frame(small, p, vals, dsm)
    assert img.shape == (128, 160) and img.dtype == np.float32
    march = render_raster_in_frame(small, p, vals, dsm, method="march")
    both = np.isfinite(img) & np.isfinite(march)
    assert (img[both] == march[both]).mean() > 0.99
    # reference: each pixel's own ray-DSM hit, sampled
    vv, uu = np.mgrid[0:128, 0:160]
    xyz = pixel_to_world(small, p, np.stack([uu.ravel(), vv.ravel()], 1).astype(float), dsm)
    ref = vals.sample(xyz[:, :2], method="nearest").reshape(128, 160)
    same = np.isfinite(ref) & np.isfinite(img)
    assert (img[same] == ref[same]).mean() > 0.99
    assert np.isnan(img).any()  # the void shows as NaN
    # a render twice the size goes through the scaled camera
    assert render_raster_in_frame(small, p, vals, dsm, out_shape=(256, 320)).shape == (256, 320)


def test_wgs84_round_trip():
    xyz = np.array([[E0, N0, 31.5], [E0 + 1234.5, N0 - 77.25, -3.0]])
    lon, lat, h = to_wgs84("EPSG:32652", xyz)
    assert 128.9 < lon[0] < 129.1 and 36.0 < lat[0] < 36.2
    back = from_wgs84("EPSG:32652", lon, lat, h)
    np.testing.assert_allclose(back, xyz, atol=1e-6)


def test_open3d_outlier_removal():
    from levee_inspect.geometry.pointcloud import remove_outliers

    rng = np.random.default_rng(2)
    n = 3000
    x = E0 + rng.uniform(0, 10, n)
    y = N0 + rng.uniform(0, 10, n)
    z = rng.normal(0, 0.02, n)
    z[:5] = 40.0  # birds / multipath spikes
    keep = remove_outliers(x, y, z)
    assert not keep[:5].any() and keep[5:].mean() > 0.95
    r = rasterize_lidar(
        [chunk(x, y, z, np.full(n, 0.5), np.ones(n))], (E0, N0, E0 + 10, N0 + 10), 1.0, outliers=True
    )
    assert np.nanmax(r.dsm_m.values) < 1.0


def test_world_to_pixel_occlusion():
    z = np.full((400, 400), 2.0, np.float32)
    z[190:210, 190:210] = 12.0  # a 2 m tree crown
    dsm = Raster(z, E0 - 20, N0 + 20, 0.1)
    p = CameraPose.from_pos(np.array([E0 + 3.0, N0, 40.0]), 0, 0, 0)
    under = np.array([[E0 + 0.05, N0 - 0.05, 2.0]])  # ground point under the crown
    open_ground = np.array([[E0 + 6.0, N0 + 3.0, 2.0]])
    crown = np.array([[E0 + 0.05, N0 - 0.05, 12.0]])
    pts = np.concatenate([under, open_ground, crown])
    _, vis = world_to_pixel(CAM, p, pts)
    assert vis.all()  # without a DSM: geometry only
    _, vis = world_to_pixel(CAM, p, pts, dsm=dsm)
    assert vis.tolist() == [False, True, True]


def test_finite_stats_once_and_remembered():
    v = np.array([[1.0, np.nan, 3.0], [4.0, 5.0, np.nan]], dtype=np.float32)
    r = Raster(v, 0.0, 2.0, 1.0)
    lo, hi, med = r.finite_stats()
    assert (lo, hi) == (1.0, 5.0) and med == 1.0  # median over every 7th cell: the first one
    r.values = np.zeros((2, 3), dtype=np.float32)  # computed once: in-place changes are not seen
    assert r.finite_stats() == (1.0, 5.0, 1.0)
    assert Raster(np.full((2, 2), np.nan), 0.0, 2.0, 1.0).finite_stats() is None
    r2 = Raster(v, 0.0, 2.0, 1.0)
    r2.remember_stats((0.5, 9.0, 2.0))
    assert r2.finite_stats() == (0.5, 9.0, 2.0)
    # sampling gathers float32 cells and returns float64
    out = r.with_values(v).sample(np.array([[0.5, 1.5], [2.5, 0.5]]), method="nearest")
    assert out.dtype == np.float64 and out[0] == 1.0 and np.isnan(out[1])


def test_bilinear_sample_of_nan_points_is_nan_not_an_index_error():
    # a ray that left the DSM in one fixed-point iteration has a NaN position in the next one
    # (Devils River frames over flat ground crashed here with an int64-min index)
    from levee_inspect.geometry.rasters import Raster

    r = Raster(np.arange(20, dtype=np.float32).reshape(4, 5), 0.0, 4.0, 1.0, "")
    v = r.sample(np.array([[np.nan, 1.5], [2.5, np.nan], [2.5, 2.5], [np.inf, 1.0]]))
    assert np.isnan(v[0]) and np.isnan(v[1]) and np.isnan(v[3])
    assert v[2] == pytest.approx(r.sample(np.array([[2.5, 2.5]]))[0]) and np.isfinite(v[2])
