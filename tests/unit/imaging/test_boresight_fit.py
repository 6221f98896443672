"""imaging.calibration.fit_boresight: the thermal boresight from pairs explained through their own poses."""

from __future__ import annotations

import numpy as np
import pytest

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import CameraPose, Mounting
from levee_inspect.imaging.calibration import fit_boresight

INFO = {
    "thermal_cam": {"width": 640, "height": 512, "focal_mm": 19.0, "pixel_um": 17.0},
    "rgb_cam": {"width": 1563, "height": 1042, "focal_mm": 16.0, "pixel_um": 14.96},
    "thermal_mount": {"lever_arm_m": [0.06, 0.0, 0.10], "boresight_deg": [0.0, 0.0, 0.0]},
    "rgb_mount": {"lever_arm_m": [0.0, 0.0, 0.12], "boresight_deg": [0.0, 0.0, 0.0]},
}
TRUE_B = (-0.205, -0.308, 0.8)


def _pair(rng, k):
    """One pair: the thermal 0.12 s after the RGB, each with its own attitude (what a real flight does
    between two exposures), ground flat 30 m below the thermal camera (ground_z_under without LiDAR)."""
    cam_t = CameraModel.from_dict(INFO["thermal_cam"])
    cam_r = CameraModel.from_dict(INFO["rgb_cam"])
    m_nom = Mounting.from_dict(INFO["thermal_mount"])
    m_true = Mounting(m_nom.lever_arm_m, TRUE_B)
    m_r = Mounting.from_dict(INFO["rgb_mount"])
    yaw = 40.0 + 180.0 * (k % 2)
    imu_r = np.array([10.0 * k, 0.0, 30.0])
    att_r = np.array([0.8, -1.5, yaw]) + rng.normal(0, 0.5, 3)
    att_t = att_r + rng.normal(0, 0.15, 3)  # the attitude change over delta_t
    v = 3.0 * np.array([np.sin(np.radians(yaw)), np.cos(np.radians(yaw)), 0.0])
    imu_t = imu_r + 0.12 * v
    pt_nom = CameraPose.from_pos(imu_t, *att_t, m_nom)
    pt_true = CameraPose.from_pos(imu_t, *att_t, m_true)
    pr = CameraPose.from_pos(imu_r, *att_r, m_r)
    row = {"center_w": pt_nom.center_w.tolist(), "R_wc": pt_nom.R_wc.tolist(),
           "rgb_center_w": pr.center_w.tolist(), "rgb_R_wc": pr.R_wc.tolist()}
    z0 = pt_nom.center_w[2] - 30.0
    uv = np.mgrid[0:640:64, 0:512:64].reshape(2, -1).T.astype(np.float64)
    d = pt_true.cam_to_world_dirs(cam_t.rays(uv))
    g = pt_true.center_w + ((z0 - pt_true.center_w[2]) / d[:, 2])[:, None] * d
    q, _ = cam_r.project(pr.world_to_cam(g))
    return row, uv, q


def test_fit_boresight_recovers_the_true_mount_despite_each_pairs_own_attitude_change():
    rng = np.random.default_rng(4)
    samples = [_pair(rng, k) for k in range(3)]
    res = fit_boresight(samples, INFO, None)
    assert res["boresight_deg"] == pytest.approx(list(TRUE_B), abs=2e-3)
    assert res["rms_px"] < 0.05 and res["n"] == 3 * 80
    # 1 px of noise on every measured point: still within 0.02 deg (0.4 thermal px at the centre)
    noisy = [(r, uv, q + rng.normal(0, 1.0, q.shape)) for r, uv, q in samples]
    res = fit_boresight(noisy, INFO, None)
    assert np.abs(np.asarray(res["boresight_deg"]) - TRUE_B).max() < 0.02
    assert fit_boresight([], INFO, None) is None
