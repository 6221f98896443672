"""report.html: one offline, self-contained page per run (no network, no external CSS/JS/fonts).

Public API:
    write_report(areas, path, overview: dict) -> Path        atomic write of the HTML page
    render_overview_png(areas, overview: dict) -> bytes      the overview plot alone (PNG)
    URGENCY_COLOURS_BGR

The page holds: a run summary (frames funnel, stages, skipped files with reasons), an overview plot
(the flight path and the ranked areas drawn with OpenCV over the thermal mosaic, the LiDAR
intensity or the DSM raster), the
ranked table and each area's chips (thermal / RGB / LiDAR intensity). Images are inline base64 data
URIs; a Content-Security-Policy meta tag forbids every fetch except data: images, so even a stray URL
in a file name cannot make the page reach out. Every string from files is HTML-escaped.

overview keys (all optional):
    title (str), flight (str), crs (EPSG string of the world coordinates), created_utc (str),
    raster: (H, W) float array, LiDAR intensity (8-bit scale) or DSM (m); NaN = no data; or a
        levee_inspect.geometry.rasters.Raster (its x0 / y0 / cell_m replace raster_geotransform)
    raster_kind: "intensity" | "dsm" | "thermal" (the ortho stage's mosaic, inferno palette with a colour bar)
    raster_units: "degC" | "relative" (thermal only: relative values are never labelled deg C)
    raster_range: (lo, hi) palette range (thermal only; default its 2nd / 98th percentiles)
    raster_geotransform: (x0, dx, 0, y0, 0, dy) GDAL order, metres: x = x0 + col*dx, y = y0 + row*dy
        (corner of the top-left cell; dy < 0 for a north-up raster)
    flight_path_xy: (N, 2) world metres in crs; or flight_path_lonlat: (N, 2|3) lon, lat(, h)
    funnel: {"frames", "frames_with_detections", "detections", "areas"}
    skipped: [{"file": str, "reason": str, "stage": str (optional)}, ...]
    stages: [{"name": str, "cache": "hit"|"miss", "seconds": float}, ...]
    config_hash (str), notes ([str])
"""

from __future__ import annotations

import base64
import html
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from levee_inspect.io.atomic import atomic_write_text
from levee_inspect.io.hazards import CHIP_KINDS, HazardArea, _sorted_areas, chip_png_bytes

URGENCY_COLOURS_BGR = {"high": (0, 0, 255), "medium": (0, 140, 255), "low": (0, 230, 255)}
_URGENCY_CSS = {"high": "#ff0000", "medium": "#ff8c00", "low": "#ffe600"}
_MAX_SIDE_PX = 1400
_MIN_SIDE_PX = 320


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if math.isfinite(v) else "n/a"
    return str(v)


def _data_uri(data: bytes) -> str:
    mime = "image/jpeg" if data.startswith(b"\xff\xd8\xff") else "image/png"
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


# ---------------------------------------------------------------------------------- geometry


class _World:
    """lon/lat -> world metres: pyproj to `crs` when known, else a local equirectangular plane."""

    def __init__(self, crs: str | None, lon0: float, lat0: float):
        self._tr = None
        if crs:
            from pyproj import Transformer

            self._tr = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        self._lon0, self._lat0 = lon0, lat0

    def xy(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        lon = np.asarray(lon, float)
        lat = np.asarray(lat, float)
        if self._tr is not None:
            x, y = self._tr.transform(lon, lat)
            return np.asarray(x, float), np.asarray(y, float)
        k = math.cos(math.radians(self._lat0))
        return (lon - self._lon0) * 111320.0 * k, (lat - self._lat0) * 110540.0


def _area_xy(a: HazardArea, world: _World, crs: str | None) -> tuple[float, float]:
    if math.isfinite(a.x_w) and math.isfinite(a.y_w) and (not crs or not a.crs or a.crs == crs) and world._tr:
        return a.x_w, a.y_w
    x, y = world.xy([a.lon_deg], [a.lat_deg])
    return float(x[0]), float(y[0])


def _scale_bar_m(width_m: float) -> float:
    target = width_m / 5.0
    for s in (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000):
        if s >= target:
            return float(s)
    return 10000.0


def _put_label(img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.5) -> None:
    import cv2

    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def render_overview_png(areas, overview: dict) -> bytes:
    """(H, W, 3) BGR overview as PNG bytes: raster backdrop, flight path (cyan), areas by urgency with ranks."""
    import cv2

    areas = _sorted_areas(areas)
    crs = overview.get("crs") or next((a.crs for a in areas if a.crs), None)
    lons = [a.lon_deg for a in areas]
    lats = [a.lat_deg for a in areas]
    fp_ll = overview.get("flight_path_lonlat")
    if fp_ll is not None and len(fp_ll):
        fp_ll = np.asarray(fp_ll, float)
        lons += list(fp_ll[:, 0])
        lats += list(fp_ll[:, 1])
    lon0 = float(np.mean(lons)) if lons else 0.0
    lat0 = float(np.mean(lats)) if lats else 0.0
    world = _World(crs, lon0, lat0)

    pts_xy = [_area_xy(a, world, crs) for a in areas]
    path_xy = None
    if overview.get("flight_path_xy") is not None and len(overview["flight_path_xy"]):
        path_xy = np.asarray(overview["flight_path_xy"], float)[:, :2]
    elif fp_ll is not None and len(fp_ll):
        x, y = world.xy(fp_ll[:, 0], fp_ll[:, 1])
        path_xy = np.stack([x, y], axis=1)
    outlines = []
    for a in areas:
        if len(a.outline_lonlat) >= 4:
            ring = np.asarray(a.outline_lonlat, float)
            x, y = world.xy(ring[:, 0], ring[:, 1])
            outlines.append(np.stack([x, y], axis=1))
        else:
            outlines.append(None)

    raster = overview.get("raster")
    gt = overview.get("raster_geotransform")
    if raster is not None and hasattr(raster, "values") and hasattr(raster, "cell_m"):
        # a levee_inspect.geometry.rasters.Raster (x0, y0 = corner of the top-left cell, north-up)
        gt = (raster.x0, raster.cell_m, 0.0, raster.y0, 0.0, -raster.cell_m)
        raster = raster.values
    xs: list[float] = [p[0] for p in pts_xy]
    ys: list[float] = [p[1] for p in pts_xy]
    if path_xy is not None:
        xs += list(path_xy[:, 0])
        ys += list(path_xy[:, 1])
    if raster is not None and gt is not None:
        raster = np.asarray(raster, float)
        h, w = raster.shape
        x0, dx, _, y0, _, dy = (float(v) for v in gt)
        xs += [x0, x0 + w * dx]
        ys += [y0, y0 + h * dy]
    if not xs:
        xs, ys = [0.0, 10.0], [0.0, 10.0]
    margin = 0.03 * max(max(xs) - min(xs), max(ys) - min(ys), 10.0)
    vx0, vx1 = min(xs) - margin, max(xs) + margin
    vy0, vy1 = min(ys) - margin, max(ys) + margin
    px_m = max(vx1 - vx0, vy1 - vy0) / _MAX_SIDE_PX
    W = max(int(math.ceil((vx1 - vx0) / px_m)), _MIN_SIDE_PX)
    H = max(int(math.ceil((vy1 - vy0) / px_m)), _MIN_SIDE_PX)
    canvas = np.full((H, W, 3), 235, np.uint8)
    colour_bar = None

    if raster is not None and gt is not None:
        finite = np.isfinite(raster)
        if finite.any():
            kind = overview.get("raster_kind", "intensity")
            lo, hi = np.percentile(raster[finite], [1.0, 99.0] if kind == "intensity" else [2.0, 98.0])
            if kind == "intensity":
                lo = 0.0  # keep 0 = no return = black: voids are the evidence
            if kind == "thermal" and overview.get("raster_range"):
                lo, hi = (float(v) for v in overview["raster_range"])
            g = np.clip((np.nan_to_num(raster, nan=lo) - lo) / max(hi - lo, 1e-6) * 255.0, 0, 255).astype(np.uint8)
            if kind == "intensity":
                img = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
            else:
                img = cv2.applyColorMap(g, cv2.COLORMAP_INFERNO if kind == "thermal" else cv2.COLORMAP_VIRIDIS)
            if kind == "thermal":
                colour_bar = (float(lo), float(hi), "\u00b0C" if overview.get("raster_units", "degC") == "degC" else "rel.")
            img[~finite] = (235, 235, 235) if kind == "thermal" else (160, 120, 120)  # not seen: background
            # Shrink first with area averaging so the warp below does not alias fine raster cells.
            k = max(1, int(px_m / max(abs(dx), abs(dy))))
            if k > 1:
                img = cv2.resize(img, (max(1, w // k), max(1, h // k)), interpolation=cv2.INTER_AREA)
                dxk, dyk = dx * w / img.shape[1], dy * h / img.shape[0]
            else:
                dxk, dyk = dx, dy
            # raster cell centre (c, r) -> canvas pixel centre; the half cells make corners line up.
            M = np.array([
                [dxk / px_m, 0.0, (x0 + 0.5 * dxk - vx0) / px_m - 0.5],
                [0.0, -dyk / px_m, (vy1 - (y0 + 0.5 * dyk)) / px_m - 0.5],
            ])
            cv2.warpAffine(img, M, (W, H), dst=canvas, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)

    def to_px(x, y) -> np.ndarray:
        return np.stack([(np.asarray(x) - vx0) / px_m, (vy1 - np.asarray(y)) / px_m], axis=-1)

    if path_xy is not None and len(path_xy) >= 2:
        p = np.round(to_px(path_xy[:, 0], path_xy[:, 1])).astype(np.int32)
        cv2.polylines(canvas, [p], False, (0, 0, 0), 4, cv2.LINE_AA)  # dark under-stroke: visible on any backdrop
        cv2.polylines(canvas, [p], False, (255, 255, 0), 2, cv2.LINE_AA)
        cv2.circle(canvas, tuple(int(v) for v in p[0]), 6, (255, 255, 0), -1, cv2.LINE_AA)
    for a, (x, y), ring in zip(areas, pts_xy, outlines, strict=True):
        col = URGENCY_COLOURS_BGR[a.urgency]
        if ring is not None:
            poly = np.round(to_px(ring[:, 0], ring[:, 1])).astype(np.int32)
            cv2.polylines(canvas, [poly], True, (0, 0, 0), 4, cv2.LINE_AA)
            cv2.polylines(canvas, [poly], True, col, 2, cv2.LINE_AA)
        c = tuple(int(v) for v in np.round(to_px(x, y)))
        cv2.circle(canvas, c, 7, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(canvas, c, 5, col, -1, cv2.LINE_AA)
        _put_label(canvas, f"P{a.rank}" if _is_plume(a) else str(a.rank), (c[0] + 8, c[1] - 6), 0.6)

    # Scale bar and north arrow: the plot is north-up in the projected CRS.
    bar_m = _scale_bar_m(W * px_m)
    bar_px = int(round(bar_m / px_m))
    cv2.rectangle(canvas, (15, H - 25), (15 + bar_px, H - 17), (0, 0, 0), -1)
    cv2.rectangle(canvas, (17, H - 23), (13 + bar_px, H - 19), (255, 255, 255), -1)
    _put_label(canvas, f"{bar_m:g} m", (15, H - 33), 0.6)
    if colour_bar is not None:
        # inferno bar, bottom right, with the range it spans (cv2's font has no degree sign: "C")
        lo, hi, unit = colour_bar
        bw, bh = 200, 12
        x1, y1 = W - 20, H - 22
        ramp = cv2.applyColorMap(np.tile(np.linspace(0, 255, bw).astype(np.uint8), (bh, 1)), cv2.COLORMAP_INFERNO)
        canvas[y1 - bh:y1, x1 - bw:x1] = ramp
        cv2.rectangle(canvas, (x1 - bw - 1, y1 - bh - 1), (x1, y1), (0, 0, 0), 1)
        u = "C" if unit != "rel." else " (relative)"
        _put_label(canvas, f"{lo:.1f}", (x1 - bw, y1 - bh - 6), 0.5)
        _put_label(canvas, f"{hi:.1f}{u}", (x1 - 70 if unit != "rel." else x1 - 140, y1 - bh - 6), 0.5)
    cv2.arrowedLine(canvas, (W - 25, 60), (W - 25, 20), (0, 0, 0), 3, cv2.LINE_AA, tipLength=0.35)
    _put_label(canvas, "N", (W - 33, 82), 0.7)
    ok, buf = cv2.imencode(".png", canvas)
    if not ok:
        raise RuntimeError("cv2.imencode failed on the overview")
    return buf.tobytes()


# ---------------------------------------------------------------------------------- HTML

_CSS = """
body{font-family:sans-serif;margin:1.2em;color:#222;background:#fff}
h1{font-size:1.4em}h2{font-size:1.15em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;font-size:.9em}td,th{border:1px solid #bbb;padding:.2em .5em;text-align:right}
th{background:#eee}td.t{text-align:left}img.ov{max-width:100%;border:1px solid #999}
.sw{display:inline-block;width:.9em;height:.9em;border:1px solid #333;vertical-align:middle;margin-right:.3em}
.area{border:1px solid #ccc;padding:.5em;margin:.8em 0;page-break-inside:avoid}
.chips figure{display:inline-block;margin:.3em .6em .3em 0;text-align:center}
.chips img{height:180px;image-rendering:pixelated;border:1px solid #999}
.muted{color:#666}
"""
_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


def _table(header: list[str], rows: list[list[str]], left: set[int] = frozenset()) -> str:
    h = "".join(f"<th>{_e(c)}</th>" for c in header)
    body = []
    for r in rows:
        cells = "".join(f'<td class="t">{c}</td>' if i in left else f"<td>{c}</td>" for i, c in enumerate(r))
        body.append(f"<tr>{cells}</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


def _funnel_html(funnel: dict | None) -> str:
    if not funnel:
        return '<p class="muted">No funnel recorded.</p>'
    steps = [("frames", "thermal frames"), ("frames_with_detections", "frames with detections"),
             ("detections", "detections (regions)"), ("areas", "areas after merging")]
    rows = [[_e(label), _e(funnel.get(key, "n/a"))] for key, label in steps]
    return _table(["step", "count"], rows, left={0})


def _stages_html(stages: list[dict] | None) -> str:
    if not stages:
        return ""
    rows = [[_e(s.get("name", "?")), _e(s.get("cache", "")), _e(_fmt(s.get("seconds"), 2))] for s in stages]
    return "<h3>Stages</h3>" + _table(["stage", "cache", "seconds"], rows, left={0, 1})


def _skipped_html(skipped: list[dict] | None) -> str:
    skipped = skipped or []
    if not skipped:
        return "<p>Skipped files: none.</p>"
    rows = [[_e(s.get("stage", "")), _e(s.get("file", "")), _e(s.get("reason", ""))] for s in skipped]
    return f"<h3>Skipped files ({len(skipped)})</h3>" + _table(["stage", "file", "reason"], rows, left={0, 1, 2})


def _ranked_table(areas: list[HazardArea]) -> str:
    # non-radiometric frames: contrasts in the frames' own grey levels / counts, never deg C
    unit = "(relative)" if any(a.extra.get("units") for a in areas) else "\u00b0C"
    header = ["rank", "urgency", "Avg", "void %", "area m\u00b2", f"\u0394T {unit}", f"mean T {unit}", "views",
              "score", "lat", "lon", "area id", "best frame", "class hint"]
    rows = []
    for a in areas:
        void = _fmt(100.0 * a.void_fraction, 0) if math.isfinite(a.void_fraction) else "n/a"
        rows.append([
            f'<a href="#area-{a.rank}">{a.rank}</a>',
            f'<span class="sw" style="background:{_URGENCY_CSS[a.urgency]}"></span>{_e(a.urgency)}',
            _e(_fmt(a.avg_intensity, 1)), _e(void), _e(_fmt(a.area_m2, 2)), _e(_fmt(a.delta_t_c, 2)),
            _e(_fmt(a.mean_temp_c, 2)), _e(a.n_views), _e(_fmt(a.score, 3)),
            f"{a.lat_deg:.7f}", f"{a.lon_deg:.7f}", _e(a.area_id), _e(a.best_frame), _e(a.class_hint or ""),
        ])
    return _table(header, rows, left={1, 11, 12, 13})


def _is_plume(a: HazardArea) -> bool:
    return a.extra.get("kind") == "water_plume"


def _plume_table(plumes: list[HazardArea]) -> str:
    """The flight-level water plumes (their own ranking P1, P2, ...) and their evidence."""
    rows = []
    for a in plumes:
        x = a.extra
        rows.append([
            f'<a href="#plume-{a.rank}">P{a.rank}</a>',
            f'<span class="sw" style="background:{_URGENCY_CSS[a.urgency]}"></span>{_e(a.urgency)}',
            _e(x.get("sign", "")), _e(_fmt(a.area_m2, 1)), _e(_fmt(a.delta_t_c, 2)), _e(x.get("contrast_units", "")),
            _e(_fmt(x.get("excess_sigma"), 1)), _e(_fmt(x.get("bank_m"), 2)), _e(a.n_views),
            _e(x.get("water_source", "")), f"{a.lat_deg:.7f}", f"{a.lon_deg:.7f}", _e(a.best_frame)])
    return _table(["plume", "urgency", "sign", "area m\u00b2", "contrast", "units", "x spread", "to bank m",
                   "frames", "water mask", "lat", "lon", "best frame"], rows, left={1, 2, 5, 9, 12})


def _area_card(a: HazardArea, base_dir: Path | None) -> str:
    chips = []
    for kind in CHIP_KINDS:
        v = a.chips.get(kind)
        if v is None:
            continue
        try:
            data = chip_png_bytes(v, base_dir=base_dir)
        except (OSError, ValueError) as exc:
            chips.append(f'<figure><figcaption>{_e(kind)}: unavailable ({_e(exc)})</figcaption></figure>')
            continue
        chips.append(f'<figure><img src="{_data_uri(data)}" alt="{_e(kind)} chip"/>'
                     f"<figcaption>{_e(kind)}</figcaption></figure>")
    frames = ", ".join(_e(f) for f in a.frames) or "n/a"
    xyz = f"{_fmt(a.x_w, 2)}, {_fmt(a.y_w, 2)}, {_fmt(a.z_w, 2)} ({_e(a.crs or 'world')})"
    if _is_plume(a):
        head = (f'<div class="area" id="plume-{a.rank}"><h3><span class="sw" style="background:'
                f'{_URGENCY_CSS[a.urgency]}"></span>Water plume P{a.rank} &#8212; {_e(a.urgency)}</h3>'
                f"<p>{_e(a.extra.get('evidence', ''))}</p>")
    else:
        head = (f'<div class="area" id="area-{a.rank}"><h3><span class="sw" style="background:'
                f'{_URGENCY_CSS[a.urgency]}"></span>#{a.rank} &#8212; {_e(a.urgency)} &#8212; Avg '
                f"{_e(_fmt(a.avg_intensity, 1))}</h3>")
    return (
        head +
        f"<p>Area id {_e(a.area_id)}; best frame {_e(a.best_frame)}; {a.n_views} view(s): {frames}<br/>"
        f"lat, lon {a.lat_deg:.7f}, {a.lon_deg:.7f}; x, y, z {xyz}</p>"
        f'<div class="chips">{"".join(chips) or "<span class=muted>no chips</span>"}</div></div>'
    )


def write_report(areas, path: str | os.PathLike, overview: dict | None = None,
                 chip_base_dir: str | os.PathLike | None = None) -> Path:
    """Write the self-contained report.html atomically (see the module docstring for overview keys).

    Chips given as relative paths resolve against chip_base_dir (default: the report's folder).
    """
    overview = dict(overview or {})
    p = Path(path)
    base = Path(chip_base_dir) if chip_base_dir is not None else p.resolve().parent
    every = _sorted_areas(areas)
    plumes = [a for a in every if _is_plume(a)]
    areas = [a for a in every if not _is_plume(a)]
    title = overview.get("title") or "levee_inspect hazard report"
    n_by = {u: sum(a.urgency == u for a in areas) for u in _URGENCY_CSS}
    meta = []
    for key, label in (("flight", "Flight"), ("crs", "CRS"), ("created_utc", "Created (UTC)"),
                       ("config_hash", "Config hash")):
        if overview.get(key):
            meta.append(f"{_e(label)}: {_e(overview[key])}")
    ov_png = render_overview_png(every, overview)
    kind = overview.get("raster_kind", "intensity") if overview.get("raster") is not None else None
    backdrop = {"intensity": "LiDAR intensity (black = no return)", "dsm": "DSM (viridis, low = dark)",
                None: "no raster"}.get(kind, _e(kind))
    if kind == "thermal":
        rng = overview.get("raster_range") or (float("nan"), float("nan"))
        if overview.get("raster_units", "degC") == "degC":
            backdrop = (f"thermal mosaic of the whole flight (nadir-most frame per cell; inferno, "
                        f"{_e(_fmt(float(rng[0]), 1))} to {_e(_fmt(float(rng[1]), 1))} &#176;C, dark = cold)")
        else:
            backdrop = (f"thermal mosaic of the whole flight (nadir-most frame per cell; inferno, "
                        f"{_e(_fmt(float(rng[0]), 1))} to {_e(_fmt(float(rng[1]), 1))}, <b>relative values</b>: "
                        "the frames are not radiometric, these are not temperatures)")
    legend = " ".join(
        f'<span class="sw" style="background:{c}"></span>{_e(u)} ({n_by[u]})' for u, c in _URGENCY_CSS.items()
    )
    notes = "".join(f"<li>{_e(n)}</li>" for n in overview.get("notes") or [])
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8"/>',
        f'<meta http-equiv="Content-Security-Policy" content="{_CSP}"/>',
        '<meta name="viewport" content="width=device-width, initial-scale=1"/>',
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_e(title)}</h1>",
        f"<p>{'<br/>'.join(meta)}</p>" if meta else "",
        f"<p><b>{len(areas)}</b> suspected areas, rank 1 = most urgent (the ranking rule is in run.json: config rank.rule). {legend}</p>",
        '<h2 id="summary">Run summary</h2>',
        _funnel_html(overview.get("funnel")),
        _stages_html(overview.get("stages")),
        _skipped_html(overview.get("skipped")),
        f"<ul>{notes}</ul>" if notes else "",
        '<h2 id="overview">Overview</h2>',
        f"<p>Backdrop: {backdrop}; cyan = flight path (dot = start); numbers = rank.</p>",
        f'<img class="ov" id="overview-img" src="{_data_uri(ov_png)}" alt="overview plot"/>',
        ('<h2 id="plumes">Water plumes (flight level, ranked P1, P2, ...)</h2>' + _plume_table(plumes)
         if plumes else ""),
        '<h2 id="ranked">Ranked areas</h2>',
        _ranked_table(areas) if areas else "<p>No areas.</p>",
        '<h2 id="chips">Areas and chips</h2>',
        "".join(_area_card(a, base) for a in plumes + areas),
        "</body></html>",
    ]
    return atomic_write_text(p, "\n".join(x for x in parts if x) + "\n")
