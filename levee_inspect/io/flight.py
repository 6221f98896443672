"""Flight folder: flight.yaml + rig resolution + file index (DESIGN.md section 2).

Public API
----------
load_flight(flight_dir, rigs_dir=None) -> Flight
Flight fields: root (Path), config_path, crs (pyproj.CRS), rig (dict, overrides merged),
    thermal_cam / rgb_cam (CameraModel), thermal_mount / rgb_mount (Mounting), thermal_files,
    rgb_files, lidar_files (sorted lists of Path), pos_path, triggers_path (Path, may not exist),
    thermal_format, time_system, raw (the parsed flight.yaml).
deep_merge(base, override) -> dict   (override wins; nested dicts merged, other values replaced)
FLIGHT_KEYS   the allowed top-level keys of flight.yaml

flight.yaml:
    rig: aa450_vuepro            # name of <rigs_dir>/<rig>.yaml, or a path to a rig file
    crs: "EPSG:32652"            # projected CRS of world coordinates and (default) the LiDAR
    time_system: gps             # only gps is supported: POS, triggers and LAS gps_time share it
    thermal_format: flir_tiff    # flir_tiff | flir_rjpeg | dji_rjpeg | auto
    overrides: {rgb: {width: 1563, height: 1042, pixel_um: 14.96}}   # deep-merged into the rig
    name / notes / truth: free text / paths, kept in raw
Unknown top-level keys are a ConfigError naming the file and the key. A missing flight.yaml, an
unknown rig or a bad CRS are InputError / ConfigError with a one-line message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from levee_inspect.errors import ConfigError, InputError
from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import Mounting

FLIGHT_KEYS = ("rig", "crs", "time_system", "thermal_format", "overrides", "name", "notes", "truth")
THERMAL_FORMATS = ("flir_tiff", "flir_rjpeg", "dji_rjpeg", "auto")
THERMAL_SUFFIXES = {".tif", ".tiff", ".jpg", ".jpeg"}
RGB_SUFFIXES = {".jpg", ".jpeg"}
LIDAR_SUFFIXES = {".las", ".laz"}


def default_rigs_dir() -> Path:
    """<repo>/configs/rigs (the package sits in <repo>/levee_inspect)."""
    return Path(__file__).resolve().parents[2] / "configs" / "rigs"


def deep_merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for k, v in (override or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


@dataclass
class Flight:
    root: Path
    config_path: Path
    crs: object
    rig: dict
    thermal_cam: CameraModel
    thermal_mount: Mounting
    rgb_cam: CameraModel
    rgb_mount: Mounting
    thermal_files: list[Path] = field(default_factory=list)
    rgb_files: list[Path] = field(default_factory=list)
    lidar_files: list[Path] = field(default_factory=list)
    pos_path: Path | None = None
    triggers_path: Path | None = None
    thermal_format: str = "flir_tiff"
    time_system: str = "gps"
    raw: dict = field(default_factory=dict)


def _list(folder: Path, suffixes: set[str]) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in suffixes and not p.name.startswith(".")
    )


def _resolve_rig(rig: str, flight_root: Path, rigs_dir: Path | None, cfg_path: Path) -> tuple[Path, dict]:
    import yaml

    cands = []
    p = Path(rig)
    if p.suffix in (".yaml", ".yml"):
        cands += [p if p.is_absolute() else flight_root / p, Path.cwd() / p]
    for d in [rigs_dir, default_rigs_dir()]:
        if d is not None:
            cands.append(Path(d) / f"{rig}.yaml")
    for c in cands:
        if c.is_file():
            try:
                with open(c, encoding="utf-8") as fh:
                    data = yaml.safe_load(fh) or {}
            except yaml.YAMLError as exc:
                raise ConfigError(f"invalid YAML in rig file: {str(exc).splitlines()[0]}", path=c) from None
            if not isinstance(data, dict):
                raise ConfigError("rig file must be a mapping", path=c)
            return c, data
    raise ConfigError(
        f"unknown rig {rig!r}",
        path=cfg_path,
        hint="looked in " + ", ".join(str(c.parent) for c in cands[-2:]),
    )


def load_flight(flight_dir: str | Path, rigs_dir: str | Path | None = None) -> Flight:
    """Read FLIGHT/flight.yaml, resolve and merge the rig, index the flight's files."""
    import yaml
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    root = Path(flight_dir)
    if not root.is_dir():
        raise InputError("flight folder not found", path=root)
    cfg_path = root / "flight.yaml"
    if not cfg_path.is_file():
        raise InputError("flight.yaml not found", path=cfg_path, hint="see DESIGN.md section 2")
    try:
        with open(cfg_path, encoding="utf-8") as fh:
            raw = yaml.safe_load(fh) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"invalid YAML: {str(exc).splitlines()[0]}", path=cfg_path) from None
    if not isinstance(raw, dict):
        raise ConfigError("flight.yaml must be a mapping", path=cfg_path)
    for k in raw:
        if k not in FLIGHT_KEYS:
            raise ConfigError(f"unknown key {k!r}", path=cfg_path, hint="allowed: " + ", ".join(FLIGHT_KEYS))
    if "rig" not in raw:
        raise ConfigError("missing key 'rig'", path=cfg_path)
    if "crs" not in raw:
        raise ConfigError("missing key 'crs'", path=cfg_path, hint='e.g. crs: "EPSG:32652"')
    try:
        crs = CRS.from_user_input(raw["crs"])
    except CRSError as exc:
        raise ConfigError(f"crs {raw['crs']!r} is not a valid CRS", path=cfg_path) from exc
    if not crs.is_projected:
        raise ConfigError(f"crs {raw['crs']!r} must be projected (metres), e.g. a UTM zone", path=cfg_path)
    time_system = str(raw.get("time_system", "gps"))
    if time_system != "gps":
        raise ConfigError(f"time_system {time_system!r} not supported", path=cfg_path, hint="use gps")
    fmt = str(raw.get("thermal_format", "flir_tiff"))
    if fmt not in THERMAL_FORMATS:
        raise ConfigError(
            f"thermal_format {fmt!r} unknown", path=cfg_path, hint="one of " + ", ".join(THERMAL_FORMATS)
        )
    overrides = raw.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise ConfigError("overrides must be a mapping", path=cfg_path)

    _, rig = _resolve_rig(str(raw["rig"]), root, Path(rigs_dir) if rigs_dir else None, cfg_path)
    rig = deep_merge(rig, overrides)
    try:
        thermal_cam = CameraModel.from_dict(rig["thermal"])
        rgb_cam = CameraModel.from_dict(rig["rgb"])
        thermal_mount = Mounting.from_dict(rig["thermal"].get("mounting"))
        rgb_mount = Mounting.from_dict(rig["rgb"].get("mounting"))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"rig {raw['rig']!r} camera block invalid ({exc})", path=cfg_path) from exc

    return Flight(
        root=root,
        config_path=cfg_path,
        crs=crs,
        rig=rig,
        thermal_cam=thermal_cam,
        thermal_mount=thermal_mount,
        rgb_cam=rgb_cam,
        rgb_mount=rgb_mount,
        thermal_files=_list(root / "thermal", THERMAL_SUFFIXES),
        rgb_files=_list(root / "rgb", RGB_SUFFIXES),
        lidar_files=_list(root / "lidar", LIDAR_SUFFIXES),
        pos_path=root / "pos" / "trajectory.csv",
        triggers_path=root / "events" / "triggers.csv",
        thermal_format=fmt,
        time_system=time_system,
        raw=raw,
    )
