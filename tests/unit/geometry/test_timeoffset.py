"""Eq. 4 and the POS-velocity time-offset compensation, numbers worked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from levee_inspect.geometry.pose import CameraPose
from levee_inspect.geometry.timeoffset import eq4_shift_px, pos_shift_px, shifted_homography

# dt_i - dt_std = 0.2 s at 3 m/s = 0.6 m; GSD 30 m * 17 um / 19 mm = 0.026842 m -> 22.353 px
GSD = 30.0 * 17e-6 / 19e-3
D_PX = 0.6 / GSD


def test_eq4_by_hand():
    assert D_PX == pytest.approx(22.3529, abs=1e-3)
    m, n = eq4_shift_px(0.30, 0.10, 3.0, GSD, 30.0)
    assert m == pytest.approx(D_PX * np.sqrt(3) / 2)  # 19.358 rows
    assert n == pytest.approx(D_PX * 0.5)  # 11.176 cols
    m, n = eq4_shift_px(0.10, 0.10, 3.0, GSD, 77.0)
    assert (m, n) == (0.0, 0.0)
    m, n = eq4_shift_px(0.0, 0.2, 3.0, GSD, 90.0)
    assert m == pytest.approx(0.0, abs=1e-9) and n == pytest.approx(-D_PX)


def test_pos_shift_forward_flight_moves_crop_up_whatever_the_yaw():
    for yaw in (0.0, 37.0, 90.0, 215.0):
        pose = CameraPose.from_pos(np.zeros(3), 0.0, 0.0, yaw)
        v = 3.0 * np.array([np.sin(np.radians(yaw)), np.cos(np.radians(yaw)), 0.0])  # ENU, along the heading
        m, n = pos_shift_px(0.30, 0.10, v, pose.R_wc, GSD)
        assert m == pytest.approx(-D_PX, abs=1e-6)  # image top = forward
        assert n == pytest.approx(0.0, abs=1e-6)


def test_pos_shift_handles_crab():
    # heading north, wind pushes the aircraft east: ground track east -> shift to the image right
    pose = CameraPose.from_pos(np.zeros(3), 0.0, 0.0, 0.0)
    m, n = pos_shift_px(0.30, 0.10, np.array([3.0, 0.0, 0.5]), pose.R_wc, GSD)
    assert m == pytest.approx(0.0, abs=1e-6)
    assert n == pytest.approx(D_PX, abs=1e-6)


def test_shifted_homography():
    H = np.array([[4.0, 0, 100.0], [0, 4.0, 50.0], [0, 0, 1.0]])
    Hs = shifted_homography(H, d_m=-2.0, d_n=3.0)
    p = Hs @ np.array([10.0, 20.0, 1.0])
    assert p[:2].tolist() == pytest.approx([4 * 13 + 100, 4 * 18 + 50])


def test_bad_gsd_raises():
    with pytest.raises(ValueError):
        eq4_shift_px(0.1, 0.0, 3.0, 0.0, 0.0)


# ---- the per-frame "pose" model --------------------------------------------------------------

def _rig():
    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.pose import Mounting

    cam_t = CameraModel(640, 512, 19e-3, 17e-6, 319.5, 255.5)
    cam_r = CameraModel(1563, 1042, 16e-3, 14.96e-6, 781.0, 520.5)
    return cam_t, cam_r, Mounting((0.06, 0.0, 0.10)), Mounting((0.0, 0.0, 0.12))


def _flat(z, size=400.0, cell=0.5):
    from levee_inspect.geometry.rasters import Raster

    n = int(size / cell)
    return Raster(np.full((n, n), z, dtype=np.float32), -size / 2, size / 2, cell)


def test_with_boresight_equals_the_pose_built_with_that_mount():
    from levee_inspect.geometry.pose import Mounting
    from levee_inspect.geometry.timeoffset import with_boresight

    _, _, m_nom, _ = _rig()
    imu = np.array([1.0, 2.0, 30.0])
    nominal = CameraPose.from_pos(imu, 1.2, -2.0, 37.0, m_nom)
    b = (-0.2, 0.3, 0.8)
    want = CameraPose.from_pos(imu, 1.2, -2.0, 37.0, Mounting(m_nom.lever_arm_m, b))
    got = with_boresight(nominal, m_nom, b)
    assert np.allclose(got.R_wc, want.R_wc, atol=1e-12) and np.allclose(got.center_w, want.center_w)


def test_pose_homography_on_flat_ground_is_the_plane_homography():
    from levee_inspect.geometry.alignment import apply_h, ground_homography
    from levee_inspect.geometry.timeoffset import pose_homography

    cam_t, cam_r, m_t, m_r = _rig()
    pt = CameraPose.from_pos(np.array([0.36, 0.0, 30.0]), 0.9, -1.5, 90.0, m_t)  # 0.12 s later at 3 m/s
    pr = CameraPose.from_pos(np.zeros(3) + [0, 0, 30.0], 0.8, -1.4, 90.0, m_r)
    H = pose_homography(cam_t, pt, cam_r, pr, _flat(0.0))
    H_plane = ground_homography(cam_t, pt, cam_r, pr, 0.0)
    uv = np.array([[0.0, 0.0], [639.0, 511.0], [319.5, 255.5], [100.0, 400.0]])
    assert np.abs(apply_h(H, uv) - apply_h(H_plane, uv)).max() < 1e-3
    # no DSM: the plane ground_z; neither: a one-line error
    assert np.abs(apply_h(pose_homography(cam_t, pt, cam_r, pr, None, ground_z=0.0), uv) - apply_h(H_plane, uv)).max() < 1e-3
    with pytest.raises(ValueError):
        pose_homography(cam_t, pt, cam_r, pr, None)


def test_pose_homography_follows_an_attitude_change_the_shift_modes_cannot():
    # the same position, the thermal exposure 0.12 deg of roll later: the thermal centre's ground moves by
    # fx tan(0.12 deg) = 1117.6 * 0.0020944 = 2.34 thermal px across the track (image x), which no shift of
    # a fixed calibration along the velocity (zero here) reproduces
    from levee_inspect.geometry.alignment import apply_h
    from levee_inspect.geometry.timeoffset import pose_homography

    cam_t, cam_r, m_t, m_r = _rig()
    imu = np.array([0.0, 0.0, 30.0])
    pr = CameraPose.from_pos(imu, 0.0, 0.0, 0.0, m_r)
    H0 = pose_homography(cam_t, CameraPose.from_pos(imu, 0.0, 0.0, 0.0, m_t), cam_r, pr, _flat(0.0))
    H1 = pose_homography(cam_t, CameraPose.from_pos(imu, 0.12, 0.0, 0.0, m_t), cam_r, pr, _flat(0.0))
    c = np.array([[319.5, 255.5]])
    g_ratio = (14.96e-6 / 16e-3) / (17e-6 / 19e-3)  # RGB px -> thermal px
    d = (apply_h(H1, c) - apply_h(H0, c))[0] * g_ratio
    # the lever arm (0.10 m down) turns with the roll too: 0.10 * 0.0020944 = 0.2 mm, negligible
    assert abs(d[0]) == pytest.approx(1117.647 * np.tan(np.radians(0.12)), rel=0.01)
    assert abs(d[1]) < 0.01


def test_pose_homography_bends_with_relief_by_its_best_plane():
    # a 3 m step under half the frame seen from a 0.42 m baseline (0.36 m of flight + the 0.06 m lever arm),
    # the RGB camera 29.88 m above the low ground: parallax 1117.6 * 0.42 * (1/26.88 - 1/29.88) = 1.75 thermal
    # px between the two heights; the fitted homography sits between them
    from levee_inspect.geometry.alignment import apply_h
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.geometry.timeoffset import pose_homography

    cam_t, cam_r, m_t, m_r = _rig()
    z = np.zeros((800, 800), dtype=np.float32)
    z[:, 400:] = 3.0  # east half raised
    dsm = Raster(z, -200.0, 200.0, 0.5)
    pt = CameraPose.from_pos(np.array([0.0, 0.36, 30.0]), 0.0, 0.0, 0.0, m_t)  # flying north
    pr = CameraPose.from_pos(np.array([0.0, 0.0, 30.0]), 0.0, 0.0, 0.0, m_r)
    H = pose_homography(cam_t, pt, cam_r, pr, dsm)
    H_low = pose_homography(cam_t, pt, cam_r, pr, _flat(0.0))
    H_high = pose_homography(cam_t, pt, cam_r, pr, _flat(3.0))
    g_ratio = (14.96e-6 / 16e-3) / (17e-6 / 19e-3)
    c = np.array([[319.5, 255.5]])
    gap = np.linalg.norm(apply_h(H_high, c) - apply_h(H_low, c)) * g_ratio
    assert gap == pytest.approx(1117.647 * 0.42 * (1 / 26.88 - 1 / 29.88), rel=0.01)
    e_low = np.linalg.norm(apply_h(H, c) - apply_h(H_low, c)) * g_ratio
    e_high = np.linalg.norm(apply_h(H, c) - apply_h(H_high, c)) * g_ratio
    assert e_low > 0.2 * gap and e_high > 0.2 * gap and e_low + e_high == pytest.approx(gap, rel=0.05)


def _ray_rgb(cam_t, pt, cam_r, pr, dsm, uv):
    from levee_inspect.geometry.georef import ground_points

    q, _ = cam_r.project(pr.world_to_cam(ground_points(cam_t, pt, uv, dsm)))
    return q


def test_raycast_map_holds_the_relief_parallax_a_homography_cannot():
    # the 3 m step of the test above (1.75 px of parallax between its sides): each side is mapped at its own
    # height (the ray cast per node), where the best-plane homography, tilted between them, is up to 0.4 px off
    from levee_inspect.geometry.alignment import apply_h
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.geometry.timeoffset import pose_homography, raycast_map

    cam_t, cam_r, m_t, m_r = _rig()
    z = np.zeros((800, 800), dtype=np.float32)
    z[:, 400:] = 3.0
    dsm = Raster(z, -200.0, 200.0, 0.5)
    pt = CameraPose.from_pos(np.array([0.0, 0.36, 30.0]), 0.0, 0.0, 0.0, m_t)
    pr = CameraPose.from_pos(np.array([0.0, 0.0, 30.0]), 0.0, 0.0, 0.0, m_r)
    g_ratio = (14.96e-6 / 16e-3) / (17e-6 / 19e-3)
    pm = raycast_map(cam_t, pt, cam_r, pr, dsm, step_px=8)
    H = pose_homography(cam_t, pt, cam_r, pr, dsm)
    # away from the step's own column (where a node cell straddles it), inside the frame and at its corners
    uv = np.array([[0.0, 0.0], [639.0, 511.0], [100.0, 300.0], [500.0, 100.0], [200.0, 255.5], [450.0, 400.0]])
    truth = _ray_rgb(cam_t, pt, cam_r, pr, dsm, uv)
    e_map = np.linalg.norm(pm.at(uv) - truth, axis=1) * g_ratio
    e_h = np.linalg.norm(apply_h(H, uv) - truth, axis=1) * g_ratio
    assert e_map.max() < 0.02
    assert e_h.max() > 0.3
    # the dense map (for cv2.remap) is the same bilinear map, at every pixel, and scaled for a reduced RGB
    mx, my = pm.dense()
    assert mx.shape == (512, 640) and my.dtype == np.float32
    k = np.array([[17, 33], [630, 505], [321, 7]])
    assert np.abs(np.c_[mx[k[:, 1], k[:, 0]], my[k[:, 1], k[:, 0]]] - pm.at(k)).max() < 1e-3
    mx2, _ = pm.dense(0.5)
    assert np.allclose(mx2, 0.5 * mx, atol=1e-3)


def test_raycast_map_between_nodes_on_smooth_relief_and_without_a_dsm():
    # a 2 m high levee-like ridge (a Gaussian 8 m wide) seen from a 0.6 m baseline: between the 8 px nodes the
    # bilinear map stays within 0.05 thermal px of a ray per pixel; without a DSM the map is the plane's
    from levee_inspect.geometry.alignment import apply_h, ground_homography
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.geometry.timeoffset import raycast_map

    cam_t, cam_r, m_t, m_r = _rig()
    x = (np.arange(800) + 0.5) * 0.5 - 200.0
    z = np.tile((2.0 * np.exp(-0.5 * (x / 4.0) ** 2)).astype(np.float32), (800, 1))
    dsm = Raster(z, -200.0, 200.0, 0.5)
    pt = CameraPose.from_pos(np.array([0.0, 0.6, 30.0]), 0.3, -0.2, 0.0, m_t)
    pr = CameraPose.from_pos(np.array([0.0, 0.0, 30.0]), 0.0, 0.0, 0.0, m_r)
    g_ratio = (14.96e-6 / 16e-3) / (17e-6 / 19e-3)
    pm = raycast_map(cam_t, pt, cam_r, pr, dsm, step_px=8)
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [639, 511], size=(200, 2))
    e = np.linalg.norm(pm.at(uv) - _ray_rgb(cam_t, pt, cam_r, pr, dsm, uv), axis=1) * g_ratio
    assert np.median(e) < 0.02 and e.max() < 0.05
    flat = raycast_map(cam_t, pt, cam_r, pr, None, ground_z=0.0, step_px=16)
    assert np.abs(flat.at(uv) - apply_h(ground_homography(cam_t, pt, cam_r, pr, 0.0), uv)).max() < 0.05
    with pytest.raises(ValueError):
        raycast_map(cam_t, pt, cam_r, pr, None)
