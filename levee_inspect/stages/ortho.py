"""ortho (flight): a thermal map of the whole levee. Every thermal frame that enhance produced
(NUC-frozen duplicates and skipped frames never reach it) is orthorectified onto a north-up
grid over the LiDAR DSM and mosaicked, the nadir-most view winning each cell
(geometry/ortho.py). Writes thermal_ortho.tif (float32 deg C, or relative values for
non-radiometric frames), dsm.tif and lidar_intensity.tif on the same grid, as Cloud-Optimised
GeoTIFFs (io/artifacts/ortho.py); export draws the mosaic under the placemarks of the KMZ and
in the report's overview. It changes nothing of the ranked areas."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.errors import InputError
from levee_inspect.io.artifacts import align as align_art
from levee_inspect.io.artifacts import enhance as enhance_art
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.io.artifacts import ortho as ortho_art
from levee_inspect.pipeline import FlightStage


class OrthoConfig(StageConfig):
    through: Literal["calibrated", "rgb", "thermal"] = Field(
        "calibrated", description="calibrated: the thermal pose of the frame table with one boresight correction "
                                  "fitted to the calibrated thermal->RGB route over all frames; rgb: the "
                                  "hard-synced RGB pose and the frame's calibrated thermal->RGB homography "
                                  "(align H_i); thermal: the thermal pose with the rig's nominal mounting")
    cell_m: float | None = Field(None, gt=0.005, le=5.0, description="mosaic cell (m); None: gsd_factor x the "
                                                                      "median thermal GSD, capped by max_cells")
    gsd_factor: float = Field(1.0, gt=0.2, le=20.0)
    max_cells: int = Field(20_000_000, ge=10_000, description="largest grid; the cell grows to stay under it")
    margin_m: float = Field(1.0, ge=0, description="frame windows are searched this far beyond the footprint")
    write_dsm: bool = True
    write_intensity: bool = True
    overlay_max_px: int = Field(2048, ge=256, le=8192, description="longest side of the KMZ's thermal overlay PNG")


class Ortho(FlightStage):
    name = "ortho"
    version = "1"
    Config = OrthoConfig
    inputs = ("frames", "enhanced", "aligned", "lidar")
    deliverables = ortho_art.FILES

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.ortho import (
            Mosaic,
            OrthoGrid,
            RgbHomographyView,
            ThermalPoseView,
            choose_cell,
            fit_boresight,
            frame_bounds,
            frame_window,
            resample_to_grid,
        )
        from levee_inspect.geometry.pose import CameraPose

        c = self.config
        rows = ingest_art.read_frame_list(inputs["frames"])
        info = ingest_art.read_flight_info(inputs["frames"])
        enh, ali = inputs["enhanced"], inputs["aligned"]
        cam_t = CameraModel.from_dict(info["thermal_cam"])
        cam_r = CameraModel.from_dict(info["rgb_cam"])
        rasters = lidar_art.read_rasters(inputs["lidar"])
        dsm = rasters["dsm_m"]
        stats = dsm.finite_stats()
        if stats is None:
            raise InputError("the LiDAR DSM has no finite cell: nothing to orthorectify onto",
                             path=Path(info["root"]) / "lidar", hint="check the LiDAR CRS against flight.yaml's crs")
        z_lo, z_hi = stats[0], stats[1]
        views, gsds, routes = [], [], set()
        rgb_views, pose_list = [], []
        for r in rows:
            fid = r["stem"]
            if fid not in enh.frames or fid not in ali.frames:
                continue
            am = align_art.read_align_meta(ali.frames[fid])
            pose_t = CameraPose(np.asarray(r["center_w"]), np.asarray(r["R_wc"]))
            # a flight without RGB (thermal-only payloads) has no RGB pose: its own pose then
            has_rgb = r.get("rgb_center_w") is not None and am.get("H_i") is not None
            rv = (RgbHomographyView(cam_t, cam_r, CameraPose(np.asarray(r["rgb_center_w"]), np.asarray(r["rgb_R_wc"])),
                                    am["H_i"]) if has_rgb else None)
            views.append((fid, rv if (c.through == "rgb" and rv is not None) else ThermalPoseView(cam_t, pose_t)))
            if rv is not None:
                rgb_views.append(rv)
                pose_list.append(pose_t)
            gsds.append(float(am["gsd_m"]))
        boresight = None
        if c.through == "calibrated" and rgb_views:
            fit = fit_boresight(cam_t, pose_list, rgb_views, dsm)
            boresight = {k: v for k, v in fit.items() if k != "R"}
            views = [(fid, ThermalPoseView(cam_t, CameraPose(v.pose.center_w, np.asarray(v.pose.R_wc) @ fit["R"])))
                     for fid, v in views]
            routes.add("calibrated")
        else:
            routes.update(type(v).__name__ for _f, v in views)
        if not views:
            raise InputError("no thermal frame reached the ortho stage (every frame was skipped upstream)",
                             path=Path(info["root"]) / "thermal", hint="see the skipped frames in run.json")
        fb = [b for b in (frame_bounds(v, cam_t, z_lo, z_hi, c.margin_m) for _f, v in views) if b is not None]
        b = np.asarray(fb)
        db = dsm.bounds
        bounds = (max(b[:, 0].min(), db[0]), max(b[:, 1].min(), db[1]), min(b[:, 2].max(), db[2]),
                  min(b[:, 3].max(), db[3]))
        gsd = float(np.median(gsds))
        cell = c.cell_m if c.cell_m is not None else choose_cell(gsd, bounds, c.gsd_factor, c.max_cells)
        grid = OrthoGrid.for_bounds(bounds, cell)
        if grid.rows * grid.cols > 4 * c.max_cells:
            raise InputError(f"ortho grid of {grid.rows} x {grid.cols} cells at {cell} m is too large",
                             path=Path(info["root"]), hint="raise ortho.cell_m")
        z = resample_to_grid(dsm, grid, "bilinear")
        mosaic = Mosaic(grid, z)
        won, radiometric = {}, True
        for i, (fid, view) in enumerate(views):
            radiometric &= bool(enh.meta.get(fid, {}).get("radiometric", True))
            img = enhance_art.read_temp_c(enh.frames[fid])
            won[fid] = mosaic.add(i, img, view, frame_window(view, cam_t, grid, z_lo, z_hi, c.margin_m))
        vals = mosaic.values
        fin = vals[np.isfinite(vals)]
        p2, p98 = (float(np.percentile(fin, 2)), float(np.percentile(fin, 98))) if fin.size else (None, None)
        inten8 = None
        if c.write_intensity:
            inten8 = resample_to_grid(rasters["intensity"], grid, "nearest") * np.float32(255.0)
        units = ortho_art.UNITS_C if radiometric else ortho_art.UNITS_REL
        through = {frozenset({"calibrated"}): "calibrated", frozenset({"RgbHomographyView"}): "rgb",
                   frozenset({"ThermalPoseView"}): "thermal"}.get(frozenset(routes), "mixed")
        meta = {"grid": grid.to_dict(), "units": units, "through": through, "gsd_m": gsd, "cell_m": cell,
                "frames": [f for f, _v in views], "cells_won": won, "frames_contributing": int(sum(v > 0 for v in won.values())),
                "coverage": float(np.isfinite(vals).mean()), "p2": p2, "p98": p98, "crs": info["crs"],
                "boresight_fit": boresight}
        meta = ortho_art.write_ortho(out_dir, vals, z if c.write_dsm else None, inten8, grid.transform,
                                     info["crs_wkt"], meta)
        ortho_art.write_overlay(out_dir, ortho_art.overlay_png(out_dir, c.overlay_max_px))
        unit_txt = "deg C" if radiometric else "relative values (frames not radiometric)"
        summary = (f"{len(views)} frames -> {grid.cols} x {grid.rows} cells of {cell * 100:.1f} cm "
                   f"({meta['coverage']:.0%} covered), {unit_txt}")
        rj = {k: meta[k] for k in ("units", "through", "gsd_m", "cell_m", "coverage", "cog_valid",
                                   "frames_contributing", "boresight_fit")}
        rj["shape"] = [grid.rows, grid.cols]
        return {"summary": summary, "run_json": {"ortho": rj}}
