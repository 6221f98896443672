"""The artifact catalog: every file the stages hand each other, with its name, schema and
reader/writer, one module per producing stage. Stages and libraries read and write
artifacts only through these modules; a stage never imports another stage.

| module | stage | files (in the stage's cache entry; per frame for frame stages) |
|---|---|---|
| ingest | ingest | frames.json (the frame table), flight.json (CRS, cameras, mounts, rig extrinsics, LiDAR files, trajectory) |
| lidar | lidar | dsm_m / dtm_m / intensity / count / void / water_count .npy rasters, grid.json, stats.json |
| extrinsics | extrinsics | extrinsics.json (H_thermal_to_rgb, delta_t_std_s, pairs, fallbacks) |
| enhance | enhance | temp_c.npy (H, W) float32 deg C, enhanced.png (H, W) uint8 |
| segment | segment | segment.npz (labels int32, prob uint8), mask.png |
| align | align | rgb.jpg (the RGB crop in the thermal grid), lidar.npz (the LiDAR view in ray-casting cells), align.json |
| dilate | dilate | regions.npz (raw and dilated regions) |
| rank | rank | regions.json (kept, ranked), all_regions.json |
| locate | locate | areas.json |
| polarity | polarity | polarity.json (the flight's decision; the evidence is in run.json) |
| ortho | ortho | thermal_ortho.tif, dsm.tif, lidar_intensity.tif (COGs on one grid), ortho.json |
| plume | plume | plumes.json (water-plume areas, kind water_plume), plume_grid.npz (the levelled mosaic, water mask) |

The handles a stage receives as `inputs[slot]`:
- a flight stage: `FlightArtifact` for a flight-level upstream (its entry dir `.path`, its
  manifest `.meta`), `FrameSet` for a frame-level one (per frame: `.frames[fid]` entry dir,
  `.meta[fid]`; `.order`, `.skipped`), or the flight folder (a Path) for `$flight`;
- a frame stage, for one frame: a Path: the frame's entry dir of a frame-level upstream, the
  entry dir of a flight-level one, or the flight folder.
Every reader here takes any of these (`entry_dir`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np


@dataclass
class FlightArtifact:
    """A flight-level stage output: its cache entry directory, manifest meta and content digest."""

    path: Path
    meta: dict
    digest: str


@dataclass
class FrameSet:
    """A frame-level stage output: per frame, the entry directory (or a skip reason)."""

    frames: dict[str, Path]
    skipped: dict[str, str]
    meta: dict[str, dict]
    digest: str
    order: list[str] = field(default_factory=list)


def entry_dir(handle) -> Path:
    """The directory of an artifact handle: a FlightArtifact, a Path or a str."""
    return Path(handle.path) if hasattr(handle, "path") else Path(handle)


def write_json(path: Path, obj) -> None:
    """Deterministic JSON (sorted keys) so identical results give identical digests."""
    Path(path).write_text(json.dumps(obj, sort_keys=True, indent=0, default=_default), encoding="utf-8")


def _default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@lru_cache(maxsize=8)
def _read_json_cached(path: str, mtime_ns: int):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def read_json(path: Path):
    """A JSON file of a cache entry (entries never change once published: memoised by mtime)."""
    p = Path(path)
    return _read_json_cached(str(p), p.stat().st_mtime_ns)
