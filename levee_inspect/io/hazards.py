"""Ranked hazard areas: the record `locate` produces and the GeoJSON / CSV / chip files `export` writes.

Public API:
    HazardArea                      dataclass, one suspected seepage / piping / backflow area
        .to_dict() -> dict           the contract dict (chips left as given)
        HazardArea.from_dict(d)      validate + coerce a contract dict (unknown keys kept in .extra)
    URGENCIES = ("high", "medium", "low")
    default_urgency(avg_intensity, high_below=10.0, medium_below=25.0) -> str
    chip_png_bytes(value, base_dir=None) -> bytes    PNG/JPEG bytes, a path, or a uint8 array -> image bytes
    chip_filenames(area) -> {kind: file name}         e.g. "r003_a0012_avg7.4_thermal.png" (paper: Avg in name)
    chip_files(areas) -> [{kind: (file name, bytes)}]  names unique across areas
    write_chips(areas, chip_dir) -> list[HazardArea]  writes the chip folder; returns copies whose chips are paths
    write_geojson(areas, path) -> Path                RFC 7946 FeatureCollection, one Feature per area
    read_geojson(path) -> list[HazardArea]
    write_csv(areas, path) -> Path                    one row per area, columns CSV_COLUMNS
    CSV_COLUMNS

The contract (one area; lengths in metres of the flight's projected CRS, angles in degrees WGS84):
    rank (int, 1 = most urgent), area_id (str), lon_deg, lat_deg, x_w, y_w, z_w, crs ("EPSG:32652"),
    outline_lonlat [[lon, lat], ...] closed ring, avg_intensity (paper's Avg on the 8-bit LiDAR
    intensity image, 0..255, voids counted as 0), void_fraction (0..1), area_m2, delta_t_c (region
    minus surrounding ring, deg C; negative = colder), mean_temp_c, n_views, frames [stems],
    best_frame (stem), score (higher = more urgent), urgency ("high"|"medium"|"low"),
    class_hint (optional str), chips {"thermal"|"rgb"|"lidar": PNG bytes | path | uint8 array}.

GeoJSON choice: the Feature geometry is the outline Polygon (exterior ring counter-clockwise as RFC 7946
section 3.1.6 asks; a Point when an area has no outline); the area's point is in the properties
lon_deg / lat_deg (and x_w / y_w / z_w in `crs`). Non-finite numbers are written as null (JSON has no NaN).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from levee_inspect.io.atomic import atomic_write_text

URGENCIES = ("high", "medium", "low")
CHIP_KINDS = ("thermal", "rgb", "lidar")

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8\xff"


def default_urgency(avg_intensity: float, high_below: float = 10.0, medium_below: float = 25.0) -> str:
    """Urgency from Avg alone (8-bit LiDAR intensity, voids = 0): the paper flags Avg < 10 (high).

    Used when the ranking stage gives no urgency of its own; a NaN Avg (no LiDAR coverage) is "medium",
    since absent evidence should neither raise nor bury an area.
    """
    if avg_intensity is None or not math.isfinite(avg_intensity):
        return "medium"
    if avg_intensity < high_below:
        return "high"
    if avg_intensity < medium_below:
        return "medium"
    return "low"


def _f(v: Any) -> float:
    """Float, with None -> NaN (JSON null round trip)."""
    if v is None:
        return float("nan")
    return float(v)


def _close_ring(ring: list[list[float]]) -> list[list[float]]:
    if ring and (ring[0][0] != ring[-1][0] or ring[0][1] != ring[-1][1]):
        ring = ring + [list(ring[0])]
    return ring


@dataclass
class HazardArea:
    """One ranked suspected hazard area (see the module docstring for fields and units)."""

    rank: int
    area_id: str
    lon_deg: float
    lat_deg: float
    x_w: float = float("nan")
    y_w: float = float("nan")
    z_w: float = float("nan")
    crs: str = ""
    outline_lonlat: list[list[float]] = field(default_factory=list)
    avg_intensity: float = float("nan")
    void_fraction: float = float("nan")
    area_m2: float = float("nan")
    delta_t_c: float = float("nan")
    mean_temp_c: float = float("nan")
    n_views: int = 0
    frames: list[str] = field(default_factory=list)
    best_frame: str = ""
    score: float = float("nan")
    urgency: str = "medium"
    class_hint: str | None = None
    chips: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rank = int(self.rank)
        if self.rank < 1:
            raise ValueError(f"HazardArea.rank must be >= 1, got {self.rank}")
        self.area_id = str(self.area_id)
        for name in ("lon_deg", "lat_deg", "x_w", "y_w", "z_w", "avg_intensity", "void_fraction", "area_m2",
                     "delta_t_c", "mean_temp_c", "score"):
            setattr(self, name, _f(getattr(self, name)))
        if not (-180.0 <= self.lon_deg <= 180.0 and -90.0 <= self.lat_deg <= 90.0):
            raise ValueError(f"HazardArea {self.area_id}: lon/lat out of range ({self.lon_deg}, {self.lat_deg})")
        if math.isfinite(self.void_fraction) and not (0.0 <= self.void_fraction <= 1.0):
            raise ValueError(f"HazardArea {self.area_id}: void_fraction must be in 0..1, got {self.void_fraction}")
        if self.urgency not in URGENCIES:
            raise ValueError(f"HazardArea {self.area_id}: urgency must be one of {URGENCIES}, got {self.urgency!r}")
        self.crs = str(self.crs or "")
        self.n_views = int(self.n_views)
        self.frames = [str(s) for s in (self.frames or [])]
        self.best_frame = str(self.best_frame or "")
        self.class_hint = None if self.class_hint is None else str(self.class_hint)
        ring = [[float(p[0]), float(p[1])] for p in (self.outline_lonlat or [])]
        self.outline_lonlat = _close_ring(ring)
        self.chips = dict(self.chips or {})
        unknown = set(self.chips) - set(CHIP_KINDS)
        if unknown:
            raise ValueError(f"HazardArea {self.area_id}: unknown chip kinds {sorted(unknown)}; use {CHIP_KINDS}")

    def to_dict(self) -> dict[str, Any]:
        """The contract dict; chips are passed through unchanged; `extra` keys are merged at top level."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("chips", "extra")}
        d["outline_lonlat"] = [list(p) for p in self.outline_lonlat]
        d["frames"] = list(self.frames)
        d["chips"] = dict(self.chips)
        for k, v in self.extra.items():
            d.setdefault(k, v)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HazardArea:
        """Build from a contract dict. Missing urgency -> default_urgency(avg_intensity); unknown keys -> .extra."""
        names = {f.name for f in fields(cls)}
        known = {k: v for k, v in d.items() if k in names and k != "extra"}
        extra = dict(d.get("extra") or {})
        extra.update({k: v for k, v in d.items() if k not in names})
        for req in ("rank", "area_id", "lon_deg", "lat_deg"):
            if req not in known or known[req] is None:
                raise ValueError(f"hazard area dict lacks required key {req!r}")
        if known.get("urgency") is None:
            known["urgency"] = default_urgency(_f(known.get("avg_intensity")))
        return cls(**known, extra=extra)


def _as_area(a: HazardArea | dict) -> HazardArea:
    return a if isinstance(a, HazardArea) else HazardArea.from_dict(a)


def _sorted_areas(areas) -> list[HazardArea]:
    out = [_as_area(a) for a in areas]
    # flight-level water plumes (extra kind "water_plume") are ranked on their own track, after the spots
    out.sort(key=lambda a: (a.extra.get("kind") == "water_plume", a.rank, a.area_id))
    return out


# ----------------------------------------------------------------------------------------- chips


def chip_png_bytes(value: Any, base_dir: str | os.PathLike | None = None) -> bytes:
    """Image bytes for a chip given as PNG/JPEG bytes, a file path, or a uint8 array.

    Arrays: (H, W) gray or (H, W, 3) BGR / (H, W, 4) BGRA uint8 (OpenCV order), encoded as PNG.
    Relative paths resolve against base_dir. Raises ValueError for anything else.
    """
    if isinstance(value, (bytes, bytearray, memoryview)):
        b = bytes(value)
        if not (b.startswith(_PNG_MAGIC) or b.startswith(_JPEG_MAGIC)):
            raise ValueError("chip bytes are neither PNG nor JPEG")
        return b
    if isinstance(value, (str, os.PathLike)):
        p = Path(value)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        return chip_png_bytes(p.read_bytes())
    if isinstance(value, np.ndarray):
        import cv2

        if value.dtype != np.uint8:
            raise ValueError(f"chip arrays must be uint8 (colourise temperatures first), got {value.dtype}")
        if not (value.ndim == 2 or (value.ndim == 3 and value.shape[2] in (1, 3, 4))):
            raise ValueError(f"chip array must be (H, W), (H, W, 3) or (H, W, 4), got {value.shape}")
        ok, buf = cv2.imencode(".png", value)
        if not ok:
            raise ValueError("cv2.imencode failed on a chip")
        return buf.tobytes()
    raise ValueError(f"unsupported chip type {type(value).__name__}")


def _image_ext(data: bytes) -> str:
    return "jpg" if data.startswith(_JPEG_MAGIC) else "png"


_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def _safe_id(area_id: str) -> str:
    if area_id.isdigit():
        return f"a{int(area_id):04d}"
    s = _SAFE.sub("_", area_id).strip("._") or "x"
    return s[:48]


def chip_filenames(area: HazardArea | dict, ext: str = "png") -> dict[str, str]:
    """File name per chip kind, carrying rank, id and the Avg value as the paper does.

    Example: rank 3, area_id "12", avg 7.43 -> {"thermal": "r003_a0012_avg7.4_thermal.png", ...}.
    Ids are reduced to [A-Za-z0-9._-] so the names are safe on every file system and in a KMZ.
    Returns names for every kind in CHIP_KINDS (whether or not the area has that chip).
    """
    a = _as_area(area)
    avg = f"{a.avg_intensity:.1f}" if math.isfinite(a.avg_intensity) else "nan"
    stem = f"r{a.rank:03d}_{_safe_id(a.area_id)}_avg{avg}"
    return {kind: f"{stem}_{kind}.{ext}" for kind in CHIP_KINDS}


def chip_files(areas) -> list[dict[str, tuple[str, bytes]]]:
    """Per area (in the order given): kind -> (file name, image bytes); names made unique across areas."""
    used: set[str] = set()
    out = []
    for a in (_as_area(x) for x in areas):
        d = {}
        for kind in CHIP_KINDS:
            value = a.chips.get(kind)
            if value is None:
                continue
            data = chip_png_bytes(value)
            name = chip_filenames(a, ext=_image_ext(data))[kind]
            base, ext = os.path.splitext(name)
            i = 1
            while name in used:  # equal ranks and ids: keep every chip rather than overwrite one
                name = f"{base}_{i}{ext}"
                i += 1
            used.add(name)
            d[kind] = (name, data)
        out.append(d)
    return out


def write_chips(areas, chip_dir: str | os.PathLike) -> list[HazardArea]:
    """Write every area's chips into chip_dir under chip_filenames(), replacing the folder as a whole.

    The folder is published atomically (levee_inspect.io.atomic.atomic_dir), so chips of an earlier run
    with other ranks do not linger. chip_dir must be a folder of chips only: if it holds anything but
    .png/.jpg files, ValueError (nothing is deleted). Returns copies of the areas whose .chips map
    kind -> absolute path string of the written file.
    """
    from levee_inspect.io.atomic import atomic_dir

    d = Path(chip_dir)
    if d.exists():
        foreign = sorted(p.name for p in d.iterdir() if p.is_dir() or p.suffix.lower() not in (".png", ".jpg"))
        if foreign or not d.is_dir():
            raise ValueError(f"{d}: chip folder holds other files ({foreign[:3]}); give chips a folder of their own")
    areas = _sorted_areas(areas)
    files = chip_files(areas)  # read every source image before the old folder is swapped out
    with atomic_dir(d) as tmp:
        for c in files:
            for name, data in c.values():
                (tmp / name).write_bytes(data)
    final = d.resolve()
    return [replace(a, chips={k: str(final / name) for k, (name, _data) in c.items()}, frames=list(a.frames),
                    extra=dict(a.extra)) for a, c in zip(areas, files, strict=True)]


# ----------------------------------------------------------------------------------------- GeoJSON


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _jsonable(v: Any) -> Any:
    if isinstance(v, float):
        return _num(v)
    if isinstance(v, (np.floating,)):
        return _num(float(v))
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (str, int, bool)) or v is None:
        return v
    return str(v)


def _ccw(ring: list[list[float]]) -> list[list[float]]:
    # Shoelace sign: positive = counter-clockwise in lon/lat (x east, y north).
    s = 0.0
    for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=False):
        s += x0 * y1 - x1 * y0
    return ring if s >= 0 else ring[::-1]


def _chip_refs(a: HazardArea, base: Path) -> dict[str, str]:
    refs = {}
    for kind, value in a.chips.items():
        if isinstance(value, (str, os.PathLike)):
            p = Path(value)
            if p.is_absolute():
                try:
                    p = Path(os.path.relpath(p, base))
                except ValueError:
                    pass
            refs[kind] = p.as_posix()
    return refs


def _feature(a: HazardArea, base: Path) -> dict[str, Any]:
    props: dict[str, Any] = {
        "rank": a.rank,
        "area_id": a.area_id,
        "urgency": a.urgency,
        "score": a.score,
        "avg_intensity": a.avg_intensity,
        "void_fraction": a.void_fraction,
        "area_m2": a.area_m2,
        "delta_t_c": a.delta_t_c,
        "mean_temp_c": a.mean_temp_c,
        "n_views": a.n_views,
        "frames": list(a.frames),
        "best_frame": a.best_frame,
        "class_hint": a.class_hint,
        "lon_deg": a.lon_deg,
        "lat_deg": a.lat_deg,
        "x_w": a.x_w,
        "y_w": a.y_w,
        "z_w": a.z_w,
        "crs": a.crs,
    }
    refs = _chip_refs(a, base)
    if refs:
        props["chips"] = refs
    if a.extra:
        props["extra"] = a.extra
    if len(a.outline_lonlat) >= 4:
        ring = _ccw(a.outline_lonlat)
        geom = {"type": "Polygon", "coordinates": [ring]}
        xs = [p[0] for p in ring]
        ys = [p[1] for p in ring]
        bbox = [min(xs), min(ys), max(xs), max(ys)]
    else:
        geom = {"type": "Point", "coordinates": [a.lon_deg, a.lat_deg]}
        bbox = [a.lon_deg, a.lat_deg, a.lon_deg, a.lat_deg]
    return {"type": "Feature", "id": a.area_id, "bbox": bbox, "geometry": geom, "properties": _jsonable(props)}


def write_geojson(areas, path: str | os.PathLike) -> Path:
    """Write an RFC 7946 FeatureCollection (WGS84, [lon, lat] order), features in rank order; atomic.

    Chip values that are paths are stored relative to the file's directory under properties.chips;
    bytes/array chips are not stored (write_chips first to get files).
    """
    p = Path(path)
    base = p.resolve().parent
    feats = [_feature(a, base) for a in _sorted_areas(areas)]
    doc = {"type": "FeatureCollection", "features": feats}
    text = json.dumps(doc, ensure_ascii=False, allow_nan=False, indent=1) + "\n"
    return atomic_write_text(p, text)


def read_geojson(path: str | os.PathLike) -> list[HazardArea]:
    """Read a file written by write_geojson; chip paths come back absolute (resolved against its folder)."""
    p = Path(path)
    doc = json.loads(p.read_text(encoding="utf-8"))
    if doc.get("type") != "FeatureCollection":
        raise ValueError(f"{p}: not a GeoJSON FeatureCollection")
    base = p.resolve().parent
    out = []
    for feat in doc.get("features", []):
        props = dict(feat.get("properties") or {})
        geom = feat.get("geometry") or {}
        if geom.get("type") == "Polygon":
            props["outline_lonlat"] = [list(c[:2]) for c in geom["coordinates"][0]]
        if props.get("lon_deg") is None and geom.get("type") == "Point":
            props["lon_deg"], props["lat_deg"] = geom["coordinates"][:2]
        chips = props.pop("chips", None) or {}
        props["chips"] = {k: str((base / v).resolve()) for k, v in chips.items()}
        if "area_id" not in props and "id" in feat:
            props["area_id"] = feat["id"]
        out.append(HazardArea.from_dict(props))
    return out


# ----------------------------------------------------------------------------------------- CSV

CSV_COLUMNS = (
    "rank", "area_id", "urgency", "score", "lon_deg", "lat_deg", "x_w", "y_w", "z_w", "crs",
    "avg_intensity", "void_fraction", "area_m2", "delta_t_c", "mean_temp_c", "n_views", "best_frame",
    "frames", "class_hint", "chip_thermal", "chip_rgb", "chip_lidar",
)


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        # repr = shortest string that round-trips, so reruns give byte-identical files.
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_csv(areas, path: str | os.PathLike) -> Path:
    """One row per area in rank order, header CSV_COLUMNS; frames joined with ';'; atomic; UTF-8.

    Chip columns hold the chip file path relative to the CSV's folder (empty when not a file).
    """
    p = Path(path)
    base = p.resolve().parent
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for a in _sorted_areas(areas):
        d = {c: getattr(a, c, None) for c in CSV_COLUMNS}
        refs = _chip_refs(a, base)
        d["frames"] = ";".join(a.frames)
        for kind in CHIP_KINDS:
            d[f"chip_{kind}"] = refs.get(kind, "")
        w.writerow([_csv_cell(d[c]) for c in CSV_COLUMNS])
    return atomic_write_text(p, buf.getvalue())
