"""Attitude, mounting and camera poses.

Conventions (used everywhere in levee_inspect, the simulator included):
- world frame: the flight's projected CRS (e.g. UTM, EPSG:32652) as ENU: x = easting,
  y = northing, z = ellipsoidal height in metres (POS h_m). No geoid is applied.
- body frame (the IMU / POS): x forward, y right, z down.
- attitude: roll, pitch, yaw in degrees, aerospace Z-Y-X order, R_ned_body =
  Rz(yaw) @ Ry(pitch) @ Rx(roll). yaw is the heading, clockwise from north (0 = north,
  90 = east). Positive pitch raises the nose, positive roll lowers the right wing.
- camera mounting: a nadir camera whose image top points forward. The camera frame (OpenCV:
  x right, y down, z optical axis) relative to the body: x_cam = y_body, y_cam = -x_body,
  z_cam = z_body (looking down), then the boresight rotation (roll, pitch, yaw of the camera
  about its own body-aligned axes, degrees) and the lever arm (metres, body frame, from the
  POS reference point to the camera's projection centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ENU <- NED: e = n_y, n = n_x, u = -n_z
R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# body <- camera for the nadir, image-top-forward mount (columns: camera axes in body)
R_BODY_CAM_NADIR = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def r_ned_body(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """(3, 3) rotation body -> NED (aerospace Z-Y-X)."""
    r, p, y = np.radians([roll_deg, pitch_deg, yaw_deg])
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def rpy_from_r_ned_body(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of r_ned_body: (roll, pitch, yaw) in degrees, yaw in [0, 360)."""
    pitch = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return float(np.degrees(roll)), float(np.degrees(pitch)), float(np.degrees(yaw) % 360.0)


@dataclass(frozen=True)
class Mounting:
    """Where a camera sits on the body: lever arm (m, body frame) and boresight (deg)."""

    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    boresight_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_dict(cls, d: dict | None) -> Mounting:
        d = d or {}
        return cls(
            lever_arm_m=tuple(float(x) for x in d.get("lever_arm_m", (0, 0, 0))),  # type: ignore[arg-type]
            boresight_deg=tuple(float(x) for x in d.get("boresight_deg", (0, 0, 0))),  # type: ignore[arg-type]
        )

    def r_body_cam(self) -> np.ndarray:
        """(3, 3) rotation camera -> body, boresight included."""
        r, p, y = np.radians(self.boresight_deg)
        return R_BODY_CAM_NADIR @ (rot_z(y) @ rot_y(p) @ rot_x(r))


@dataclass(frozen=True)
class CameraPose:
    """A camera's exterior orientation in the world (ENU) frame.

    center_w: (3,) projection centre, world metres. R_wc: (3, 3) rotation camera -> world.
    """

    center_w: np.ndarray
    R_wc: np.ndarray

    @classmethod
    def from_pos(
        cls,
        imu_xyz_w: np.ndarray,
        roll_deg: float,
        pitch_deg: float,
        yaw_deg: float,
        mounting: Mounting | None = None,
    ) -> CameraPose:
        """Camera pose from a POS sample (world position of the IMU and its attitude)."""
        mounting = mounting or Mounting()
        R_wb = R_ENU_NED @ r_ned_body(roll_deg, pitch_deg, yaw_deg)
        center = np.asarray(imu_xyz_w, dtype=np.float64) + R_wb @ np.asarray(mounting.lever_arm_m)
        return cls(center_w=center, R_wc=R_wb @ mounting.r_body_cam())

    def world_to_cam(self, pts_w: np.ndarray) -> np.ndarray:
        """(N, 3) world -> (N, 3) camera frame."""
        return (np.asarray(pts_w, dtype=np.float64) - self.center_w) @ self.R_wc

    def cam_to_world_dirs(self, d_cam: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame directions -> world-frame directions."""
        return np.asarray(d_cam, dtype=np.float64) @ self.R_wc.T
