"""rank's artifacts: regions.json (the kept regions, ranked: frame, label, centroid_px,
bbox_px, area_m2, avg_intensity, void_fraction, lidar_coverage, temperatures and contrasts,
score, urgency, ...) and all_regions.json (every measured region, before the cuts)."""

from __future__ import annotations

from pathlib import Path

from levee_inspect.io.artifacts import entry_dir, read_json, write_json

RANKED = "regions.json"
ALL = "all_regions.json"


def write_ranked(out_dir: Path, kept: list[dict], measured: list[dict]) -> None:
    write_json(Path(out_dir) / RANKED, kept)
    write_json(Path(out_dir) / ALL, measured)


def read_ranked(handle) -> list[dict]:
    return read_json(entry_dir(handle) / RANKED)


def read_measured(handle) -> list[dict]:
    """Every measured region, kept or not; a dropped one carries its reason in `dropped`."""
    return read_json(entry_dir(handle) / ALL)
