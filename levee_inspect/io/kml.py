"""KML / KMZ of the ranked hazard areas for field crews (Google Earth, Avenza, QGIS), via simplekml.

Public API:
    URGENCY_COLOURS_KML   {"high": "ff0000ff", "medium": "ff008cff", "low": "ff00ffff"}  (aabbggrr: red/orange/yellow)
    build_kml(areas, title, flight_path_lonlat=None, image_href=None, icon_href=None, overlay=None) -> str
    write_kmz(areas, path, title, flight_path_lonlat=None, overlay=None) -> Path
        doc.kml + files/<chip names> (thermal/RGB/LiDAR chips of each area) + files/icon.png
        (+ files/thermal_ortho.png with an overlay), written atomically
    write_kml(areas, path, title, flight_path_lonlat=None, chip_dir=None, overlay=None) -> Path
        plain KML; with chip_dir the chips (and the icon) are written there and referenced relatively;
        the overlay PNG is written beside the KML

overlay (optional): the thermal mosaic as a GroundOverlay drawn under the placemarks: {"png": bytes
(north-up in WGS84 lon/lat), "north", "south", "east", "west" (deg), "lo", "hi" (palette range),
"units" ("degC" | "relative")} (levee_inspect.io.artifacts.ortho.overlay_png).

One Placemark per area, in rank order, named "#<rank> Avg <avg>", holding a MultiGeometry (the point and
the outline polygon, clamped to ground) styled by urgency; its description is HTML (figures, frames,
chips) inside CDATA; the same figures are in ExtendedData for GIS tools. The flight path is a LineString.
flight_path_lonlat: (N, 2) or (N, 3) [lon_deg, lat_deg(, h_m)]; only lon/lat are used.

Escaping: every string that comes from files (area ids, frame stems, class hints, the title) is XML-escaped
in names and ExtendedData and HTML-escaped inside the CDATA description, so names such as
'frame<&>"ß_é' come out intact; characters XML 1.0 cannot carry at all (control characters) become U+FFFD.
"""

from __future__ import annotations

import html
import math
import os
import re
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path
from xml.sax.saxutils import escape as _xml_escape

from levee_inspect.io.atomic import atomic_write_bytes, atomic_write_text, atomic_writer
from levee_inspect.io.hazards import (
    CHIP_KINDS,
    HazardArea,
    _sorted_areas,
    chip_files,
)

URGENCY_COLOURS_KML = {"high": "ff0000ff", "medium": "ff008cff", "low": "ff00ffff"}
_POLY_FILL_ALPHA = "59"  # ~35 % opaque so the ground stays visible under the outline
_ICON_NAME = "icon.png"
OVERLAY_NAME = "thermal_ortho.png"
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)

_XML_BAD = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _clean(s: object) -> str:
    """str() with the characters XML 1.0 forbids (even escaped) replaced by U+FFFD."""
    return _XML_BAD.sub("\ufffd", str(s))


def _h(s: object) -> str:
    """HTML-escape text from files for the CDATA description."""
    return html.escape(_clean(s), quote=True)


def _x(s: object) -> str:
    """XML-escape text for elements simplekml does not escape itself (ExtendedData values)."""
    return _xml_escape(_clean(s), {'"': "&quot;", "'": "&apos;"})


def _fmt(v: float, nd: int) -> str:
    return f"{v:.{nd}f}" if math.isfinite(v) else "n/a"


def _placemark_name(a: HazardArea) -> str:
    if a.extra.get("kind") == "water_plume":  # flight-level plume: its own ranking, P1, P2, ...
        return f"Water plume P{a.rank} {_fmt(a.area_m2, 0)} m\u00b2"
    return f"#{a.rank} Avg {_fmt(a.avg_intensity, 1)}"


def _icon_png() -> bytes:
    """A 32x32 white disc with a dark rim; KML IconStyle colour tints it per urgency."""
    import cv2
    import numpy as np

    img = np.zeros((32, 32, 4), np.uint8)
    cv2.circle(img, (16, 16), 13, (40, 40, 40, 255), -1, lineType=cv2.LINE_AA)
    cv2.circle(img, (16, 16), 10, (255, 255, 255, 255), -1, lineType=cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def _description(a: HazardArea, images: dict[str, str]) -> str:
    # non-radiometric frames: contrasts in the frames' own grey levels / counts, never deg C
    rel = bool(a.extra.get("units"))
    deg = " (relative)" if rel else " \u00b0C"
    rows = [
        ("Rank", str(a.rank)),
        ("Urgency", a.urgency),
        ("Avg LiDAR intensity (8-bit, voids = 0)", _fmt(a.avg_intensity, 1)),
        ("Void fraction", _fmt(100.0 * a.void_fraction, 0) + " %" if math.isfinite(a.void_fraction) else "n/a"),
        ("Area", _fmt(a.area_m2, 2) + " m\u00b2"),
        ("\u0394T to surroundings", _fmt(a.delta_t_c, 2) + deg),
        ("Mean value" if rel else "Mean temperature", _fmt(a.mean_temp_c, 2) + deg),
        ("Views", str(a.n_views)),
        ("Score", _fmt(a.score, 3)),
        ("Lon, lat", f"{a.lon_deg:.7f}, {a.lat_deg:.7f}"),
        (f"x, y, z ({a.crs or 'world'})", f"{_fmt(a.x_w, 2)}, {_fmt(a.y_w, 2)}, {_fmt(a.z_w, 2)}"),
        ("Area id", a.area_id),
        ("Best frame", a.best_frame),
        ("Frames", ", ".join(a.frames)),
    ]
    if a.class_hint:
        rows.append(("Class hint", a.class_hint))
    if a.extra.get("evidence"):
        rows.insert(0, ("Kind", str(a.extra.get("kind", ""))))
        rows.insert(3, ("Evidence", str(a.extra["evidence"])))
    if a.extra.get("missing_evidence"):
        rows.insert(2, ("Missing evidence", str(a.extra["missing_evidence"])))
    tag = f"Water plume P{a.rank}" if a.extra.get("kind") == "water_plume" else f"#{a.rank}"
    parts = [f"<h3>{_h(tag)} &#8212; {_h(a.urgency)}</h3>", '<table border="1" cellpadding="2">']
    parts += [f"<tr><td>{_h(k)}</td><td>{_h(v)}</td></tr>" for k, v in rows]
    parts.append("</table>")
    for kind in CHIP_KINDS:
        if kind in images:
            parts.append(f'<p>{_h(kind)}<br/><img src="{_h(images[kind])}" width="200"/></p>')
    return "<![CDATA[" + "".join(parts) + "]]>"


def build_kml(
    areas: Iterable[HazardArea | dict],
    title: str,
    flight_path_lonlat=None,
    image_href: Callable[[HazardArea], dict[str, str]] | None = None,
    icon_href: str | None = None,
    overlay: dict | None = None,
    overlay_href: str | None = None,
) -> str:
    """The KML document as text (UTF-8 XML). image_href(area) -> {kind: href} for the chips to show;
    overlay + overlay_href: the thermal mosaic as a GroundOverlay under the placemarks."""
    import simplekml

    kml = simplekml.Kml()
    doc = kml.document
    doc.name = _clean(title)
    if overlay is not None and overlay_href:
        _ground_overlay(doc, overlay, overlay_href)
    doc.description = (
        "<![CDATA[<p>Suspected seepage / piping / backflow areas, rank 1 = most urgent.<br/>"
        "Colour: red = high, orange = medium, yellow = low urgency; cyan line = flight path.<br/>"
        "Avg = mean 8-bit LiDAR intensity inside the area (no return counted as 0): low Avg = wet.</p>]]>"
    )
    styles = {}
    for urg, colour in URGENCY_COLOURS_KML.items():
        st = simplekml.Style()
        st.iconstyle.color = colour
        st.iconstyle.scale = 1.1
        if icon_href:
            st.iconstyle.icon.href = icon_href
        st.labelstyle.scale = 0.9
        st.linestyle.color = colour
        st.linestyle.width = 3
        st.polystyle.color = _POLY_FILL_ALPHA + colour[2:]
        styles[urg] = st

    # Placemarks sit directly in the Document so simplekml emits the shared styles there (KML wants
    # shared styles in a Document; some viewers ignore them inside a Folder).
    for a in _sorted_areas(areas):
        mg = doc.newmultigeometry(name=_clean(_placemark_name(a)))
        pt = mg.newpoint(coords=[(a.lon_deg, a.lat_deg)])
        pt.altitudemode = simplekml.AltitudeMode.clamptoground
        if len(a.outline_lonlat) >= 4:
            pol = mg.newpolygon(outerboundaryis=[(p[0], p[1]) for p in a.outline_lonlat])
            pol.altitudemode = simplekml.AltitudeMode.clamptoground
            pol.tessellate = 1
        mg.style = styles[a.urgency]
        mg.description = _description(a, image_href(a) if image_href else {})
        ed = mg.extendeddata
        for key, val in (
            ("rank", a.rank), ("area_id", a.area_id), ("urgency", a.urgency), ("score", a.score),
            ("avg_intensity", a.avg_intensity), ("void_fraction", a.void_fraction), ("area_m2", a.area_m2),
            ("delta_t_c", a.delta_t_c), ("mean_temp_c", a.mean_temp_c), ("n_views", a.n_views),
            ("best_frame", a.best_frame), ("frames", ";".join(a.frames)), ("class_hint", a.class_hint or ""),
            *((("kind", a.extra["kind"]),) if a.extra.get("kind") else ()),
        ):
            if isinstance(val, float):
                val = repr(val) if math.isfinite(val) else ""
            ed.newdata(name=key, value=_x(val))

    if flight_path_lonlat is not None and len(flight_path_lonlat) >= 2:
        pf = doc.newfolder(name="Flight path")
        ls = pf.newlinestring(name="Flight path", coords=[(float(p[0]), float(p[1])) for p in flight_path_lonlat])
        ls.altitudemode = simplekml.AltitudeMode.clamptoground
        ls.tessellate = 1
        ls.style.linestyle.color = "ffffff00"  # cyan: distinct from the red/orange/yellow areas
        ls.style.linestyle.width = 2
    return kml.kml(format=True)


def _overlay_description(overlay: dict) -> str:
    units = overlay.get("units", "degC")
    lo, hi = float(overlay.get("lo", float("nan"))), float(overlay.get("hi", float("nan")))
    if units == "degC":
        rng = f"{_fmt(lo, 1)} \u00b0C (black) to {_fmt(hi, 1)} \u00b0C (yellow-white)"
    else:
        rng = (f"{_fmt(lo, 1)} (black) to {_fmt(hi, 1)} (yellow-white), relative values: the frames are "
               "not radiometric, these are not temperatures")
    return (f"<![CDATA[<p>Thermal mosaic of the flight (nadir-most frame per cell), inferno palette: "
            f"{_h(rng)}; transparent = not seen.</p>]]>")


def _ground_overlay(doc, overlay: dict, href: str) -> None:
    go = doc.newgroundoverlay(name="Thermal mosaic")
    go.icon.href = href
    go.latlonbox.north = float(overlay["north"])
    go.latlonbox.south = float(overlay["south"])
    go.latlonbox.east = float(overlay["east"])
    go.latlonbox.west = float(overlay["west"])
    go.latlonbox.rotation = 0
    go.draworder = 0  # under everything else; placemarks are drawn above overlays anyway
    go.description = _overlay_description(overlay)


def write_kmz(areas, path: str | os.PathLike, title: str, flight_path_lonlat=None, overlay: dict | None = None) -> Path:
    """Write a KMZ (zip: doc.kml first, then files/...) atomically; chips embedded under files/,
    the thermal overlay (if any) as files/thermal_ortho.png."""
    sorted_areas = _sorted_areas(areas)
    chips = chip_files(sorted_areas)
    by_id = {id(a): c for a, c in zip(sorted_areas, chips, strict=True)}

    def href(a: HazardArea) -> dict[str, str]:
        return {k: f"files/{name}" for k, (name, _d) in by_id[id(a)].items()}

    text = build_kml(sorted_areas, title, flight_path_lonlat, image_href=href, icon_href=f"files/{_ICON_NAME}",
                     overlay=overlay, overlay_href=f"files/{OVERLAY_NAME}")
    p = Path(path)
    with atomic_writer(p, "wb") as f:
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED) as z:
            # Fixed timestamps: the same areas give a byte-identical archive.
            z.writestr(zipfile.ZipInfo("doc.kml", date_time=_ZIP_TIME), text.encode("utf-8"),
                       compress_type=zipfile.ZIP_DEFLATED)
            z.writestr(zipfile.ZipInfo(f"files/{_ICON_NAME}", date_time=_ZIP_TIME), _icon_png())
            if overlay is not None:
                z.writestr(zipfile.ZipInfo(f"files/{OVERLAY_NAME}", date_time=_ZIP_TIME), overlay["png"],
                           compress_type=zipfile.ZIP_STORED)
            for c in chips:
                for name, data in c.values():
                    # PNG/JPEG are already compressed: store them.
                    z.writestr(zipfile.ZipInfo(f"files/{name}", date_time=_ZIP_TIME), data,
                               compress_type=zipfile.ZIP_STORED)
    return p


def write_kml(areas, path: str | os.PathLike, title: str, flight_path_lonlat=None,
              chip_dir: str | os.PathLike | None = None, overlay: dict | None = None) -> Path:
    """Write a plain KML atomically. With chip_dir, chips + icon are written there and linked relatively;
    the overlay PNG (if any) is written beside the KML as thermal_ortho.png."""
    p = Path(path)
    if overlay is not None:
        atomic_write_bytes(p.parent / OVERLAY_NAME, overlay["png"])
    sorted_areas = _sorted_areas(areas)
    href = None
    icon = None
    if chip_dir is not None:
        cdir = Path(chip_dir)
        cdir.mkdir(parents=True, exist_ok=True)
        rel = Path(os.path.relpath(cdir.resolve(), p.resolve().parent)).as_posix()
        chips = chip_files(sorted_areas)
        by_id = {}
        for a, c in zip(sorted_areas, chips, strict=True):
            for name, data in c.values():
                # write_outputs has usually written this very file already: skip identical rewrites (fsyncs)
                target = cdir / name
                if not (target.is_file() and target.read_bytes() == data):
                    atomic_write_bytes(target, data)
            by_id[id(a)] = {k: f"{rel}/{name}" for k, (name, _d) in c.items()}
        atomic_write_bytes(cdir / _ICON_NAME, _icon_png())
        icon = f"{rel}/{_ICON_NAME}"

        def href(a: HazardArea) -> dict[str, str]:
            return by_id[id(a)]

    text = build_kml(sorted_areas, title, flight_path_lonlat, image_href=href, icon_href=icon,
                     overlay=overlay, overlay_href=OVERLAY_NAME)
    return atomic_write_text(p, text)

