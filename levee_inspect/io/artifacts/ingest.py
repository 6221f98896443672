"""ingest's artifacts: frames.json, the frame table (one row per paired thermal frame: stem,
thermal_path, rgb_path, times, delta_t_s, interpolated poses center_w / R_wc and
rgb_center_w / rgb_R_wc, speed_mps, yaw_deg, velocity_w, file_digest; a DJI flight folder's rows
add pose_source "dji_xmp", time_source, position_source, gimbal_rpy_deg, rel_alt_m, takeoff_h_m),
and flight.json (root, crs, crs_wkt, thermal_cam / rgb_cam camera dicts, mounts, rig_extrinsics,
lidar_files, thermal_format, layout "pos_triggers" | "dji_xmp", trajectory_xy, pos_gaps,
pos_z_min_m / pos_z_median_m (DJI: the take-off height / the median photo height), and for DJI
folders `dji`: the sources, take-off height and RTK flags of levee_inspect.io.dji_flight)."""

from __future__ import annotations

from pathlib import Path

from levee_inspect.io.artifacts import entry_dir, read_json, write_json

FRAMES = "frames.json"
FLIGHT = "flight.json"


def write_frame_table(out_dir: Path, rows: list[dict]) -> None:
    write_json(Path(out_dir) / FRAMES, rows)


def read_frame_list(handle) -> list[dict]:
    """The frame table's rows, in flight order."""
    return read_json(entry_dir(handle) / FRAMES)


def read_frame_table(handle) -> dict[str, dict]:
    """stem -> frame-table row."""
    return {r["stem"]: r for r in read_frame_list(handle)}


def write_flight_info(out_dir: Path, info: dict) -> None:
    write_json(Path(out_dir) / FLIGHT, info)


def read_flight_info(handle) -> dict:
    return read_json(entry_dir(handle) / FLIGHT)
