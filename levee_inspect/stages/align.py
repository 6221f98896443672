"""align (frame): bring the RGB and the LiDAR intensity image into the thermal frame's pixel
grid (paper 3.3.2), after the time-offset compensation of eq. 4.

Outputs per frame: rgb.jpg (the RGB crop), lidar.npz with the LiDAR view rank uses: intensity
(0..255, NaN outside LiDAR coverage) and void (true voids: water) per ray-casting cell
(lidar_step_px), read back at the thermal grid with io.artifacts.align.read_lidar_view. The default is the
paper's "ortho" point-cloud image (rasters seen through the RGB camera at the pixels the
thermal frame maps to, i.e. cropped like the RGB); "direct" projects the LiDAR rasters straight
through the thermal pose (direct_too stores both). align.json: the GSD, the shift and the
homography used; in raycast mode also pixel_map.npz, the per-frame ray-cast map the RGB crop and the LiDAR
view were resampled through (H_i is then its best homography, for the ortho stage's views)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.io.artifacts import align as align_art
from levee_inspect.io.artifacts import extrinsics as extrinsics_art
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.pipeline import FrameStage


class AlignConfig(StageConfig):
    time_offset: Literal["pos", "eq4", "none", "pose", "raycast"] = Field(
        "pos", description="eq. 4 of the paper, POS velocity, or off (a shift of the calibrated H); pose: each "
                           "frame's own thermal and RGB poses with the calibrated boresight, through the DSM "
                           "(geometry.timeoffset.pose_homography; the attitude change over delta_t included; needs "
                           "extrinsics.boresight: true); raycast: the same poses, a ray per node of a "
                           "raycast_step_px grid through the DSM, no plane (geometry.timeoffset.raycast_map: the "
                           "relief parallax of long baselines, e.g. NUC-delayed frames, included)")
    raycast_step_px: int = Field(8, ge=2, le=64, description="raycast: thermal px between the map's nodes")
    lidar_view: Literal["ortho", "direct"] = Field("ortho", description="which LiDAR image rank uses")
    direct_too: bool = Field(False, description="also render the direct projection (for comparison)")
    rgb_jpeg_quality: int = Field(90, ge=50, le=100)
    lidar_step_px: int = Field(4, ge=1, le=8, description="cast LiDAR rays every n-th pixel, then upsample; "
                                                         "a LiDAR cell (8 returns) spans several thermal px")

    def check_across(self, stages):
        # pose reads the boresight that the extrinsics stage fits only when asked (extrinsics.boresight). The
        # class is matched by name: importing imaging.calibration here would put the whole matching chain
        # (and torch) into align's cache key
        off = [sid for sid, c in stages.items()
               if type(c).__name__ == "ExtrinsicsConfig" and not getattr(c, "boresight", True)]
        if self.time_offset in ("pose", "raycast") and off:
            return ("time_offset", f"{self.time_offset} needs {off[0]}.boresight: true (the boresight fit it uses is off)",
                    f"add --set {off[0]}.boresight=true, or set it in the config file")
        return None


class Align(FrameStage):
    name = "align"
    version = "1"
    level = "frame"
    Config = AlignConfig
    inputs = ("frames", "extrinsics", "lidar")
    frames_from = "frames"

    def run_frame(self, frame_id: str, inputs, out_dir: Path) -> dict:
        from levee_inspect.geometry.alignment import (
            frame_homography,
            sample_raster_through_pixels,
            scale_h,
            time_offset_shift_px,
        )
        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.georef import ground_points
        from levee_inspect.geometry.pose import CameraPose, Mounting
        from levee_inspect.geometry.timeoffset import pose_homography, raycast_map, with_boresight
        from levee_inspect.io.rgb import read_rgb_near_gsd

        row = ingest_art.read_frame_table(inputs["frames"])[frame_id]
        info = ingest_art.read_flight_info(inputs["frames"])
        ext = extrinsics_art.read_extrinsics(inputs["extrinsics"])
        rasters = lidar_art.read_rasters(inputs["lidar"])
        cam_t = CameraModel.from_dict(info["thermal_cam"])
        cam_r = CameraModel.from_dict(info["rgb_cam"])
        pose_t = CameraPose(np.asarray(row["center_w"]), np.asarray(row["R_wc"]))
        pose_r = CameraPose(np.asarray(row["rgb_center_w"]), np.asarray(row["rgb_R_wc"]))
        dsm = rasters["dsm_m"]
        # height above ground and GSD (eq. 1) from the DSM under the principal point
        g = ground_points(cam_t, pose_t, np.array([[cam_t.cx, cam_t.cy]]), dsm)[0]
        agl = float(pose_t.center_w[2] - g[2]) if np.isfinite(g).all() else float(row["center_w"][2])
        gsd = cam_t.gsd_m(agl)
        mode = self.config.time_offset
        boresight = ext.get("thermal_boresight_deg")
        # pose needs the boresight the extrinsics stage fits (extrinsics.boresight, checked with the config);
        # without it (a rig file's H, no measured pair) the POS shift
        posed = mode in ("pose", "raycast")
        frame_model = "pos (no calibrated boresight)" if posed and boresight is None else mode
        # the shift of the shift modes (recorded in pose modes too: the compensation eq. 4 would apply)
        shift = time_offset_shift_px("pos" if posed else mode, row["delta_t_s"], ext["delta_t_std_s"],
                                     row["speed_mps"], row["yaw_deg"], row["velocity_w"], row["R_wc"], gsd)
        has_rgb = row["rgb_path"] is not None
        view = self.config.lidar_view
        red = 1
        pmap = None
        if has_rgb:
            H_i = None
            if frame_model in ("pose", "raycast"):
                pose_b = with_boresight(pose_t, Mounting.from_dict(info["thermal_mount"]), boresight)
                gz = float(g[2]) if np.isfinite(g).all() else None
                try:
                    # the homography is kept in raycast mode too: the ortho stage's views need one
                    H_i = pose_homography(cam_t, pose_b, cam_r, pose_r, dsm, ground_z=gz)
                    if frame_model == "raycast":
                        pmap = raycast_map(cam_t, pose_b, cam_r, pose_r, dsm, ground_z=gz,
                                           step_px=self.config.raycast_step_px)
                except ValueError:  # no ray meets the DSM: the shifted calibration instead
                    frame_model = "pos (no DSM under the frame)"
            if H_i is None:
                H_i = frame_homography(extrinsics_art.thermal_to_rgb_h(ext), shift)  # thermal px -> full-res RGB px
            bgr, red, _f = read_rgb_near_gsd(row["rgb_path"], info["thermal_cam"], info["rgb_cam"])
            if pmap is not None:
                mx, my = pmap.dense(1.0 / red)
                crop = cv2.remap(bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
                align_art.write_pixel_map(out_dir, pmap)
            else:
                M = scale_h(1.0 / red) @ H_i
                crop = cv2.warpPerspective(bgr, M, (cam_t.width, cam_t.height),
                                           flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT)
            align_art.write_rgb_crop(out_dir, crop, self.config.rgb_jpeg_quality)
        else:
            # a thermal-only payload: no RGB crop, and the LiDAR seen through the thermal pose
            shift, H_i, view, frame_model = np.zeros(2), np.eye(3), "direct", "none (no RGB)"
        k = self.config.lidar_step_px
        vv, uu = np.mgrid[0:cam_t.height:k, 0:cam_t.width:k]
        sub = vv.shape
        uv_t = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64) + (k - 1) / 2.0
        if pmap is not None:
            uv_r = pmap.at(uv_t)
        else:
            q = np.c_[uv_t, np.ones(len(uv_t))] @ H_i.T
            uv_r = q[:, :2] / q[:, 2:3]
        want = {"intensity": rasters["intensity"], "void": rasters["void"]}
        shp = (cam_t.height, cam_t.width)

        views = {}
        if has_rgb and (self.config.direct_too or view == "ortho"):
            ortho, _ = sample_raster_through_pixels(cam_r, pose_r, uv_r, want, dsm)
            views["ortho"] = ortho
        if self.config.direct_too or view == "direct":
            direct, _ = sample_raster_through_pixels(cam_t, pose_t, uv_t, want, dsm)
            views["direct"] = direct
        # stored at the ray-casting resolution (one value per k x k block), upsampled when read:
        # a quarter of the thermal grid each way carries all there is
        cells = {name: {b: view[b].reshape(sub) for b in ("intensity", "void")} for name, view in views.items()}
        out = align_art.write_lidar_view(out_dir, k, shp, cells, used=view)
        inten8 = align_art.upsample_cells(out["intensity8_cells"], k, shp)
        void = align_art.upsample_cells(out["void_cells"], k, shp) > 0.5
        meta = {"gsd_m": gsd, "agl_m": agl, "shift_px": [float(shift[0]), float(shift[1])],
                "H_i": H_i.tolist(), "frame_model": frame_model, "pixel_map": pmap is not None, "rgb_reduce": red, "rgb": has_rgb, "void_fraction": float(void.mean()),
                "lidar_coverage": float(np.isfinite(inten8).mean()),
                # lidar | dem | flat: without LiDAR the rank stage uses the thermal evidence alone
                "surface": lidar_art.read_grid(inputs["lidar"]).get("surface", "lidar")}
        align_art.write_align_meta(out_dir, meta)
        return meta
