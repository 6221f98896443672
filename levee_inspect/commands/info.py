"""`levee-inspect info PATH... [--json]`: what is in thermal, RGB, LiDAR files or a flight folder.

One result per PATH (with --json: one JSON object per line). Keys:
- every object: path, kind
- thermal (kind flir_rjpeg | dji_rjpeg | tiff | jpeg_8bit): width, height, camera_model,
  capture_time, radiometric, t_min_c, t_median_c, t_max_c, warnings
- RGB (kind rgb): width, height, capture_time, t_exif_s, make, model, gps
- LiDAR (kind lidar): n_points, crs, crs_epsg, bounds, intensity_min, intensity_max,
  intensity_full_scale, classes {code: count}, las_version, point_format, has_gps_time
- flight folder (kind flight): rig, crs, thermal_format, n_thermal_files, n_rgb_files,
  n_lidar_files, n_pairs, n_skipped, delta_t_mean_s / std_s / max_abs_s, skip_reasons, pos {...}
- unreadable: kind "error", error (the one-line reason)
The command exits 1 after printing all paths if any path was an error.

A plain JPEG is taken as RGB unless it is single-channel or lies in a folder named `thermal`
(then it is an 8-bit non-radiometric thermal frame); --as forces one reading.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

_LABELS = {
    "flir_rjpeg": "FLIR R-JPEG",
    "dji_rjpeg": "DJI R-JPEG",
    "tiff": "radiometric TIFF",
    "jpeg_8bit": "8-bit JPEG (not radiometric)",
    "rgb": "RGB JPEG",
    "lidar": "LAS/LAZ",
    "flight": "flight folder",
    "error": "error",
}


def _thermal_info(path: Path) -> dict:
    import numpy as np

    from levee_inspect.io.thermal import read_thermal

    fr = read_thermal(path)
    t = fr.temp_c
    finite = t[np.isfinite(t)]
    m = fr.meta
    out = {"path": str(path), "kind": m["kind"]}
    out.update({k: m.get(k) for k in ("width", "height", "camera_model", "capture_time", "radiometric")})
    out.update(
        {
            "t_min_c": float(finite.min()) if finite.size else None,
            "t_median_c": float(np.median(finite)) if finite.size else None,
            "t_max_c": float(finite.max()) if finite.size else None,
            "warnings": m.get("warnings", []),
        }
    )
    for k in ("emissivity", "reflected_temp_c", "scale", "offset_c", "decoder"):
        if k in m:
            out[k] = m[k]
    return out


def _rgb_info(path: Path) -> dict:
    from levee_inspect.io.rgb import read_rgb_meta

    m = read_rgb_meta(path)
    out = {"path": str(path), "kind": "rgb"}
    out.update({k: m[k] for k in ("width", "height", "capture_time", "t_exif_s", "make", "model", "gps")})
    return out


def _lidar_info(path: Path) -> dict:
    from levee_inspect.io.lidar import lidar_file_info

    i = lidar_file_info(path)
    out = {"path": str(path), "kind": "lidar"}
    for k in (
        "n_points",
        "crs",
        "crs_epsg",
        "bounds",
        "intensity_min",
        "intensity_max",
        "intensity_full_scale",
        "has_intensity",
        "las_version",
        "point_format",
        "has_gps_time",
    ):
        out[k] = i.get(k)
    out["classes"] = {str(c): n for c, n in i["classes"].items()}
    return out


def _flight_info(path: Path) -> dict:
    from levee_inspect.io.events import read_triggers
    from levee_inspect.io.flight import load_flight
    from levee_inspect.io.frames import build_frame_table, pairing_summary
    from levee_inspect.io.pos import Trajectory

    fl = load_flight(path)
    from levee_inspect.io.dji_flight import build_dji_frame_table, is_dji_layout

    if is_dji_layout(fl):  # poses from the photos' DJI XMP (docs/ingest.md, DJI M3T flight folder)
        rows, skipped, meta = build_dji_frame_table(fl)
        out = {"path": str(path), "kind": "flight", "rig": fl.rig.get("name"), "crs": fl.crs.to_string(),
               "thermal_format": fl.thermal_format, **pairing_summary(fl, rows, skipped),
               "dji": {k: v for k, v in meta.items() if k != "trajectory_xy"}, "skipped": skipped[:50]}
        return out
    traj = Trajectory.from_csv(fl.pos_path, fl.crs)
    trig = read_triggers(fl.triggers_path)
    rows, skipped = build_frame_table(fl, traj, trig)
    out = {
        "path": str(path),
        "kind": "flight",
        "rig": fl.rig.get("name"),
        "crs": fl.crs.to_string(),
        "thermal_format": fl.thermal_format,
    }
    out.update(pairing_summary(fl, rows, skipped))
    out["pos"] = {
        "n_samples": len(traj.t_s),
        "t_min_s": traj.t_min_s,
        "t_max_s": traj.t_max_s,
        "median_dt_s": traj.median_dt_s,
        "n_gaps": len(traj.gaps),
    }
    out["skipped"] = skipped[:50]
    return out


def _is_thermal_jpeg(path: Path) -> bool:
    from PIL import Image

    from levee_inspect.io.thermal import detect_thermal_kind

    kind = detect_thermal_kind(path)
    if kind != "jpeg_8bit":
        return True
    if path.parent.name.lower() == "thermal":
        return True
    with Image.open(path) as im:
        return im.mode in ("L", "I;16", "I")


def describe(path: str | Path, as_kind: str | None = None) -> dict:
    """The info object of one path (never raises for a bad file: kind 'error' instead)."""
    from levee_inspect.errors import LeveeError

    p = Path(path)
    try:
        if p.is_dir():
            if not (p / "flight.yaml").is_file():
                return {"path": str(p), "kind": "error", "error": f"{p}: folder without flight.yaml"}
            return _flight_info(p)
        if not p.exists():
            return {"path": str(p), "kind": "error", "error": f"{p}: no such file"}
        suffix = p.suffix.lower()
        if suffix in (".las", ".laz"):
            return _lidar_info(p)
        if as_kind == "rgb":
            return _rgb_info(p)
        if as_kind == "thermal" or suffix in (".tif", ".tiff"):
            return _thermal_info(p)
        if p.stat().st_size == 0:
            return {"path": str(p), "kind": "error", "error": f"{p}: empty file (0 bytes)"}
        if _is_thermal_jpeg(p):
            return _thermal_info(p)
        return _rgb_info(p)
    except LeveeError as exc:
        return {"path": str(p), "kind": "error", "error": exc.one_line()}
    except Exception as exc:  # noqa: BLE001 - info must report every path, whatever breaks
        return {"path": str(p), "kind": "error", "error": f"{p}: {type(exc).__name__}: {exc}"}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}" if abs(v) < 1e5 else f"{v:.3f}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def _text(obj: dict) -> str:
    lines = [f"{obj['path']}: {_LABELS.get(obj['kind'], obj['kind'])}"]
    if obj["kind"] == "error":
        lines.append(f"  error: {obj['error']}")
        return "\n".join(lines)
    for k, v in obj.items():
        if k in ("path", "kind") or v is None or v == [] or k == "skipped":
            continue
        lines.append(f"  {k}: {_fmt(v)}")
    for s in obj.get("skipped", []) or []:
        lines.append(f"  skipped [{s['camera']}] {Path(s['file']).name}: {s['reason']}")
    return "\n".join(lines)


@click.command("info")
@click.argument("paths", nargs=-1, required=True, type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="One JSON object per path, one per line.")
@click.option(
    "--as",
    "as_kind",
    type=click.Choice(["thermal", "rgb"]),
    default=None,
    help="Read JPEGs as thermal or RGB (default: decided from the file).",
)
def command(paths, as_json, as_kind):
    """Describe thermal, RGB, LiDAR files or a flight folder."""
    n_err = 0
    for p in paths:
        obj = describe(p, as_kind)
        n_err += obj["kind"] == "error"
        if as_json:
            click.echo(json.dumps(obj, ensure_ascii=False, default=str))
        else:
            click.echo(_text(obj))
    if n_err:
        sys.exit(1)
