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


def _calibrate(monkeypatch, boresight: bool, calls: list):
    """calibrate_extrinsics on three synthetic pairs (their registration stubbed with the exact points)."""
    from levee_inspect.imaging import calibration as cal

    rng = np.random.default_rng(4)
    samples = [_pair(rng, k) for k in range(3)]
    rows = [dict(r, stem=f"TIR_{k:04d}", delta_t_s=0.12) for k, (r, _uv, _q) in enumerate(samples)]
    by_stem = {r["stem"]: (uv, q) for r, (_r, uv, q) in zip(rows, samples, strict=True)}
    monkeypatch.setattr(cal, "choose_pairs", lambda rows, *a: ([0, 1, 2], [0, 1, 2]))
    monkeypatch.setattr(cal, "_calibrate_pair", lambda row, *a: (
        {"frame": row["stem"], "delta_t_s": 0.12, "method": "mi", "ok": True, "n_matches": 0, "n_inliers": 0,
         "steps": []}, by_stem[row["stem"]], 0.0))
    monkeypatch.setattr(cal, "fit_boresight", lambda *a: calls.append(1) or fit_boresight(*a))
    return cal.calibrate_extrinsics(rows, INFO, None, cal.ExtrinsicsConfig(boresight=boresight))


def test_the_boresight_fit_runs_only_when_extrinsics_boresight_is_on(monkeypatch):
    calls: list = []
    off = _calibrate(monkeypatch, False, calls)
    assert calls == [] and off["thermal_boresight_deg"] is None and off["boresight_fit"] is None
    on = _calibrate(monkeypatch, True, calls)
    assert calls == [1]
    assert on["thermal_boresight_deg"] == pytest.approx(list(TRUE_B), abs=2e-3)
    # the pooled homography, what every other mode uses, does not depend on the switch
    assert on["H_thermal_to_rgb"] == off["H_thermal_to_rgb"] and on["method"] == off["method"] == "mi"
