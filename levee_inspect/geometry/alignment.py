"""Thermal <-> RGB <-> LiDAR alignment geometry (paper 3.2.2, 3.3.2, eq. 4).

- `ground_homography`: the thermal->RGB pixel homography induced by a ground plane, from two
  camera poses (the rig's prior before calibration, and a check of calibrated ones).
- `time_offset_shift_px`: where the ground of thermal frame i appears relative to the
  calibration geometry, because the thermal frame was taken (delta_t_i - delta_t_std)
  seconds later (NUC pauses, soft sync) than in the calibration pairs. Two modes:
    "eq4": the paper's eq. 4, displacement (dt_i - dt_std) * V_UAV along the yaw heading
           theta (north component cos theta, east component sin theta, yaw clockwise from
           north), divided by GSD_TIR;
    "pos": the trajectory's velocity vector at the trigger times (handles wind crab, where
           the heading is not the track, and speed changes).
  Both displacements are projected into the thermal image axes (our images are not north-up:
  their top points forward; geometry/timeoffset.py has eq. 4 literally, for north-up images),
  so the shift is s = -(R_wc^T d_w)[:2] / GSD in thermal px and the thermal->RGB map of
  frame i is H_i = H_cal . T(-s).
- `sample_raster_through_pixels`: LiDAR rasters seen through given pixels of a camera
  (used for the paper's point-cloud image, cropped like the RGB).
"""

from __future__ import annotations

import numpy as np


def translation(dx: float, dy: float) -> np.ndarray:
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])


def scale_h(f: float) -> np.ndarray:
    """Pixel-centre-consistent rescale of pixel coordinates by f (e.g. a 1/4 JPEG decode)."""
    return np.array([[f, 0.0, 0.5 * f - 0.5], [0.0, f, 0.5 * f - 0.5], [0.0, 0.0, 1.0]])


def ground_homography(cam_t, pose_t, cam_r, pose_r, ground_z: float) -> np.ndarray:
    """(3, 3) thermal px -> RGB px through the horizontal plane z = ground_z."""
    w, h = cam_t.width, cam_t.height
    uv = np.vstack([frame_corners(w, h), [[w / 2, h / 2]]])
    from levee_inspect.geometry.georef import plane_points

    q, _ = cam_r.project(pose_r.world_to_cam(plane_points(cam_t, pose_t, uv, ground_z)))
    import cv2

    H, _ = cv2.findHomography(uv.astype(np.float32), q.astype(np.float32), 0)
    return H


def velocity_for_mode(mode: str, speed_mps: float, yaw_deg: float, velocity_w) -> np.ndarray:
    """(3,) ground velocity the compensation assumes: eq. 4 (speed along the heading), the POS
    velocity vector, or none."""
    if mode == "eq4":
        th = np.radians(yaw_deg)
        return np.array([np.sin(th), np.cos(th), 0.0]) * speed_mps
    if mode == "pos":
        v = np.asarray(velocity_w, dtype=np.float64)
        return np.array([v[0], v[1], 0.0])
    if mode == "none":
        return np.zeros(3)
    raise ValueError(f"unknown time-offset mode {mode!r} (allowed: eq4, pos, none)")


def time_offset_shift_px(mode: str, dt_i_s: float, dt_std_s: float, speed_mps: float, yaw_deg: float,
                         velocity_w, R_wc, gsd_m: float) -> np.ndarray:
    """(2,) image shift (du, dv) in thermal px of the ground of frame i vs the calibration: the
    displacement over dt_i - dt_std projected into the thermal image axes
    (geometry.timeoffset.pos_shift_px), with the motion of the chosen mode."""
    from levee_inspect.geometry.timeoffset import pos_shift_px

    d_m, d_n = pos_shift_px(dt_i_s, dt_std_s, velocity_for_mode(mode, speed_mps, yaw_deg, velocity_w), R_wc, gsd_m)
    return -np.array([d_n, d_m])


def frame_homography(H_cal, shift_px) -> np.ndarray:
    """Thermal px of frame i -> RGB px: undo the time-offset shift, then the calibration
    (= geometry.timeoffset.shifted_homography(H_cal, -dv, -du))."""
    return np.asarray(H_cal, dtype=np.float64) @ translation(-float(shift_px[0]), -float(shift_px[1]))


def apply_h(H, pts) -> np.ndarray:
    """(N, 2) float64 points (x, y) mapped by the 3x3 homography H."""
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    q = np.c_[p, np.ones(len(p))] @ np.asarray(H, dtype=np.float64).T
    return q[:, :2] / q[:, 2:3]


def frame_corners(width: int, height: int) -> np.ndarray:
    """(4, 2) float64 pixel centres of a frame's corners, clockwise from the top left."""
    return np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], dtype=np.float64)


def sample_raster_through_pixels(cam, pose, uv, rasters: dict, dsm) -> tuple[dict, np.ndarray]:
    """Sample each raster (nearest cell) where the pixels' rays meet the DSM.
    Returns ({name: (N,) float64, NaN where no hit}, (N, 3) world points)."""
    from levee_inspect.geometry.georef import ground_points

    pts = ground_points(cam, pose, uv, dsm)
    good = np.isfinite(pts).all(axis=1)
    out = {}
    for name, r in rasters.items():
        v = np.full(len(pts), np.nan)
        v[good] = r.sample(pts[good, :2], method="nearest")
        out[name] = v
    return out, pts
