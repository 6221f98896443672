"""ortho's artifacts, all on one north-up grid in the flight CRS (Cloud-Optimised GeoTIFFs via
rasterio: 512 px tiles, DEFLATE with the floating-point predictor, average overviews down to
one tile, NaN nodata):

- thermal_ortho.tif: float32, the nadir-most mosaic of the thermal frames, deg C when every
  frame used is radiometric, otherwise relative values (the frames' own grey levels / counts);
  the tag UNITS says which ("degC" or "relative");
- dsm.tif: float32 m, the LiDAR DSM resampled (bilinear) onto the grid;
- lidar_intensity.tif: float32 0..255 (8-bit scale of the normalised intensity), nearest cell;
  NaN where nothing returned (true voids, i.e. water, included);
- ortho.json: grid (x0, y0, cell_m, rows, cols), crs_wkt, units, through, frames used and cells
  won per frame, coverage, gsd_m, p2 / p98 of the mosaic, cog_valid.

- thermal_overlay.png + thermal_overlay.json: the palette-coloured mosaic warped to WGS84 for
  the KMZ's GroundOverlay (overlay_png), and its LatLonBox, palette range and units; made once
  by ortho, so that an export-only rerun does not rebuild it.

Readers: read_meta, read_mosaic (decimated through the overviews), read_overlay, cog_validate.
Builders: overlay_png (the overlay from a written mosaic), write_overlay."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from levee_inspect.io.artifacts import entry_dir, read_json, write_json

MOSAIC = "thermal_ortho.tif"
DSM = "dsm.tif"
INTENSITY = "lidar_intensity.tif"
META = "ortho.json"
OVERLAY_PNG = "thermal_overlay.png"
OVERLAY_META = "thermal_overlay.json"
FILES = (MOSAIC, DSM, INTENSITY)
UNITS_C = "degC"
UNITS_REL = "relative"


def write_cog(path: Path, values: np.ndarray, transform, crs_wkt: str, tags: dict | None = None,
              description: str = "") -> Path:
    """(rows, cols) float32 -> a Cloud-Optimised GeoTIFF (NaN nodata); transform in GDAL order."""
    import rasterio
    import rasterio.shutil
    from affine import Affine
    from rasterio.io import MemoryFile

    arr = np.ascontiguousarray(values, dtype=np.float32)
    rows, cols = arr.shape
    profile = dict(driver="GTiff", dtype="float32", count=1, height=rows, width=cols,
                   crs=rasterio.crs.CRS.from_wkt(crs_wkt), transform=Affine.from_gdal(*transform),
                   nodata=float("nan"), tiled=True, blockxsize=512, blockysize=512)
    with MemoryFile() as mem:
        with mem.open(**profile) as ds:
            ds.write(arr, 1)
            if tags:
                ds.update_tags(**{k: str(v) for k, v in tags.items()})
            if description:
                ds.set_band_description(1, description)
        with mem.open() as src:
            rasterio.shutil.copy(src, str(path), driver="COG", COMPRESS="DEFLATE", PREDICTOR="3",
                                 BLOCKSIZE="512", OVERVIEW_RESAMPLING="AVERAGE", LEVEL="1",
                                 SPARSE_OK="TRUE", NUM_THREADS="2")
    return Path(path)


def cog_validate(path: Path) -> tuple[bool, list[str], list[str]]:
    """rio-cogeo's validation: (valid, errors, warnings)."""
    from rio_cogeo.cogeo import cog_validate as _validate

    return _validate(str(path), quiet=True)


def write_ortho(out_dir: Path, mosaic: np.ndarray, dsm: np.ndarray | None, intensity8: np.ndarray | None,
                transform, crs_wkt: str, meta: dict) -> dict:
    """Write the three GeoTIFFs (dsm / intensity optional) and ortho.json; returns meta with
    cog_valid (rio-cogeo on each file written)."""
    out_dir = Path(out_dir)
    units = meta.get("units", UNITS_C)
    write_cog(out_dir / MOSAIC, mosaic, transform, crs_wkt, {"UNITS": units},
              "thermal mosaic, deg C" if units == UNITS_C else "thermal mosaic, relative values (not deg C)")
    written = [MOSAIC]
    if dsm is not None:
        write_cog(out_dir / DSM, dsm, transform, crs_wkt, {"UNITS": "m"}, "LiDAR DSM, m")
        written.append(DSM)
    if intensity8 is not None:
        write_cog(out_dir / INTENSITY, intensity8, transform, crs_wkt, {"UNITS": "8-bit intensity"},
                  "LiDAR intensity, 0..255; nodata = no return")
        written.append(INTENSITY)
    valid = {}
    for name in written:
        ok, errors, _w = cog_validate(out_dir / name)
        valid[name] = bool(ok) if not errors else False
    meta = dict(meta, files=written, cog_valid=valid, crs_wkt=crs_wkt, transform=list(transform))
    write_json(out_dir / META, meta)
    return meta


def read_meta(handle) -> dict:
    return read_json(entry_dir(handle) / META)


def mosaic_path(handle) -> Path:
    return entry_dir(handle) / MOSAIC


def read_mosaic(handle, max_px: int | None = None, name: str = MOSAIC) -> tuple[np.ndarray, tuple]:
    """((rows, cols) float32 with NaN nodata, GDAL transform); with max_px the longest side is
    decimated to at most max_px through the overviews (average)."""
    import rasterio
    from rasterio.enums import Resampling

    with rasterio.open(entry_dir(handle) / name) as ds:
        h, w = ds.height, ds.width
        if max_px and max(h, w) > max_px:
            f = max(h, w) / float(max_px)
            oh, ow = max(1, int(round(h / f))), max(1, int(round(w / f)))
            arr = ds.read(1, out_shape=(oh, ow), resampling=Resampling.average, masked=False)
            t = ds.transform @ ds.transform.scale(w / ow, h / oh)
        else:
            arr = ds.read(1)
            t = ds.transform
    return arr.astype(np.float32), t.to_gdal()


def palette_rgba(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(H, W, 4) uint8 RGBA: inferno palette over lo..hi (dark = cold), alpha 0 on NaN."""
    import cv2

    v = np.asarray(values, dtype=np.float32)
    fin = np.isfinite(v)
    g = np.clip((np.nan_to_num(v, nan=lo) - lo) / max(hi - lo, 1e-6) * 255.0, 0, 255).astype(np.uint8)
    bgr = cv2.applyColorMap(g, cv2.COLORMAP_INFERNO)
    rgba = np.dstack([bgr[..., ::-1], np.where(fin, 255, 0).astype(np.uint8)])
    return rgba


def write_overlay(out_dir: Path, overlay: dict) -> None:
    """overlay_png's result as thermal_overlay.png + thermal_overlay.json."""
    out_dir = Path(out_dir)
    (out_dir / OVERLAY_PNG).write_bytes(overlay["png"])
    write_json(out_dir / OVERLAY_META, {k: v for k, v in overlay.items() if k != "png"})


def read_overlay(handle) -> dict:
    """{png, north, south, east, west, lo, hi, units}, as overlay_png returns it."""
    d = entry_dir(handle)
    return {**read_json(d / OVERLAY_META), "png": (d / OVERLAY_PNG).read_bytes()}


def overlay_png(handle, max_px: int = 2048) -> dict:
    """The palette-coloured mosaic for a KML GroundOverlay: warped to a WGS84 lon/lat grid (a
    LatLonBox is north-up in lon/lat, a UTM grid is not), PNG with transparency.
    Returns {png, north, south, east, west, lo, hi, units}."""
    import cv2
    import rasterio
    from affine import Affine
    from rasterio.crs import CRS
    from rasterio.enums import Resampling
    from rasterio.warp import calculate_default_transform, reproject

    meta = read_meta(handle)
    arr, gt = read_mosaic(handle, max_px=max_px)
    src_t = Affine.from_gdal(*gt)
    src_crs = CRS.from_wkt(meta["crs_wkt"])
    dst_crs = CRS.from_epsg(4326)
    h, w = arr.shape
    left, top = src_t.c, src_t.f
    right, bottom = left + w * src_t.a, top + h * src_t.e
    dst_t, dw, dh = calculate_default_transform(src_crs, dst_crs, w, h, left=left, bottom=bottom,
                                                right=right, top=top)
    dst = np.full((dh, dw), np.nan, dtype=np.float32)
    reproject(arr, dst, src_transform=src_t, src_crs=src_crs, dst_transform=dst_t, dst_crs=dst_crs,
              src_nodata=np.nan, dst_nodata=np.nan, resampling=Resampling.bilinear)
    lo, hi = meta.get("p2"), meta.get("p98")
    if lo is None or hi is None:
        fin = dst[np.isfinite(dst)]
        lo, hi = (float(np.percentile(fin, 2)), float(np.percentile(fin, 98))) if fin.size else (0.0, 1.0)
    rgba = palette_rgba(dst, float(lo), float(hi))
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))
    if not ok:
        raise RuntimeError("cv2.imencode failed on the thermal overlay")
    del rasterio
    return {"png": buf.tobytes(), "west": float(dst_t.c), "north": float(dst_t.f),
            "east": float(dst_t.c + dw * dst_t.a), "south": float(dst_t.f + dh * dst_t.e),
            "lo": float(lo), "hi": float(hi), "units": meta.get("units", UNITS_C)}
