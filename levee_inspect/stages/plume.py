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
        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.ortho import OrthoGrid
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
        z, z_lo, z_hi, z_med = wp.ground_on_grid(rasters["dsm_m"], grid)
        # the frames ortho mosaicked, through its poses (its boresight fit included), read one at a time
        stems = [f for f in om.get("frames", []) if f in rows and f in enh.frames]
        frames = ((rows[f]["center_w"], rows[f]["R_wc"], enhance_art.read_temp_c(enh.frames[f])) for f in stems)
        samples = wp.sample_frames(grid, z, cam, frames, z_lo, z_hi, z_med,
                                   (om.get("boresight_fit") or {}).get("rotvec_deg"))
        level = c.level == "on" or (c.level == "auto" and units != ortho_art.UNITS_C)
        offsets, lev_info = (wp.level_offsets(samples, c.min_overlap_cells, cols=grid.cols) if level else (None, None))
        values, winner = wp.compose(grid, samples, offsets)
        covered = np.isfinite(values)
        surface = lidar_art.read_grid(inputs["lidar"]).get("surface", "lidar")
        water, winfo = wp.select_water(c, rasters, surface, grid, z, values, covered)
        labels, found = wp.find_plumes(values, water, grid.cell_m, polarity, c)
        areas = wp.area_records(found, labels, grid, z, z_med, samples, winner, stems, info["crs_wkt"],
                                winfo["source"], c, kind=plume_art.KIND)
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
