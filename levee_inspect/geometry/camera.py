"""Pinhole camera with Brown distortion (OpenCV convention) and the GSD of paper eq. (1).

Frames (used everywhere in levee_inspect):
- camera frame: OpenCV, x right in the image, y down in the image, z along the optical axis.
- pixel coordinates: (u, v) = (column, row), origin at the centre of the top-left pixel.
- distortion: (k1, k2, p1, p2, k3), applied to normalised coordinates as cv2.projectPoints does.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


def gsd_m(altitude_m: float, pixel_size_m: float, focal_m: float) -> float:
    """Paper eq. (1): GSD = H * a / f, metres per pixel on flat ground at nadir."""
    return float(altitude_m) * float(pixel_size_m) / float(focal_m)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera. fx, fy, cx, cy in pixels; focal_m and pixel_size_m physical."""

    width: int
    height: int
    focal_m: float
    pixel_size_m: float
    cx: float
    cy: float
    dist: tuple[float, float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @property
    def fx(self) -> float:
        return self.focal_m / self.pixel_size_m

    @property
    def fy(self) -> float:
        return self.focal_m / self.pixel_size_m

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_dict(cls, d: dict) -> CameraModel:
        """From a rig-file camera block: width, height, focal_mm, pixel_um, optional cx, cy
        (pixels; default the image centre) and distortion [k1, k2, p1, p2, k3]."""
        w, h = int(d["width"]), int(d["height"])
        dist = tuple(float(x) for x in (d.get("distortion") or [0, 0, 0, 0, 0]))
        if len(dist) != 5:
            raise ValueError("distortion must have 5 values: k1, k2, p1, p2, k3")
        return cls(
            width=w,
            height=h,
            focal_m=float(d["focal_mm"]) * 1e-3,
            pixel_size_m=float(d["pixel_um"]) * 1e-6,
            cx=float(d.get("cx", (w - 1) / 2.0)),
            cy=float(d.get("cy", (h - 1) / 2.0)),
            dist=dist,  # type: ignore[arg-type]
        )

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "focal_mm": self.focal_m * 1e3,
            "pixel_um": self.pixel_size_m * 1e6,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": list(self.dist),
        }

    def gsd_m(self, altitude_m: float) -> float:
        return gsd_m(altitude_m, self.pixel_size_m, self.focal_m)

    def scaled(self, factor: float) -> CameraModel:
        """The same camera seen through an image resized by `factor` (e.g. 0.25 for a 1/4
        reduced JPEG decode): pixels get bigger, the principal point moves with the grid."""
        w = int(round(self.width * factor))
        h = int(round(self.height * factor))
        return replace(
            self,
            width=w,
            height=h,
            pixel_size_m=self.pixel_size_m / factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
        )

    # --- distortion -----------------------------------------------------------------
    def distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) ideal normalised coords -> (N, 2) distorted normalised coords."""
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def undistort_normalized(self, xyd: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Inverse of distort_normalized by fixed-point iteration (as cv2.undistortPoints)."""
        if not any(self.dist):
            return xyd.copy()
        k1, k2, p1, p2, k3 = self.dist
        xy = xyd.copy()
        for _ in range(iterations):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            xy = np.stack([(xyd[:, 0] - dx) / radial, (xyd[:, 1] - dy) / radial], axis=1)
        return xy

    # --- projection -----------------------------------------------------------------
    def project(self, pts_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) points in the camera frame -> ((N, 2) pixels (u, v), (N,) bool in front)."""
        pts_cam = np.asarray(pts_cam, dtype=np.float64)
        z = pts_cam[:, 2]
        front = z > 1e-9
        zs = np.where(front, z, 1.0)
        xy = pts_cam[:, :2] / zs[:, None]
        xyd = self.distort_normalized(xy)
        uv = np.empty_like(xyd)
        uv[:, 0] = self.fx * xyd[:, 0] + self.cx
        uv[:, 1] = self.fy * xyd[:, 1] + self.cy
        return uv, front

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) unit ray directions in the camera frame (z > 0)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        xyd = np.stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy], axis=1)
        xy = self.undistort_normalized(xyd)
        d = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        return d / np.linalg.norm(d, axis=1, keepdims=True)
