"""plume's artifacts (the flight-level water-plume detector, imaging/water_plume.py):

- plumes.json: {"units": "degC" | "relative", "polarity": the sign(s) looked for,
  "water": {source, water_m2, level, spread, ...}, "levelling": {...} or null,
  "grid": {x0, y0, cell_m, rows, cols} (the working grid, flight CRS),
  "areas": [one record per plume, rank order]}. Each area: rank (1 = largest score, the
  plume track's own ranking), area_id ("plume_01"), kind "water_plume", sign ("warm"/"cold"),
  center_w [x, y, z], outline_w [[x, y], ...] (closed), lon_deg, lat_deg, outline_lonlat,
  area_m2, contrast (mean value - the water's level, in `units`), peak_contrast, level, spread,
  excess_sigma, score (sigma m2), bank_m, frames [stems], frame_shares [0..1], best_frame,
  water_source, urgency.
- plume_grid.npz: values (float32, the levelled working mosaic, NaN unseen), water (bool),
  labels (int32, 0 = none, k = area of rank k), on the working grid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from levee_inspect.io.artifacts import entry_dir, read_json, write_json

PLUMES = "plumes.json"
GRID = "plume_grid.npz"
KIND = "water_plume"


def write_plumes(out_dir: Path, record: dict, values: np.ndarray | None = None, water: np.ndarray | None = None,
                 labels: np.ndarray | None = None) -> None:
    out_dir = Path(out_dir)
    write_json(out_dir / PLUMES, record)
    if values is not None:
        np.savez_compressed(out_dir / GRID, values=np.asarray(values, np.float32), water=np.asarray(water, bool),
                            labels=np.asarray(labels, np.int32))


def read_plumes(handle) -> dict:
    return read_json(entry_dir(handle) / PLUMES)


def read_areas(handle) -> list[dict]:
    """The plume areas (rank order); [] when the stage was disabled or found none."""
    return list(read_plumes(handle).get("areas") or [])


def read_grid(handle) -> dict | None:
    """{values, water, labels} arrays of the working grid, or None when not written."""
    p = entry_dir(handle) / GRID
    if not p.exists():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in ("values", "water", "labels")}
