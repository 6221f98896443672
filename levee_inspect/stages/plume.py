"""plume (flight): water plumes, a flight-level detector beside the per-frame spot detections.
Groundwater or seep water entering a river or floodwater from the bank shows as a large diffuse
patch of water warmer (winter) or colder (summer) than the water body's own level: tens to
hundreds of m2, which the spot segmenter never outlines (docs/devils_river.md). The frames are
mapped onto a coarse working grid over the ortho mosaic's bounds through the same poses as ortho
(its boresight fit included), levelled per frame when they are not radiometric, the water body
is found (LiDAR water cells, a DEM's low area, or the thermal mosaic's smooth low-texture
region) and plumes are the connected water cells beyond k x the water's spread that reach the
bank (imaging/water_plume.py). Writes plumes.json and plume_grid.npz (io/artifacts/plume.py);
export writes them as areas of kind `water_plume`, ranked on their own track."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from levee_inspect.imaging.water_plume import PlumeConfig
from levee_inspect.io.artifacts import enhance as enhance_art
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.io.artifacts import ortho as ortho_art
from levee_inspect.io.artifacts import plume as plume_art
from levee_inspect.io.artifacts import polarity as polarity_art
from levee_inspect.pipeline import FlightStage


class Plume(FlightStage):
    name = "plume"
    version = "1"
    Config = PlumeConfig
    inputs = ("frames", "enhanced", "lidar", "ortho", "polarity")

    def run(self, inputs, out_dir: Path, ctx):
        import cv2

        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.georef import to_wgs84
        from levee_inspect.geometry.ortho import OrthoGrid, ThermalPoseView, frame_window, resample_to_grid
        from levee_inspect.geometry.pose import CameraPose
        from levee_inspect.imaging import water_plume as wp

        c = self.config
        om = ortho_art.read_meta(inputs["ortho"])
        units = om.get("units", ortho_art.UNITS_C)
        polarity, pol_basis = self._polarity(inputs)
        record = {"units": units, "polarity": polarity, "polarity_basis": pol_basis, "areas": [],
                  "enabled": c.enabled}
        if not c.enabled:
            plume_art.write_plumes(out_dir, record)
            return {"summary": "disabled (plume.enabled: false)", "run_json": {"plume": record}}
        rows = {r["stem"]: r for r in ingest_art.read_frame_list(inputs["frames"])}
        info = ingest_art.read_flight_info(inputs["frames"])
        enh = inputs["enhanced"]
        cam = CameraModel.from_dict(info["thermal_cam"])
        og = OrthoGrid.from_dict(om["grid"])
        grid = wp.work_grid(og.bounds, max(c.cell_m, og.cell_m))
        rasters = lidar_art.read_rasters(inputs["lidar"])
        dsm = rasters["dsm_m"]
        z = resample_to_grid(dsm, grid, "bilinear")
        st = dsm.finite_stats()
        z_lo, z_hi, z_med = float(st[0]), float(st[1]), float(st[2]) if len(st) > 2 else float(np.nanmedian(z))
        # the same poses as ortho: the thermal pose, with ortho's boresight correction if it fitted one
        bfit = om.get("boresight_fit") or {}
        R_b = cv2.Rodrigues(np.deg2rad(np.asarray(bfit.get("rotvec_deg", [0.0, 0.0, 0.0]), float)))[0]
        stems = [f for f in om.get("frames", []) if f in rows and f in enh.frames]
        samples = []
        for fid in stems:
            r = rows[fid]
            view = ThermalPoseView(cam, CameraPose(np.asarray(r["center_w"]), np.asarray(r["R_wc"]) @ R_b))
            gsd = max(float(r["center_w"][2]) - z_med, 0.1) / float(cam.fx)
            win = frame_window(view, cam, grid, z_lo, z_hi, 0.5)
            img = enhance_art.read_temp_c(enh.frames[fid])
            samples.append(wp.sample_frame(grid, z, view, img, gsd, win) if win is not None
                           else wp.FrameSamples(np.zeros(0, np.int64), np.zeros(0, np.float32),
                                                np.zeros(0, np.float32)))
        level = c.level == "on" or (c.level == "auto" and units != ortho_art.UNITS_C)
        offsets, lev_info = (wp.level_offsets(samples, c.min_overlap_cells, cols=grid.cols) if level else (None, None))
        values, winner = wp.compose(grid, samples, offsets)
        covered = np.isfinite(values)
        surface = lidar_art.read_grid(inputs["lidar"]).get("surface", "lidar")
        water, winfo = self._water(c, rasters, surface, grid, z, values, covered)
        labels, found = wp.find_plumes(values, water, grid.cell_m, polarity, c)
        areas = []
        for k, d in enumerate(found, start=1):
            m = labels == k
            seen, best = wp.frames_seen(np.flatnonzero(m), samples, winner)
            rc = wp.outline_cells(m)
            ring_xy = grid.xy_of(rc[:, 0], rc[:, 1]) if len(rc) else np.zeros((0, 2))
            pt = grid.xy_of(*d["cell"])
            zc = float(z[d["cell"]]) if np.isfinite(z[d["cell"]]) else z_med
            lon, lat, _ = to_wgs84(info["crs_wkt"], np.c_[np.r_[pt[None], ring_xy], np.zeros(len(ring_xy) + 1)])
            ring_ll = [[float(a), float(b)] for a, b in zip(lon[1:], lat[1:], strict=True)]
            if ring_ll:
                ring_ll.append(list(ring_ll[0]))
            areas.append({
                "rank": k, "area_id": f"plume_{k:02d}", "kind": plume_art.KIND, "sign": d["sign"],
                "center_w": [float(pt[0]), float(pt[1]), zc], "lon_deg": float(lon[0]), "lat_deg": float(lat[0]),
                "outline_w": [[float(x), float(y)] for x, y in ring_xy], "outline_lonlat": ring_ll,
                "area_m2": round(d["area_m2"], 3), "contrast": round(d["contrast"], 3),
                "peak_contrast": round(d["peak"], 3), "level": round(d["level"], 3),
                "spread": round(d["spread"], 4), "excess_sigma": round(d["excess_sigma"], 3),
                "score": round(d["score"], 3), "bank_m": round(d["bank_m"], 3),
                "frames": [stems[i] for i, _s in seen], "frame_shares": [round(s, 3) for _i, s in seen],
                "best_frame": stems[best] if best >= 0 else "", "water_source": winfo["source"],
                "urgency": "high" if d["area_m2"] >= c.high_area_m2 else "medium"})
        if (water & covered).sum() >= 10:
            _d, _b, lvl, spr = wp.water_stats(values, water & covered, grid.cell_m, c)
            winfo.update(level_median=lvl, spread=spr, level="local median over plume.background_m")
        record.update(water=winfo, levelling=lev_info, grid=grid.to_dict(), areas=areas, frames_used=len(stems),
                      thresholds={"k_sigma": c.k_sigma, "min_area_m2": c.min_area_m2, "bank_m": c.bank_m})
        plume_art.write_plumes(out_dir, record, values, water, labels)
        unit_txt = "deg C" if units == ortho_art.UNITS_C else "relative"
        top = ", ".join(f"{a['area_m2']:.0f} m2 {a['contrast']:+.1f} {unit_txt}" for a in areas[:3])
        summ = (f"{len(areas)} water plume(s) ({polarity}), water {winfo['water_m2']:.0f} m2 from {winfo['source']}"
                + (f": {top}" if areas else ""))
        rj = {k: v for k, v in record.items() if k != "areas"}
        rj["areas"] = [{k: a[k] for k in ("rank", "area_id", "sign", "area_m2", "contrast", "score", "bank_m",
                                          "best_frame", "urgency")} for a in areas]
        return {"summary": summ, "run_json": {"plume": rj}}

    def _polarity(self, inputs) -> tuple[str, str]:
        c = self.config
        if c.polarity != "auto":
            return c.polarity, "config plume.polarity"
        used = {m.get("polarity") for m in inputs["enhanced"].meta.values() if m.get("polarity")}
        if len(used) == 1:
            return used.pop(), "the polarity enhance used (enhance.polarity, or the polarity stage's decision)"
        if len(used) > 1:
            return "both", f"enhance used {sorted(used)}"
        return polarity_art.read_decision(inputs["polarity"]), "the polarity stage's decision"

    def _water(self, c, rasters, surface, grid, z, values, covered):
        """The water mask by c.water_source (auto: LiDAR water cells, else a DEM's low area, else
        the thermal rule); a source without evidence falls through to the next."""
        from levee_inspect.geometry.ortho import resample_to_grid
        from levee_inspect.geometry.rasters import Raster
        from levee_inspect.imaging import water_plume as wp
        from levee_inspect.imaging.polarity import water_raster

        g = rasters["dsm_m"]
        src = c.water_source
        tried = []
        if src in ("auto", "lidar") and surface == "lidar":
            wl = water_raster(rasters, c.lidar_window_m, c.lidar_ratio).astype(np.float32)
            on = resample_to_grid(Raster(wl, g.x0, g.y0, g.cell_m, g.crs), grid, "nearest") > 0.5
            water, info = wp.water_from_lidar(on, covered, grid.cell_m, c)
            if water.any() or src == "lidar":
                return water, info
            tried.append(f"lidar: {float((on & covered).sum()) * grid.cell_m ** 2:.1f} m2 of LiDAR water cells in "
                         f"view, no body of {c.min_water_m2:g} m2")
        if src in ("auto", "dem") and surface == "dem":
            water, info = wp.water_from_dem(z, values, grid.cell_m, c)
            if water.any() or src == "dem":
                return water, info
            tried.append("dem: no low area")
        water, info = wp.water_from_thermal(values, grid.cell_m, c)
        if tried:
            info["tried_first"] = tried
        return water, info
