"""polarity (flight): does seep water show colder or warmer than the land-side ground on this
flight? Water cells from the LiDAR (voids, class 9, cells that return little), ground cells
(bare, low, returning), both seen through each thermal frame's pose; the decision rule and its
fallbacks are in imaging/polarity.py. Without LiDAR (grid.json surface dem / flat) the water
body is each frame's large smooth low-texture region (decide_thermal; docs/polarity.md). Writes polarity.json (the decision only); the evidence
goes to the manifest and run.json. enhance and rank use the decision when their own polarity
is `auto` (the default)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.errors import FrameSkip
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.io.artifacts import polarity as polarity_art
from levee_inspect.pipeline import FlightStage


class PolarityConfig(StageConfig):
    max_frames: int = Field(40, ge=1, description="frames examined, evenly spaced along the flight")
    step_px: int = Field(8, ge=1, le=32, description="one ray every step_px thermal pixels")
    water_ratio: float = Field(0.4, gt=0, lt=1, description="water cell: intensity or returns below this x the local median")
    water_window_m: float = Field(5.0, gt=0, description="neighbourhood of that local median")
    max_object_m: float = Field(0.5, gt=0, description="ground cell: DSM - DTM below this (no tree, car, building)")
    min_water_px: int = Field(200, ge=1)
    min_ground_px: int = Field(500, ge=1)
    min_tail_excess: float = Field(0.10, gt=0, le=1, description="|f_cold - f_warm| for strong water evidence")
    min_agreement: float = Field(0.6, ge=0, le=1, description="share of frames leaning the flight's way")
    min_anomaly_ratio: float = Field(1.5, ge=1, description="fallback: one sign's compact anomalies this many times the other's")
    thermal_window_px: int = Field(9, ge=3, description="no LiDAR: local std window of the thermal texture (px)")
    thermal_ratio: float = Field(0.5, gt=0, le=1, description="no LiDAR: water body = local std below this x the frame's median")
    thermal_min_frac: float = Field(0.05, gt=0, lt=1, description="no LiDAR: smallest water body (share of the frame)")
    thermal_close_px: int = Field(5, ge=0, description="no LiDAR: closing of the water body (px)")
    thermal_erode_px: int = Field(4, ge=0, description="no LiDAR: margin between water and ground samples (px)")
    thermal_k_sigma: float = Field(3.0, gt=0, description="no LiDAR: a tail sample is this many spreads off the water's level")
    thermal_min_frames: int = Field(3, ge=1, description="no LiDAR: frames with a water body for strong evidence")
    thermal_min_tail_ratio: float = Field(2.0, ge=1, description="no LiDAR: winning tail this many times the other")
    thermal_min_tail_share: float = Field(0.01, gt=0, lt=1, description="no LiDAR: winning tail's share of the water")
    frozen_ground_c: float = Field(-2.0, description="no LiDAR, radiometric: ground median below this -> warm")
    tiff_scale: float = Field(0.04, gt=0, description="FLIR TIFF: T_C = counts * scale + offset (as enhance)")
    tiff_offset_c: float = -273.15


class Polarity(FlightStage):
    name = "polarity"
    version = "2"
    Config = PolarityConfig
    inputs = ("frames", "lidar")

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.pose import CameraPose
        from levee_inspect.imaging.polarity import (
            compact_anomalies,
            decide,
            decide_thermal,
            frame_samples,
            thermal_water_samples,
            water_raster,
        )
        from levee_inspect.io.thermal import read_thermal

        c = self.config
        rows = ingest_art.read_frame_list(inputs["frames"])
        info = ingest_art.read_flight_info(inputs["frames"])
        rasters = lidar_art.read_rasters(inputs["lidar"])
        cam = CameraModel.from_dict(info["thermal_cam"])
        # no LiDAR (a DEM or flat ground): no water cells; the water body comes from the thermal texture
        thermal_only = lidar_art.read_grid(inputs["lidar"]).get("surface", "lidar") != "lidar"
        water = None if thermal_only else water_raster(rasters, c.water_window_m, c.water_ratio)
        radiometric = info.get("thermal_format") != "raw_counts_tiff"
        pick = rows if len(rows) <= c.max_frames else [rows[int(i)] for i in
                                                       np.linspace(0, len(rows) - 1, c.max_frames).round()]
        temps, water_by_frame, ground = {}, [], []
        for r in pick:
            try:
                fr = read_thermal(r["thermal_path"], tiff_scale=c.tiff_scale, tiff_offset_c=c.tiff_offset_c)
            except FrameSkip:
                continue
            t = fr.temp_c
            temps[r["stem"]] = t
            if thermal_only:
                radiometric = radiometric and bool(fr.meta.get("radiometric", True))
                s = thermal_water_samples(t, c.thermal_window_px, c.thermal_ratio, c.thermal_min_frac,
                                          c.thermal_close_px, c.thermal_erode_px, c.step_px)
                water_by_frame.append(s["water_c"])
                ground.append(s["ground_c"])
                continue
            pose = CameraPose(np.asarray(r["center_w"]), np.asarray(r["R_wc"]))
            s = frame_samples(cam, pose, rasters, water, t, c.step_px, max_object_m=c.max_object_m)
            water_by_frame.append(s["water_c"])
            ground.append(s["ground_c"])

        def anomalies():
            tot = {"cold": 0.0, "warm": 0.0, "n_cold": 0, "n_warm": 0}
            for t in list(temps.values())[:: max(1, len(temps) // 12)]:  # at most ~12 frames
                for k, v in compact_anomalies(t).items():
                    tot[k] += v
            return tot

        ground_c = np.concatenate(ground) if ground else np.zeros(0)
        if thermal_only:
            d = decide_thermal(water_by_frame, ground_c, radiometric, anomalies, c.thermal_k_sigma,
                               c.thermal_min_frames, c.thermal_min_tail_ratio, c.thermal_min_tail_share,
                               c.min_agreement, c.frozen_ground_c,
                               {"min_water_px": c.min_water_px, "min_ground_px": c.min_ground_px,
                                "min_tail_excess": c.min_tail_excess, "min_agreement": c.min_agreement,
                                "min_anomaly_ratio": c.min_anomaly_ratio})
        else:
            d = decide(water_by_frame, ground_c, anomalies, c.min_water_px, c.min_ground_px, c.min_tail_excess,
                       c.min_agreement, c.min_anomaly_ratio)
        d["frames_examined"] = len(temps)
        polarity_art.write_decision(out_dir, d["polarity"])
        return {"summary": f"{d['polarity']} ({d['basis']}, {d['strength']}): {d['reason']}",
                "decision": d, "run_json": {"polarity": d}}
