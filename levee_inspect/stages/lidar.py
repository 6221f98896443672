"""lidar (flight): LAS/LAZ tiles -> georeferenced rasters over the thermal frames' ground:
DSM (highest return), DTM, mean intensity, returns per cell and true voids.

The raster cell is coarser than the thermal GSD on purpose: at 2.7 cm even a dense LiDAR
leaves most cells empty, so a cell holds several expected returns (default 10 cm) and
`fill_sampling_gaps` fills cells that are empty only by sampling chance while keeping true
voids (water returns nothing: a void is evidence of water, not missing data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.errors import InputError
from levee_inspect.pipeline import FlightStage
from levee_inspect.stages.common import flight_info, read_json, write_json


class LidarConfig(StageConfig):
    cell_m: float | None = Field(None, gt=0.005, le=5.0,
                                 description="raster cell (m); None: chosen from the point density so that a "
                                             "cell holds returns_per_cell returns")
    returns_per_cell: float = Field(8.0, gt=0, description="expected returns per cell when cell_m is None")
    min_cell_m: float = Field(0.05, gt=0.005)
    max_cell_m: float = Field(0.5, gt=0.01)
    chunk_points: int = Field(2_000_000, ge=10_000)
    margin_m: float = Field(5.0, ge=0, description="grid margin around the thermal footprints")
    outlier_removal: bool = Field(False, description="open3d statistical outlier removal per chunk")
    gap_min_expected: float = Field(4.0, gt=0, description="window for gap filling holds this many expected returns")
    gap_min_support: float = Field(0.25, gt=0, le=1, description="share of expected returns that marks a gap, not a void")
    ground_classes: tuple[int, ...] = (2,)
    water_classes: tuple[int, ...] = (9,)


class Lidar(FlightStage):
    name = "lidar"
    version = "1"
    Config = LidarConfig
    inputs = ("flight", "frames")
    code_modules = ("levee_inspect.io.lidar", "levee_inspect.geometry.rasters")

    def run(self, inputs, out_dir: Path, ctx):
        from pyproj import CRS

        from levee_inspect.geometry.camera import CameraModel
        from levee_inspect.geometry.rasters import fill_sampling_gaps
        from levee_inspect.io.lidar import OnePassFailed, lidar_file_info

        info = flight_info(inputs["frames"].path)
        rows = read_json(inputs["frames"].path / "frames.json")
        files = [Path(p) for p in info["lidar_files"]]
        if not files:
            raise InputError("no LAS/LAZ file in the flight", path=Path(info["root"]) / "lidar",
                             hint="the rank stage needs LiDAR intensity")
        crs = CRS.from_wkt(info["crs_wkt"])
        zmins = []
        for f in files:
            try:
                b = lidar_file_info(f, scan=False)["bounds"]
                zmins.append(b[2])
            except Exception:  # noqa: BLE001 - unreadable files are reported by the chunk reader
                continue
        cam = CameraModel.from_dict(info["thermal_cam"])
        centers = np.array([r["center_w"] for r in rows], dtype=float)
        ground_z = float(np.median(zmins)) if zmins else float(np.min(centers[:, 2]) - 30.0)
        alt = np.maximum(centers[:, 2] - ground_z, 1.0)
        half = 0.5 * np.hypot(cam.width, cam.height) * cam.pixel_size_m / cam.focal_m * alt + self.config.margin_m
        bounds = (float((centers[:, 0] - half).min()), float((centers[:, 1] - half).min()),
                  float((centers[:, 0] + half).max()), float((centers[:, 1] + half).max()))
        fallback = None
        try:
            # each file decoded once (the density and the intensity scale from the first chunk)
            lr, cell_m, density0, skipped = self._rasterize(files, crs, bounds, one_pass=True)
        except OnePassFailed as exc:
            # rare: a later chunk was corrupt or brighter than the first implied; read carefully
            fallback = f"{exc}; every file read again with a first pass"
            lr, cell_m, density0, skipped = self._rasterize(files, crs, bounds, one_pass=False)
        if skipped and len(skipped) == len(files):
            # every file was unusable: say why, not "no return inside the footprint"
            raise InputError("no usable LAS/LAZ file: " + "; ".join(f"{Path(s['file']).name}: {s['reason']}"
                                                                     for s in skipped)[:400],
                             path=Path(info["root"]) / "lidar", hint="the rank stage needs LiDAR intensity")
        if lr.n_points == 0:
            raise InputError("no LiDAR return inside the thermal frames' footprint", path=files[0],
                             hint="check the LiDAR CRS against flight.yaml's crs")
        inten, void = fill_sampling_gaps(lr.intensity_mean, lr.count, min_expected=self.config.gap_min_expected,
                                         min_support=self.config.gap_min_support)
        dsm_filled, _ = fill_sampling_gaps(lr.dsm_m, lr.count, min_expected=self.config.gap_min_expected,
                                           min_support=self.config.gap_min_support)
        # true voids (water) get the surrounding surface height so rays still meet the ground
        dsm_vals = dsm_filled.values.copy()
        holes = ~np.isfinite(dsm_vals)
        dtm = lr.dtm_m.values
        dsm_vals[holes] = dtm[holes]
        if (~np.isfinite(dsm_vals)).any():
            from scipy import ndimage

            bad = ~np.isfinite(dsm_vals)
            idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
            dsm_vals = dsm_vals[tuple(idx)]
        g = lr.dsm_m
        # the DSM's height range and median, once: every ray cast of the frame stages needs them
        dsm_stats = g.with_values(dsm_vals.astype(np.float32)).finite_stats()
        # one .npy per raster so frame stages can memory-map them instead of decoding a zip
        for name, arr in (("dsm_m", dsm_vals.astype(np.float32)), ("dtm_m", dtm.astype(np.float32)),
                          ("intensity", inten.values.astype(np.float32)), ("count", lr.count.values.astype(np.int32)),
                          ("void", void.astype(bool)), ("water_count", lr.water_count.values.astype(np.int32))):
            np.save(out_dir / f"{name}.npy", arr)
        n_pts = int(lr.n_points)
        cell_area = cell_m ** 2
        occ = lr.count.values > 0
        density = float(lr.count.values[occ].mean() / cell_area) if occ.any() else 0.0
        grid = {"x0": g.x0, "y0": g.y0, "cell_m": g.cell_m, "shape": list(g.shape), "crs_wkt": info["crs_wkt"],
                "dtm_source": lr.dtm_source, "dsm_stats": None if dsm_stats is None else list(dsm_stats)}
        write_json(out_dir / "grid.json", grid)
        stats = {"n_points": n_pts, "density_per_m2": density, "cell_m": cell_m, "density_first_chunk_per_m2": density0, "void_fraction": float(void.mean()),
                 "decode_passes": 1 if fallback is None else 2, "one_pass_fallback": fallback,
                 "raw_empty_fraction": float((~occ).mean()), "files": [str(f) for f in files],
                 "bounds": list(bounds)}
        write_json(out_dir / "stats.json", stats)
        return {"skipped": skipped, "summary": f"{n_pts} returns, {density:.0f}/m2, cell {cell_m * 100:.1f} cm, "
                                               f"voids {void.mean():.1%}",
                "run_json": {"lidar": stats}}


    def _rasterize(self, files, crs, bounds, one_pass: bool):
        """(LidarRasters, cell_m, density of the first chunk or None, skipped files)."""
        from levee_inspect.geometry.rasters import rasterize_lidar
        from levee_inspect.io.lidar import iter_lidar_chunks

        skipped: list[dict] = []
        chunks = iter_lidar_chunks(files, chunk_points=self.config.chunk_points, crs_override=crs,
                                   target_crs=crs, skipped=skipped, one_pass=one_pass)
        cell_m, density0 = self.config.cell_m, None
        if cell_m is None:
            # peek at the first chunk with points (an empty file may come first); it is handed
            # on to the rasteriser, not decoded again
            held, ch = [], None
            for ch in chunks:
                held.append(ch)
                if len(ch):
                    break
            density0 = estimate_density(held)
            cell_m = float(np.clip(np.sqrt(self.config.returns_per_cell / max(density0, 1e-6)),
                                   self.config.min_cell_m, self.config.max_cell_m))
            chunks = _prepend(held, chunks)
            del ch
        lr = rasterize_lidar(chunks, bounds, cell_m, crs=crs,
                             ground_classes=tuple(self.config.ground_classes),
                             water_classes=tuple(self.config.water_classes),
                             outliers=self.config.outlier_removal)
        return lr, cell_m, density0, skipped


def _prepend(held: list, rest):
    held.reverse()
    while held:
        yield held.pop()  # the list gives up its reference: one chunk alive at a time
    yield from rest


def estimate_density(chunks) -> float:
    """Returns per m2 where the sensor saw something, from the first chunk: points over the
    area of the 1 m cells they occupy (robust to strip shape and to voids)."""
    for ch in chunks:
        if len(ch.x) == 0:
            continue
        cells = np.unique(np.floor(ch.x).astype(np.int64) * 1_000_003 + np.floor(ch.y).astype(np.int64))
        return float(len(ch.x) / max(len(cells), 1))
    return 0.0


RASTERS = ("dsm_m", "dtm_m", "intensity", "count", "void", "water_count")


def load_rasters(lidar_dir: Path) -> dict:
    """Rasters of a lidar stage output as levee_inspect.geometry.rasters.Raster, memory-mapped."""
    from pyproj import CRS

    from levee_inspect.geometry.rasters import Raster

    grid = read_json(Path(lidar_dir) / "grid.json")
    crs = CRS.from_wkt(grid["crs_wkt"])
    out = {k: Raster(np.load(Path(lidar_dir) / f"{k}.npy", mmap_mode="r"), grid["x0"], grid["y0"], grid["cell_m"], crs)
           for k in RASTERS}
    if "dsm_stats" in grid:
        out["dsm_m"].remember_stats(grid["dsm_stats"])
    return out
