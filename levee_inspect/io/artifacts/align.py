"""align's artifacts, per frame, all in the thermal frame's pixel grid:

- rgb.jpg: the RGB crop, (H, W, 3) BGR (absent for a thermal-only flight);
- lidar.npz: the LiDAR view rank uses, stored at the ray-casting resolution (one value per
  step_px x step_px block: a LiDAR cell spans several thermal px): step_px, shape (H, W),
  intensity8_cells (float32 0..255, NaN outside LiDAR coverage), void_cells (bool: true voids,
  water); with align.direct_too also `<view>_intensity8_cells` / `<view>_void_cells` for the
  view rank does not use. `read_lidar_view` upsamples them to (H, W);
- align.json: gsd_m, agl_m, shift_px (eq. 4), H_i (thermal px -> full-res RGB px of this
  frame; identity without RGB), rgb_reduce, rgb (False: no RGB camera), void_fraction, lidar_coverage, surface (lidar | dem | flat: where the
  ground heights came from; without LiDAR the view has no intensity), pixel_map (bool);
- pixel_map.npz (align.time_offset: raycast only): the frame's thermal px -> full-res RGB px map on a grid of
  nodes (geometry.timeoffset.PixelMap); `rgb_mapper` applies it, or H_i where there is none."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from levee_inspect.io.artifacts import entry_dir, read_json, write_json

RGB = "rgb.jpg"
PIXEL_MAP = "pixel_map.npz"
LIDAR_VIEW = "lidar.npz"
META = "align.json"


def write_rgb_crop(out_dir: Path, bgr: np.ndarray, quality: int) -> None:
    cv2.imwrite(str(Path(out_dir) / RGB), bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])


def write_lidar_view(out_dir: Path, step_px: int, shape: tuple[int, int], views: dict[str, dict], used: str) -> dict:
    """views: {name: {"intensity": (rows, cols) 0..1 cells, "void": (rows, cols) cells}};
    `used` is the one rank reads. Returns what was stored."""
    def cells(a):
        return np.asarray(a, dtype=np.float32)

    out = {"step_px": np.int32(step_px), "shape": np.array(shape, dtype=np.int32),
           "intensity8_cells": cells(views[used]["intensity"] * 255.0), "void_cells": cells(views[used]["void"]) > 0.5}
    for name, view in views.items():
        if name != used:
            out[f"{name}_intensity8_cells"] = cells(view["intensity"] * 255.0)
            out[f"{name}_void_cells"] = cells(view["void"]) > 0.5
    np.savez(Path(out_dir) / LIDAR_VIEW, **out)
    return out


def write_align_meta(out_dir: Path, meta: dict) -> None:
    write_json(Path(out_dir) / META, meta)


def read_align_meta(handle) -> dict:
    return read_json(entry_dir(handle) / META)


def read_rgb_crop(handle) -> np.ndarray | None:
    """(H, W, 3) BGR, or None for a thermal-only flight (no RGB camera)."""
    p = entry_dir(handle) / RGB
    return cv2.imread(str(p), cv2.IMREAD_COLOR) if p.is_file() else None


def read_lidar_view(handle, view: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(intensity8 (H, W) float32 0..255, NaN outside LiDAR coverage; void (H, W) bool) of one
    frame, upsampled (nearest: NaN and voids stay crisp) from the ray-casting cells to the
    thermal grid. view: None (the one rank uses), or "ortho" / "direct" when both were stored."""
    with np.load(entry_dir(handle) / LIDAR_VIEW) as d:
        k = int(d["step_px"])
        h, w = (int(x) for x in d["shape"])
        pre = "" if view is None or f"{view}_intensity8_cells" not in d.files else f"{view}_"
        inten, void = d[f"{pre}intensity8_cells"], d[f"{pre}void_cells"]
    return upsample_cells(inten, k, (h, w)), upsample_cells(void, k, (h, w)) > 0.5


def upsample_cells(cells: np.ndarray, k: int, shape: tuple[int, int]) -> np.ndarray:
    """(rows, cols) cells -> (H, W) float32, each cell repeated over its k x k block, cropped."""
    rows, cols = cells.shape
    return cv2.resize(cells.astype(np.float32), (cols * k, rows * k), interpolation=cv2.INTER_NEAREST)[
        : shape[0], : shape[1]]


def write_pixel_map(out_dir: Path, pmap) -> None:
    np.savez(Path(out_dir) / PIXEL_MAP, **pmap.to_dict())


def read_pixel_map(handle):
    """The frame's geometry.timeoffset.PixelMap, or None (a homography-only mode)."""
    from levee_inspect.geometry.timeoffset import PixelMap

    p = entry_dir(handle) / PIXEL_MAP
    if not p.is_file():
        return None
    with np.load(p) as d:
        return PixelMap.from_dict(d)


def rgb_mapper(handle):
    """A function (N, 2) thermal px -> (N, 2) full-res RGB px for this frame: its pixel map where align stored
    one, else its H_i. Read once; call it for every region of the frame."""
    from levee_inspect.geometry.alignment import apply_h

    pmap = read_pixel_map(handle)
    if pmap is not None:
        return pmap.at
    H = np.asarray(read_align_meta(handle)["H_i"], dtype=np.float64)
    return lambda pts: apply_h(H, np.asarray(pts, dtype=np.float64).reshape(-1, 2))
