"""export (flight): the field outputs: hazards.kmz (ranked placemarks coloured by urgency,
outlines, chips embedded, the thermal mosaic of the ortho stage as a GroundOverlay under them),
hazards.kml, hazards.geojson (RFC 7946), hazards.gpkg (GeoPackage: areas, points, flight path),
hazards.csv, chips whose file names carry the Avg value (paper), report.html (offline,
self-contained; its overview drawn over the thermal mosaic) and the predicted masks
(masks/<stem>.png) that `evaluate` scores."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.io.artifacts import align as align_art
from levee_inspect.io.artifacts import enhance as enhance_art
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.io.artifacts import lidar as lidar_art
from levee_inspect.io.artifacts import locate as locate_art
from levee_inspect.io.artifacts import ortho as ortho_art
from levee_inspect.io.artifacts import plume as plume_art
from levee_inspect.io.artifacts import segment as segment_art
from levee_inspect.pipeline import FlightStage


class ExportConfig(StageConfig):
    title: str = Field("levee_inspect: suspected seepage / piping / backflow", max_length=200)
    chip_px: int = Field(192, ge=32, le=1024, description="side of each chip image")
    chip_margin: float = Field(1.0, ge=0, description="context around the region, in region sizes")
    min_chip_m: float = Field(2.0, gt=0, description="smallest chip footprint on the ground")
    write_masks: bool = True
    overview_max_px: int = Field(1400, ge=200, le=4000)
    overview_backdrop: Literal["thermal", "intensity"] = Field(
        "thermal", description="the report overview over the thermal mosaic (ortho) or the LiDAR intensity")
    kmz_overlay: bool = True
    geopackage: bool = True


class Export(FlightStage):
    name = "export"
    version = "1"
    Config = ExportConfig
    inputs = ("areas", "frames", "enhanced", "segmented", "dilated", "aligned", "lidar", "ortho", "polarity", "plumes")
    deliverables = ("*",)

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.io.hazards import HazardArea
        from levee_inspect.io.outputs import OUTPUT_FORMATS, write_outputs

        c = self.config
        areas_raw = locate_art.read_areas(inputs["areas"])
        info = ingest_art.read_flight_info(inputs["frames"])
        enh, ali, dil = inputs["enhanced"], inputs["aligned"], inputs["dilated"]
        areas = []
        for a in areas_raw:
            chips = self._chips(a, enh, ali, dil)
            keys = set(HazardArea.__dataclass_fields__) - {"chips", "extra"}
            core = {k: a[k] for k in keys if k in a}
            extra = {k: a[k] for k in ("lidar_coverage", "min_temp_c", "ring_temp_c", "dilated", "intensity_ratio",
                                       "ring_intensity", "flight_delta_t_c") if k in a}
            if a.get("units") == "relative":
                extra["units"] = "relative: delta_t_c, mean_temp_c and min_temp_c are grey levels / counts, not deg C"
            if a.get("lidar") is False:
                extra["missing_evidence"] = "LiDAR (none on this flight): ranked on the thermal evidence alone"
            areas.append(HazardArea(**core, chips=chips, extra=extra))
        plumes = self._plume_areas(inputs["plumes"], info)
        path_ll = _flight_path_lonlat(info)
        overview = self._overview(info, inputs["lidar"], inputs)
        overview["notes"] = list(overview.get("notes") or []) + [_plume_note(inputs["plumes"], len(plumes))]
        areas += plumes
        overlay = ortho_art.read_overlay(inputs["ortho"]) if c.kmz_overlay else None
        formats = OUTPUT_FORMATS + (("gpkg",) if c.geopackage else ())
        write_outputs(areas, out_dir, c.title, overview=overview, flight_path_lonlat=path_ll, formats=formats,
                      overlay=overlay)
        n_masks = 0
        if c.write_masks:
            seg = inputs["segmented"]
            (out_dir / "masks").mkdir(exist_ok=True)
            for fid, p in seg.frames.items():
                shutil.copyfile(segment_art.mask_path(p), out_dir / "masks" / f"{fid}.png")
                n_masks += 1
        return {"summary": f"{len(areas) - len(plumes)} areas, {len(plumes)} water plumes, {n_masks} masks"}

    def _plume_areas(self, handle, info: dict) -> list:
        """The plume stage's areas as HazardArea records of kind water_plume (their own ranks;
        the evidence record in extra: docs/outputs.md)."""
        from scipy.ndimage import find_objects

        from levee_inspect.imaging.water_plume import plume_chip
        from levee_inspect.io.hazards import HazardArea

        rec = plume_art.read_plumes(handle)
        grid = plume_art.read_grid(handle) if rec.get("areas") else None
        rel = rec.get("units") != ortho_art.UNITS_C
        unit = "relative (counts / grey levels, not deg C)" if rel else "deg C"
        out = []
        boxes = find_objects(grid["labels"]) if grid else []
        for p in rec.get("areas") or []:
            k = int(p["rank"])
            box = boxes[k - 1] if k - 1 < len(boxes) else None
            chip = (plume_chip(grid["values"], grid["labels"], k, self.config.chip_px, box=box)
                    if grid and box is not None else None)
            extra = {"kind": plume_art.KIND, "sign": p["sign"], "contrast": p["contrast"], "contrast_units": unit,
                     "peak_contrast": p["peak_contrast"], "water_level": p["level"], "water_spread": p["spread"],
                     "excess_sigma": p["excess_sigma"], "bank_m": p["bank_m"], "frame_shares": p["frame_shares"],
                     "water_source": p["water_source"],
                     "evidence": (f"{p['sign']} water plume: {p['area_m2']:.1f} m2, mean {p['contrast']:+.2f} "
                                  f"{'(relative)' if rel else 'deg C'} against the water's level "
                                  f"({p['excess_sigma']:.1f} x its spread), within {p['bank_m']:.2f} m of the bank, "
                                  f"seen in {len(p['frames'])} frames, water mask from {p['water_source']}")}
            if rel:
                extra["units"] = "relative: delta_t_c and mean_temp_c are grey levels / counts, not deg C"
            cw = p["center_w"]
            out.append(HazardArea(
                rank=p["rank"], area_id=p["area_id"], lon_deg=p["lon_deg"], lat_deg=p["lat_deg"], x_w=cw[0],
                y_w=cw[1], z_w=cw[2], crs=info.get("crs", ""), outline_lonlat=p["outline_lonlat"],
                area_m2=p["area_m2"], delta_t_c=p["contrast"], mean_temp_c=p["level"] + p["contrast"],
                n_views=len(p["frames"]), frames=p["frames"], best_frame=p["best_frame"], score=p["score"],
                urgency=p["urgency"], class_hint=plume_art.KIND,
                chips={"thermal": chip} if chip is not None else {}, extra=extra))
        return out

    def _chips(self, a: dict, enh, ali, dil) -> dict:
        from levee_inspect.imaging.chips import lidar_bgr, render_chips, thermal_bgr

        fid = a["best_frame"]
        if fid not in enh.frames or fid not in ali.frames:
            return {}
        inten, void = align_art.read_lidar_view(ali.frames[fid])
        pol = enh.meta.get(fid, {}).get("polarity", "cold")  # warm-bright chips whatever the season
        images = {"thermal": thermal_bgr(enhance_art.read_enhanced(enh.frames[fid]), pol),
                  "rgb": align_art.read_rgb_crop(ali.frames[fid]), "lidar": lidar_bgr(inten, void)}
        if images["rgb"] is None:  # a thermal-only flight: no RGB chip
            del images["rgb"]
        c = self.config
        return render_chips(images, a["bbox_px"], float(a.get("gsd_m") or 0.027), c.chip_px, c.chip_margin,
                            c.min_chip_m)

    def _overview(self, info, lidar, inputs) -> dict:
        from levee_inspect.imaging.chips import overview_raster

        funnel = inputs["areas"].meta.get("run_json", {}).get("funnel")
        skipped = list(inputs["frames"].meta.get("skipped", []))
        ov = {"title": self.config.title, "flight": Path(info["root"]).name, "crs": info["crs"],
              "funnel": funnel, "skipped": skipped}
        from levee_inspect.imaging.polarity import describe

        ov["notes"] = describe(inputs["polarity"].meta.get("decision"),
                               {m.get("polarity") for m in inputs["enhanced"].meta.values() if m.get("polarity")})
        if self.config.overview_backdrop == "thermal":
            om = ortho_art.read_meta(inputs["ortho"])
            small, gt = ortho_art.read_mosaic(inputs["ortho"], max_px=self.config.overview_max_px)
            ov.update(raster=small, raster_kind="thermal", raster_geotransform=gt, raster_units=om["units"],
                      raster_range=(om["p2"], om["p98"]) if om.get("p2") is not None else None)
            return ov
        r = lidar_art.read_rasters(lidar)
        small, step = overview_raster(r["intensity"].values, r["void"].values, self.config.overview_max_px)
        g = r["intensity"]
        ov.update(raster=small, raster_kind="intensity",
                  raster_geotransform=(g.x0, g.cell_m * step, 0.0, g.y0, 0.0, -g.cell_m * step))
        return ov


def _plume_note(handle, n: int) -> str:
    rec = plume_art.read_plumes(handle)
    if not rec.get("enabled", True):
        return "Water plumes: not looked for (plume.enabled: false)."
    w = rec.get("water") or {}
    return (f"Water plumes (flight level, ranked P1..): {n} found, polarity {rec.get('polarity')}; water mask "
            f"{w.get('water_m2', 0):.0f} m\u00b2 from {w.get('source', 'n/a')}.")


def _flight_path_lonlat(info: dict) -> list[list[float]]:
    from levee_inspect.geometry.georef import to_wgs84

    xy = np.asarray(info.get("trajectory_xy") or [], dtype=float)
    if len(xy) == 0:
        return []
    lon, lat, _ = to_wgs84(info["crs_wkt"], np.c_[xy, np.zeros(len(xy))])
    return [[float(a), float(b)] for a, b in zip(lon, lat, strict=False)]
