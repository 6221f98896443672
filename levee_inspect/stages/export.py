"""export (flight): the field outputs: hazards.kmz (ranked placemarks coloured by urgency,
outlines, chips embedded), hazards.kml, hazards.geojson (RFC 7946), hazards.csv, chips whose
file names carry the Avg value (paper), report.html (offline, self-contained) and the
predicted masks (masks/<stem>.png) that `evaluate` scores."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import cv2
import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.pipeline import FlightStage
from levee_inspect.stages.common import flight_info, read_json


class ExportConfig(StageConfig):
    title: str = Field("levee_inspect: suspected seepage / piping / backflow", max_length=200)
    chip_px: int = Field(192, ge=32, le=1024, description="side of each chip image")
    chip_margin: float = Field(1.0, ge=0, description="context around the region, in region sizes")
    min_chip_m: float = Field(2.0, gt=0, description="smallest chip footprint on the ground")
    write_masks: bool = True
    overview_max_px: int = Field(1400, ge=200, le=4000)


class Export(FlightStage):
    name = "export"
    version = "1"
    Config = ExportConfig
    inputs = ("areas", "frames", "enhanced", "segmented", "dilated", "aligned", "lidar")
    deliverables = ("*",)
    code_modules = ("levee_inspect.io.outputs", "levee_inspect.io.kml", "levee_inspect.io.hazards",
                    "levee_inspect.io.report", "levee_inspect.stages.align")

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.io.hazards import HazardArea
        from levee_inspect.io.outputs import write_outputs

        c = self.config
        areas_raw = read_json(inputs["areas"].path / "areas.json")
        info = flight_info(inputs["frames"].path)
        enh, ali, dil = inputs["enhanced"], inputs["aligned"], inputs["dilated"]
        areas = []
        for a in areas_raw:
            chips = self._chips(a, enh, ali, dil)
            keys = set(HazardArea.__dataclass_fields__) - {"chips", "extra"}
            core = {k: a[k] for k in keys if k in a}
            extra = {k: a[k] for k in ("lidar_coverage", "min_temp_c", "ring_temp_c", "dilated", "intensity_ratio",
                                       "ring_intensity", "flight_delta_t_c") if k in a}
            areas.append(HazardArea(**core, chips=chips, extra=extra))
        path_ll = _flight_path_lonlat(info)
        overview = self._overview(info, inputs["lidar"].path, inputs)
        write_outputs(areas, out_dir, c.title, overview=overview, flight_path_lonlat=path_ll)
        n_masks = 0
        if c.write_masks:
            seg = inputs["segmented"]
            (out_dir / "masks").mkdir(exist_ok=True)
            for fid, p in seg.frames.items():
                shutil.copyfile(Path(p) / "mask.png", out_dir / "masks" / f"{fid}.png")
                n_masks += 1
        return {"summary": f"{len(areas)} areas, {n_masks} masks"}

    def _chips(self, a: dict, enh, ali, dil) -> dict:
        fid = a["best_frame"]
        if fid not in enh.frames or fid not in ali.frames:
            return {}
        img_t = cv2.imread(str(Path(enh.frames[fid]) / "enhanced.png"), cv2.IMREAD_GRAYSCALE)
        rgb = cv2.imread(str(Path(ali.frames[fid]) / "rgb.jpg"), cv2.IMREAD_COLOR)
        from levee_inspect.stages.align import load_lidar_view

        inten, void = load_lidar_view(Path(ali.frames[fid]))
        lid8 = np.nan_to_num(inten, nan=0.0).clip(0, 255).astype(np.uint8)
        lid_bgr = cv2.cvtColor(lid8, cv2.COLOR_GRAY2BGR)
        lid_bgr[void] = (255, 80, 0)  # true voids (water) in blue
        lid_bgr[~np.isfinite(inten)] = (60, 60, 60)
        x, y, w, h = a["bbox_px"]
        gsd = float(a.get("gsd_m") or 0.027)
        side = max(w, h) * (1 + 2 * self.config.chip_margin)
        side = int(max(side, self.config.min_chip_m / gsd, 16))
        cx, cy = x + w / 2, y + h / 2
        x0, y0 = int(round(cx - side / 2)), int(round(cy - side / 2))
        H, W = img_t.shape
        th_bgr = cv2.applyColorMap(255 - img_t, cv2.COLORMAP_INFERNO)  # warm bright: the usual LWIR look
        out = {}
        for kind, im in (("thermal", th_bgr), ("rgb", rgb), ("lidar", lid_bgr)):
            canvas = np.zeros((side, side, 3), dtype=np.uint8)
            sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(W, x0 + side), min(H, y0 + side)
            if sx1 > sx0 and sy1 > sy0:
                canvas[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = im[sy0:sy1, sx0:sx1]
            chip = cv2.resize(canvas, (self.config.chip_px, self.config.chip_px), interpolation=cv2.INTER_NEAREST
                              if side < self.config.chip_px else cv2.INTER_AREA)
            f = self.config.chip_px / side
            ring = (np.asarray([[x - x0, y - y0], [x + w - x0, y - y0], [x + w - x0, y + h - y0],
                                [x - x0, y + h - y0]]) * f).astype(np.int32)
            cv2.polylines(chip, [ring], True, (0, 255, 0), 1)
            out[kind] = chip
        return out

    def _overview(self, info, lidar_dir, inputs) -> dict:
        from levee_inspect.stages.lidar import load_rasters

        r = load_rasters(lidar_dir)
        vals = np.asarray(r["intensity"].values)
        step = max(1, int(math.ceil(max(vals.shape) / self.config.overview_max_px)))
        small = (vals[::step, ::step] * 255.0).astype(np.float32)
        small[np.asarray(r["void"].values)[::step, ::step]] = 0.0
        g = r["intensity"]
        funnel = inputs["areas"].meta.get("run_json", {}).get("funnel")
        skipped = list(inputs["frames"].meta.get("skipped", []))
        return {
            "title": self.config.title,
            "flight": Path(info["root"]).name,
            "crs": info["crs"],
            "raster": small,
            "raster_kind": "intensity",
            "raster_geotransform": (g.x0, g.cell_m * step, 0.0, g.y0, 0.0, -g.cell_m * step),
            "funnel": funnel,
            "skipped": skipped,
        }


def _flight_path_lonlat(info: dict) -> list[list[float]]:
    from levee_inspect.geometry.georef import to_wgs84

    xy = np.asarray(info.get("trajectory_xy") or [], dtype=float)
    if len(xy) == 0:
        return []
    lon, lat, _ = to_wgs84(info["crs_wkt"], np.c_[xy, np.zeros(len(xy))])
    return [[float(a), float(b)] for a, b in zip(lon, lat, strict=False)]
