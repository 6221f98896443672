"""locate (flight): region centroid and outline -> world through the DSM -> WGS84; merge
detections of the same spot seen from overlapping frames (paper 4.4: 45 -> 21), keeping the
best view and the aggregate score. An area most of whose views (by ground area) rank dropped
as dry at the LiDAR is dropped too (max_dry_share; geometry.areas.dry_share)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.io.artifacts import align as align_art
from levee_inspect.io.artifacts import dilate as dilate_art
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.io.artifacts import locate as locate_art
from levee_inspect.io.artifacts import rank as rank_art
from levee_inspect.pipeline import FlightStage


class LocateConfig(StageConfig):
    through: Literal["rgb", "thermal"] = Field(
        "rgb", description="georeference via the calibrated RGB view (hard-synced pose) or the thermal pose")
    merge_m: float = Field(0.5, ge=0, description="outlines closer than this are the same spot")
    outline_tolerance_px: float = Field(1.0, ge=0, description="polygon simplification")
    max_dry_share: float | None = Field(
        0.5, gt=0, le=1, description="drop an area when views of the same spot that rank dropped as dry at the LiDAR "
                                      "cover at least this share of its views' ground area (the v2 masks' setting; null: off, "
                                      "as configs/dnanet_v1.yaml sets it for the v1 weights)")


class Locate(FlightStage):
    name = "locate"
    version = "2"
    Config = LocateConfig
    inputs = ("ranked", "frames", "dilated", "aligned", "lidar")

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.geometry.areas import aggregate, dry_share, merge_detections, region_outline_px
        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.georef import ground_points, to_wgs84
        from levee_inspect.geometry.pose import CameraPose

        regions = rank_art.read_ranked(inputs["ranked"])
        rows = ingest_art.read_frame_table(inputs["frames"])
        info = ingest_art.read_flight_info(inputs["frames"])
        cam_t = CameraModel.from_dict(info["thermal_cam"])
        cam_r = CameraModel.from_dict(info["rgb_cam"])
        dsm = lidar_art.read_rasters(inputs["lidar"])["dsm_m"]
        dil, ali = inputs["dilated"], inputs["aligned"]
        masks_cache: dict[str, list] = {}
        mappers: dict[str, object] = {}  # thermal px -> RGB px, one per frame (align's pixel map or H_i)
        def place(ev):
            """The region on the ground (a detection dict), or None where its centre misses the DSM."""
            fid = ev["frame"]
            if fid not in masks_cache:
                masks_cache[fid] = dilate_art.read_regions(dil.frames[fid], "raw")
            reg = next(r for r in masks_cache[fid] if r.label == ev["label"])
            outline = region_outline_px(reg, self.config.outline_tolerance_px)
            pts_px = np.vstack([np.asarray(ev["centroid_px"])[None, :], outline])
            row = rows[fid]
            if self.config.through == "rgb" and row["rgb_path"] is not None:
                pose = CameraPose(np.asarray(row["rgb_center_w"]), np.asarray(row["rgb_R_wc"]))
                if fid not in mappers:
                    mappers[fid] = align_art.rgb_mapper(ali.frames[fid])
                world = ground_points(cam_r, pose, mappers[fid](pts_px), dsm)
            else:
                pose = CameraPose(np.asarray(row["center_w"]), np.asarray(row["R_wc"]))
                world = ground_points(cam_t, pose, pts_px, dsm)
            if not np.isfinite(world[0]).all():
                return None
            ring = world[1:][np.isfinite(world[1:]).all(axis=1)]
            cx, cy = cam_t.cx, cam_t.cy
            return dict(ev, center_w=world[0].tolist(), outline_w=ring[:, :2].tolist(),
                        outline_z=ring[:, 2].tolist(),
                        center_offset_px=float(np.hypot(ev["centroid_px"][0] - cx, ev["centroid_px"][1] - cy)))

        dets = [d for d in map(place, regions) if d is not None]
        groups = merge_detections(dets, self.config.merge_m)
        n_dry = 0
        if self.config.max_dry_share is not None:
            measured = rank_art.read_measured(inputs["ranked"])
            dry_dets = [d for d in map(place, (e for e in measured if e.get("dropped") == "dry at LiDAR"))
                        if d is not None]
            shares = dry_share(dets, groups, dry_dets, self.config.merge_m)
            n_dry = sum(1 for sh in shares if sh >= self.config.max_dry_share)
            groups = [g for g, sh in zip(groups, shares, strict=True) if sh < self.config.max_dry_share]
        areas = [aggregate(dets, g) for g in groups]
        areas.sort(key=lambda a: (-a["score"], a["best_frame"]))
        crs = info["crs"]
        for rank, a in enumerate(areas, start=1):
            lon, lat, h = to_wgs84(info["crs_wkt"], np.asarray([a["center_w"]]))
            ring = np.asarray(a["outline_w"], dtype=float)
            if len(ring) >= 3:
                rz = np.c_[ring, np.asarray(a["outline_z"])[: len(ring)]]
                olon, olat, _ = to_wgs84(info["crs_wkt"], rz)
                a["outline_lonlat"] = [[float(x), float(y)] for x, y in zip(olon, olat, strict=False)]
            else:
                a["outline_lonlat"] = []
            a.update(rank=rank, area_id=f"a{rank:04d}", lon_deg=float(lon[0]), lat_deg=float(lat[0]),
                     x_w=a["center_w"][0], y_w=a["center_w"][1], z_w=float(h[0]), crs=crs)
        locate_art.write_areas(out_dir, areas)
        rank_meta = inputs["ranked"].meta.get("run_json", {}).get("rank", {})
        funnel = {"frames": len(rows), "frames_with_detections": rank_meta.get("frames_with_detections", 0),
                  "detections": rank_meta.get("detections", 0), "ranked_detections": len(dets),
                  "areas": len(areas), "areas_dropped_dry": n_dry}
        return {"summary": f"{len(dets)} detections -> {len(areas)} areas", "run_json": {"funnel": funnel}}
