"""Small helpers shared by stage modules: reading what upstream stages wrote."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np


def write_json(path: Path, obj) -> None:
    """Deterministic JSON (sorted keys) so identical results give identical digests."""
    path.write_text(json.dumps(obj, sort_keys=True, indent=0, default=_default), encoding="utf-8")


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
    p = Path(path)
    return _read_json_cached(str(p), p.stat().st_mtime_ns)


def frame_rows(ingest_dir: Path) -> dict[str, dict]:
    """stem -> frame-table row of the ingest stage's output."""
    return {r["stem"]: r for r in read_json(Path(ingest_dir) / "frames.json")}


def flight_info(ingest_dir: Path) -> dict:
    return read_json(Path(ingest_dir) / "flight.json")


def save_npz(path: Path, **arrays) -> None:
    """np.savez_compressed is deterministic (fixed zip timestamps): same arrays, same bytes."""
    np.savez_compressed(path, **arrays)
