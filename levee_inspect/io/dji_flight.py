"""The frame table of a DJI flight folder (M3T, M30T, H20T...): no POS file, no trigger log; each
photo's pose and capture time come from its own DJI XMP / EXIF (levee_inspect.io.dji_xmp).

Public API
----------
is_dji_layout(flight) -> bool
    No pos/trajectory.csv and no events/triggers.csv, and some thermal frame carries DJI XMP
    gimbal angles.
build_dji_frame_table(flight, max_pair_dt_s=1.0, check_files=True, takeoff_h_m=None)
    -> (rows, skipped, meta)
    rows: the frame-table rows of levee_inspect.io.frames (same keys and meaning), plus
    pose_source "dji_xmp", time_source, gimbal_rpy_deg [3], rel_alt_m, takeoff_h_m.
    t_tir_s / t_rgb_s are UTC POSIX seconds. skipped: {file, camera, reason}. meta: counts and
    sources for run.json and flight.json (layout, takeoff_h_m, z_source, time_sources, ...).

Rules:
- Thermal frames: thermal/*_T.JPG (and *_R.JPG, older DJI), or any JPEG in thermal/; RGB: rgb/*
  (*_W.JPG wide, *_V.JPG visible). A tele / zoom frame (*_Z.JPG) is not an RGB partner (skipped
  with that reason): the wide camera shares the thermal's field of view.
- A thermal frame is used when it passes thermal.check_thermal, is radiometric or the flight says
  thermal_format: auto, and its XMP gives a pose and a capture time. Otherwise it is a skip with
  the reason (never a silent drop).
- Pairing: the RGB frame nearest in capture time, within max_pair_dt_s; among RGB frames at the
  same time, the one of the same shot (file name up to the _T / _W suffix) wins. Without any RGB
  frame the flight is thermal-only (the RGB fields describe the thermal camera, as for a POS
  flight without rgb/).
- Poses: camera_pose_from_gimbal(xyz of the photo, gimbal angles, the rig's mounting of that
  camera). z = AbsoluteAltitude, or takeoff_h_m + RelativeAltitude when takeoff_h_m is given (the
  take-off point's height in the flight CRS's datum, e.g. read off a DEM).
- Velocity: central differences of the thermal frames' positions over their capture times (one
  frame: zero); speed_mps its horizontal norm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from levee_inspect.errors import FrameSkip

THERMAL_SUFFIXES = ("_T", "_R")
RGB_SUFFIXES = ("_W", "_V")
ZOOM_SUFFIXES = ("_Z",)


def _reason(exc: FrameSkip) -> str:
    return exc.message + (f" ({exc.hint})" if exc.hint else "")


def _shot(name: str) -> str:
    """File stem without the camera suffix: DJI_20230724103000_0001_T -> DJI_20230724103000_0001."""
    stem = Path(name).stem
    up = stem.upper()
    for s in THERMAL_SUFFIXES + RGB_SUFFIXES + ZOOM_SUFFIXES:
        if up.endswith(s):
            return stem[: -len(s)]
    return stem


def is_dji_layout(flight) -> bool:
    from levee_inspect.io.dji_xmp import has_dji_pose

    if flight.pos_path is not None and Path(flight.pos_path).is_file():
        return False
    if flight.triggers_path is not None and Path(flight.triggers_path).is_file():
        return False
    jpgs = [p for p in flight.thermal_files if p.suffix.lower() in (".jpg", ".jpeg")]
    return any(has_dji_pose(p) for p in jpgs)


def build_dji_frame_table(flight, max_pair_dt_s: float = 1.0, check_files: bool = True,
                          takeoff_h_m: float | None = None) -> tuple[list[dict], list[dict], dict]:
    """Rows, skips and metadata of a DJI flight folder (see the module doc)."""
    from pyproj import CRS, Transformer

    from levee_inspect.io.dji_xmp import camera_pose_from_gimbal, read_dji_meta
    from levee_inspect.io.frames import _check_rgb, _row
    from levee_inspect.io.rgb import read_rgb_meta
    from levee_inspect.io.thermal import check_thermal

    skipped: list[dict] = []
    to_w = Transformer.from_crs(CRS.from_epsg(4326), flight.crs, always_xy=True)
    declared = getattr(flight, "thermal_format", "auto")

    def xyz_of(m) -> np.ndarray:
        e, n = to_w.transform(m.lon_deg, m.lat_deg)
        if takeoff_h_m is not None:
            if m.rel_alt_m is None:
                raise FrameSkip("ingest.dji_takeoff_h_m is set but the XMP has no RelativeAltitude", path=m.path)
            z = float(takeoff_h_m) + m.rel_alt_m
        else:
            z = m.abs_alt_m
        xyz = np.array([float(e), float(n), float(z)])
        if not np.isfinite(xyz).all():
            raise FrameSkip(f"position does not convert to {flight.crs.name}", path=m.path,
                            hint="check crs in flight.yaml (the UTM zone of the flight)")
        return xyz

    # thermal frames
    th: list[tuple[float, Path, str, object, np.ndarray]] = []
    for p in flight.thermal_files:
        try:
            kind = check_thermal(p) if check_files else None
            if kind == "jpeg_8bit" and declared != "auto":
                raise FrameSkip(f"not radiometric (8-bit JPEG without FLIR/DJI radiometric data) in a flight declared "
                                f"thermal_format: {declared} (set thermal_format: auto to accept grey levels)", path=p)
            if kind == "tiff":
                raise FrameSkip("a TIFF in a DJI flight folder carries no DJI XMP pose", path=p,
                                hint="a POS flight needs pos/trajectory.csv and events/triggers.csv")
            m = read_dji_meta(p)
            xyz = xyz_of(m)
        except FrameSkip as exc:
            skipped.append({"file": str(p), "camera": "thermal", "reason": _reason(exc)})
            continue
        th.append((m.t_s, p, kind, m, xyz))
    th.sort(key=lambda x: x[0])
    # RGB frames
    rgb: list[tuple[float, Path, object, np.ndarray]] = []
    for p in flight.rgb_files:
        if Path(p).stem.upper().endswith(ZOOM_SUFFIXES):
            skipped.append({"file": str(p), "camera": "rgb",
                            "reason": "tele / zoom frame (_Z): not an RGB partner (the wide frame _W is)"})
            continue
        try:
            ex = read_rgb_meta(p)
            if check_files:
                _check_rgb(p)
            m = read_dji_meta(p, exif=ex)
            xyz = xyz_of(m)
        except FrameSkip as exc:
            skipped.append({"file": str(p), "camera": "rgb", "reason": _reason(exc)})
            continue
        rgb.append((m.t_s, p, m, xyz))
    rgb_t = np.array([r[0] for r in rgb], dtype=np.float64)
    thermal_only = not flight.rgb_files

    # velocity from the thermal frames' positions (central differences in capture time)
    vel = np.zeros((len(th), 3))
    if len(th) >= 2:
        t = np.array([x[0] for x in th])
        xyz_all = np.array([x[4] for x in th])
        for i in range(len(th)):
            a, b = max(0, i - 1), min(len(th) - 1, i + 1)
            if t[b] - t[a] > 1e-6:
                vel[i] = (xyz_all[b] - xyz_all[a]) / (t[b] - t[a])

    rows: list[dict] = []
    used_rgb: set[str] = set()
    for i, (t_th, p, kind, m, xyz) in enumerate(th):
        tpose = camera_pose_from_gimbal(xyz, m.gimbal_roll_deg, m.gimbal_pitch_deg, m.gimbal_yaw_deg,
                                        flight.thermal_mount)
        fr = m.flight_roll_deg or 0.0
        fp = m.flight_pitch_deg or 0.0
        fy = (m.flight_yaw_deg if m.flight_yaw_deg is not None else m.gimbal_yaw_deg) % 360.0
        if thermal_only:
            row = _row(p, kind, t_th, None, t_th, tpose, tpose, fr, fp, fy, vel[i], xyz, None)
        else:
            if len(rgb_t) == 0:
                skipped.append({"file": str(p), "camera": "thermal", "reason": "no usable RGB frame in the flight"})
                continue
            d = np.abs(rgb_t - t_th)
            near = np.nonzero(d <= d.min() + 1e-3)[0]
            same = [j for j in near if _shot(rgb[j][1].name) == _shot(p.name)]
            j = int(same[0] if same else near[0])
            dt_pair = float(t_th - rgb_t[j])
            if abs(dt_pair) > max_pair_dt_s:
                skipped.append({"file": str(p), "camera": "thermal",
                                "reason": f"no RGB partner within {max_pair_dt_s:g} s (nearest {dt_pair:+.3f} s)"})
                continue
            t_rgb, rgb_path, rm, rxyz = rgb[j]
            rpose = camera_pose_from_gimbal(rxyz, rm.gimbal_roll_deg, rm.gimbal_pitch_deg, rm.gimbal_yaw_deg,
                                            flight.rgb_mount)
            used_rgb.add(rgb_path.name)
            row = _row(p, kind, t_th, rgb_path, t_rgb, tpose, rpose, fr, fp, fy, vel[i], xyz, None)
        row.update({"pose_source": "dji_xmp", "time_source": m.time_source, "position_source": m.position_source,
                    "gimbal_rpy_deg": [m.gimbal_roll_deg, m.gimbal_pitch_deg, m.gimbal_yaw_deg],
                    "rel_alt_m": m.rel_alt_m, "takeoff_h_m": m.takeoff_h_m})
        rows.append(row)
    for _t, p, _m, _x in rgb:
        if p.name not in used_rgb:
            skipped.append({"file": str(p), "camera": "rgb", "reason": "not the nearest RGB partner of any thermal frame"})

    used = [x for x in th if x[1].stem in {r["stem"] for r in rows}]
    takeoffs = [x[3].takeoff_h_m for x in used if x[3].takeoff_h_m is not None]
    z = np.array([x[4][2] for x in used]) if used else np.zeros(0)
    if takeoff_h_m is not None:
        ground, ground_src = float(takeoff_h_m), "ingest.dji_takeoff_h_m"
    elif takeoffs:
        ground, ground_src = float(np.median(takeoffs)), "median of AbsoluteAltitude - RelativeAltitude"
    else:
        ground, ground_src = (float(z.min()) if len(z) else None), "lowest frame height (no RelativeAltitude)"
    times: dict[str, int] = {}
    for x in used:
        times[x[3].time_source] = times.get(x[3].time_source, 0) + 1
    models = sorted({str(x[3].model) for x in used if x[3].model})
    meta = {
        "layout": "dji_xmp",
        "pose_source": "DJI XMP gimbal angles (drone-dji:Gimbal*Degree) + position, per photo",
        "z_source": ("ingest.dji_takeoff_h_m + RelativeAltitude" if takeoff_h_m is not None else "AbsoluteAltitude"),
        "time_sources": times,
        "position_sources": sorted({x[3].position_source for x in used}),
        "camera_models": models,
        "takeoff_h_m": ground,
        "takeoff_h_source": ground_src,
        "z_min_m": float(z.min()) if len(z) else None,
        "z_median_m": float(np.median(z)) if len(z) else None,
        "trajectory_xy": [x[4][:2].tolist() for x in used],
        # DJI RtkFlag: 0 none, 16 single point, 34 float, 50 fixed (absent: no RTK module, e.g. the M3T)
        "rtk_flags": {str(k): sum(1 for x in used if x[3].rtk_flag == k)
                      for k in sorted({x[3].rtk_flag for x in used if x[3].rtk_flag is not None})},
    }
    rows.sort(key=lambda r: r["t_tir_s"])
    return rows, skipped, meta
