"""Time-offset compensation between the soft-synced thermal camera and the RGB camera (paper 4.3.2, eq. 4).

Public API
----------
eq4_shift_px(dt_i_s, dt_std_s, speed_mps, gsd_tir_m, yaw_deg) -> (d_m rows, d_n cols) float, thermal px
    The paper's eq. 4 as written.
pos_shift_px(dt_i_s, dt_std_s, velocity_w, R_wc, gsd_m) -> (d_m rows, d_n cols) float, thermal px
    The same compensation from the POS velocity vector (ENU m/s) projected into the thermal image axes.
shifted_homography(H, d_m, d_n) -> (3, 3): thermal -> RGB transform after the compensation.
with_boresight(pose, nominal_mount, boresight_deg) -> CameraPose
    The same camera pose with another boresight (e.g. the calibrated one instead of the rig's nominal).
pose_homography(cam_t, pose_t, cam_r, pose_r, dsm=None, ground_z=None, n=9) -> (3, 3)
    The per-frame model ("pose" mode): thermal px -> RGB px of one frame from the two cameras' own poses at
    their own exposures, through the DSM. The shift modes above model the time offset as a translation of a
    fixed calibration along the velocity; but the relative pose of the two cameras also changes by the
    attitude change over delta_t (a roll or pitch rate of 1 deg/s over 0.12 s is 0.12 deg = 2.3 thermal px at
    19 mm / 17 um) and by the terrain relief seen from the baseline delta_t * V (0.36 m at 3 m/s: 1 px of
    parallax between ground 2.5 m apart in height at 30 m). The POS has both camera poses; this uses them.
raycast_map(cam_t, pose_t, cam_r, pose_r, dsm=None, ground_z=None, step_px=8) -> PixelMap
    The per-frame map of "raycast" mode: the same two poses, but every node of a step_px grid of thermal pixels
    is its own ray through the DSM into the RGB camera, and pixels between nodes are interpolated bilinearly.
    No plane: the relief parallax that a homography cannot hold (4.3 px at the corners of the sample's
    NUC-delayed frames, whose baseline is 3-5x the usual) stays in the map.
PixelMap.at(uv) -> (N, 2) RGB px ; PixelMap.dense(scale=1.0) -> (mapx, mapy) float32 (H, W) for cv2.remap

Sign and axis conventions (both functions): delta_t = t_TIR - t_RGB (seconds). When delta_t_i - delta_t_std
is positive the thermal frame was taken later than in the calibration pairs, so it sees ground that lies
(delta_t_i - delta_t_std) * V further along the flight path. The returned (d_m, d_n) is where that ground
lies relative to the nominal position, in thermal pixels: d_m along image rows (+ = down), d_n along image
columns (+ = right). The RGB crop that matches the thermal frame is therefore shifted by (d_m, d_n) thermal px
(shifted_homography applies it: thermal pixel p corresponds to RGB point H (p + (d_n, d_m))).

Reading of eq. 4: img_reshp[m] = img_RGB[m] + (dt_i - dt_std) V / GSD_TIR cos(theta) and
img_reshp[n] = img_RGB[n] + ... sin(theta), with (m, n) the row and column indices and theta "the magnitude of
the yaw angle". So rows get the cos (north, for a yaw clockwise from north) and columns the sin (east)
component of the ground displacement: it is exact for images whose rows run north-south and columns
east-west with m increasing northward; eq4_shift_px returns it literally (no sign flip). In this package's
camera convention (nadir, image top = forward, pose.py) the along-track displacement is always along -rows
whatever the yaw, which eq. 4 does not model; pos_shift_px does, and it also follows wind crab (heading !=
track) and speed changes because it uses the measured velocity vector.
"""

from __future__ import annotations

import math

import numpy as np


def eq4_shift_px(dt_i_s: float, dt_std_s: float, speed_mps: float, gsd_tir_m: float, yaw_deg: float) -> tuple[float, float]:
    """Paper eq. 4 literally: d = (dt_i - dt_std) * V / GSD_TIR; returns (d cos(yaw), d sin(yaw)) as
    (rows m, columns n) in thermal px."""
    if gsd_tir_m <= 0:
        raise ValueError("gsd_tir_m must be > 0")
    d_px = (float(dt_i_s) - float(dt_std_s)) * float(speed_mps) / float(gsd_tir_m)
    th = math.radians(float(yaw_deg))
    return d_px * math.cos(th), d_px * math.sin(th)


def pos_shift_px(dt_i_s: float, dt_std_s: float, velocity_w: np.ndarray, R_wc: np.ndarray, gsd_m: float) -> tuple[float, float]:
    """Ground displacement (dt_i - dt_std) * velocity_w (world ENU, m/s, (3,)) expressed in the thermal
    camera axes (R_wc: (3, 3) camera -> world, as CameraPose.R_wc) and divided by the GSD: (rows, cols) px.
    The camera x axis is image right (columns), y is image down (rows); the vertical component drops out
    (a nadir camera sees a climb as a scale change, not a shift)."""
    if gsd_m <= 0:
        raise ValueError("gsd_m must be > 0")
    d_w = (float(dt_i_s) - float(dt_std_s)) * np.asarray(velocity_w, np.float64).reshape(3)
    d_c = np.asarray(R_wc, np.float64).T @ d_w
    return float(d_c[1] / gsd_m), float(d_c[0] / gsd_m)


def with_boresight(pose, nominal_mount, boresight_deg):
    """CameraPose of the same camera (same projection centre) with boresight_deg (roll, pitch, yaw, deg) in
    place of nominal_mount's (geometry.pose.Mounting): pose.R_wc = R_wb @ r_body_cam(nominal)."""
    from levee_inspect.geometry.pose import CameraPose, Mounting

    R_wb = np.asarray(pose.R_wc, np.float64) @ nominal_mount.r_body_cam().T
    m = Mounting(tuple(nominal_mount.lever_arm_m), tuple(float(b) for b in boresight_deg))
    return CameraPose(np.asarray(pose.center_w, np.float64), R_wb @ m.r_body_cam())


def pose_homography(cam_t, pose_t, cam_r, pose_r, dsm=None, ground_z: float | None = None, n: int = 9) -> np.ndarray:
    """(3, 3) thermal px -> RGB px of one frame from its own two poses (thermal at t_TIR, RGB at t_RGB): the
    thermal rays of an n x n grid of pixels meet the DSM (geometry.georef.ground_points), the hits are
    projected into the RGB camera and a homography is fitted to them (least squares), so relief bends it by
    its best plane. Rays that miss the DSM (or every ray, without one) meet the plane z = ground_z (default:
    the median height of the hits). ValueError when there is neither a hit nor ground_z."""
    import cv2

    from levee_inspect.geometry.georef import ground_or_plane_points

    if n < 2:
        raise ValueError("n must be >= 2")
    u, v = np.meshgrid(np.linspace(0, cam_t.width - 1, n), np.linspace(0, cam_t.height - 1, n))
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    pts = ground_or_plane_points(cam_t, pose_t, uv, dsm, ground_z)
    q, _ = cam_r.project(pose_r.world_to_cam(pts))
    H, _ = cv2.findHomography(uv.astype(np.float64), q.astype(np.float64), 0)
    if H is None:
        raise ValueError("degenerate geometry: no homography through the ground points")
    return H / H[2, 2]


def shifted_homography(H: np.ndarray, d_m: float, d_n: float) -> np.ndarray:
    """H (3, 3) thermal px -> RGB px; returns H @ T(d_n, d_m), i.e. thermal pixel p maps to where the ground
    it now sees, nominally at thermal p + (d_n, d_m), lies in the RGB image."""
    T = np.array([[1.0, 0.0, float(d_n)], [0.0, 1.0, float(d_m)], [0.0, 0.0, 1.0]])
    out = np.asarray(H, np.float64) @ T
    return out / out[2, 2]


class PixelMap:
    """thermal px -> RGB px of one frame on a grid of nodes (`u` columns x `v` rows of thermal pixel
    coordinates, both ascending, first node 0, last node width-1 / height-1), bilinear between nodes.
    `rgb` (len(v), len(u), 2) holds the RGB pixel of each node."""

    def __init__(self, u: np.ndarray, v: np.ndarray, rgb: np.ndarray, shape: tuple[int, int]):
        self.u, self.v = np.asarray(u, np.float64), np.asarray(v, np.float64)
        self.rgb = np.asarray(rgb, np.float64)
        self.shape = (int(shape[0]), int(shape[1]))
        if self.rgb.shape != (len(self.v), len(self.u), 2) or not np.isfinite(self.rgb).all():
            raise ValueError("PixelMap needs a finite (rows, cols, 2) node array matching u and v")

    def _cells(self, x: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
        t = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
        return i, t[..., None]

    def at(self, uv) -> np.ndarray:
        """(N, 2) thermal px -> (N, 2) RGB px (bilinear between nodes, linear extrapolation outside)."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        i, tu = self._cells(uv[:, 0], self.u)
        j, tv = self._cells(uv[:, 1], self.v)
        g = self.rgb
        top = g[j, i] * (1 - tu) + g[j, i + 1] * tu
        bot = g[j + 1, i] * (1 - tu) + g[j + 1, i + 1] * tu
        return top * (1 - tv) + bot * tv

    def dense(self, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(mapx, mapy) float32 (H, W): the RGB pixel of every thermal pixel, times `scale` (e.g. 1 / the
        reduction of an RGB image read at a lower resolution), for cv2.remap."""
        h, w = self.shape
        i, tu = self._cells(np.arange(w, dtype=np.float64), self.u)
        j, tv = self._cells(np.arange(h, dtype=np.float64), self.v)
        g = self.rgb
        # along columns for the node rows, then along rows: separable bilinear
        rows = g[:, i] * (1 - tu)[None] + g[:, i + 1] * tu[None]  # (len(v), W, 2)
        full = rows[j] * (1 - tv)[:, None] + rows[j + 1] * tv[:, None]  # (H, W, 2)
        full *= scale
        return full[..., 0].astype(np.float32), full[..., 1].astype(np.float32)

    def to_dict(self) -> dict:
        return {"u": self.u, "v": self.v, "rgb": self.rgb, "shape": np.array(self.shape)}

    @classmethod
    def from_dict(cls, d) -> PixelMap:
        return cls(d["u"], d["v"], d["rgb"], tuple(int(x) for x in d["shape"]))


def raycast_map(cam_t, pose_t, cam_r, pose_r, dsm=None, ground_z: float | None = None, step_px: int = 8) -> PixelMap:
    """The "raycast" per-frame map (see the module doc): a ray per node of a step_px grid (plus the last row
    and column), through the DSM (ground_or_plane_points: a ray that misses it meets the plane at ground_z),
    projected into the RGB camera at its own pose. ValueError when no ray meets the DSM and ground_z is None."""
    from levee_inspect.geometry.georef import ground_or_plane_points

    if step_px < 1:
        raise ValueError("step_px must be >= 1")
    w, h = cam_t.width, cam_t.height
    u = np.unique(np.r_[np.arange(0, w - 1, step_px, dtype=np.float64), w - 1.0])
    v = np.unique(np.r_[np.arange(0, h - 1, step_px, dtype=np.float64), h - 1.0])
    uu, vv = np.meshgrid(u, v)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    pts = ground_or_plane_points(cam_t, pose_t, uv, dsm, ground_z)
    q, _ = cam_r.project(pose_r.world_to_cam(pts))
    return PixelMap(u, v, np.asarray(q, np.float64).reshape(len(v), len(u), 2), (h, w))
