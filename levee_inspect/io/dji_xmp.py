"""DJI XMP / EXIF camera poses: the drone-dji tags that DJI drones (M3T, M30T, H20T, XT2, XT S...)
write into every photo, read into the pipeline's CameraPose.

Public API
----------
read_xmp_packet(path) -> str | None
    The XMP packet (the XML text) of a JPEG: the APP1 segment "http://ns.adobe.com/xap/1.0/",
    read by walking the markers up to the image data (pixels are never decoded).
parse_dji_tags(xmp) -> dict[str, str]
    {local name: value} of every tag in a DJI namespace (any prefix bound to a dji.com URI, and the
    prefixes drone-dji / DJI themselves), written as attributes or as simple elements, plus
    tiff:Make / tiff:Model. Tolerant on purpose: the XT S writes its xmlns:DJI twice (not
    well-formed XML), so this is a regex scan, not an XML parser.
read_dji_meta(path, exif=None) -> DjiMeta   (= meta_from_tags(parse_dji_tags(xmp), exif, path))
    Position, altitudes, gimbal and flight angles, speeds and the capture time of one photo.
    FrameSkip (naming the file) when the photo carries no DJI pose (no XMP, no gimbal angles,
    no position, no capture time).
has_dji_pose(path) -> bool                 cheap check (XMP gimbal angles present)
gimbal_body_rotation(roll, pitch, yaw) -> (3, 3) R_wb of the gimbal's virtual nadir body
camera_pose_from_gimbal(xyz_w, roll, pitch, yaw, mounting=None) -> CameraPose
gimbal_angles(R_wb) -> (roll, pitch, yaw)  inverse of gimbal_body_rotation (yaw in (-180, 180])
dji_xmp_packet(tags, make=..., model=...) -> bytes   an XMP packet in DJI's layout (the simulator)
insert_app1(jpeg_bytes, payload) -> bytes  a JPEG with one more APP1 segment after SOI/APP0/EXIF
utm_crs_for(lat_deg, lon_deg) -> str       "EPSG:326zz" / "EPSG:327zz" (WGS84 / UTM zone)

Conventions (DJI's, as its SDK documents them, mapped onto levee_inspect/geometry/pose.py):
- GimbalYawDegree: the camera's heading, clockwise from north (-180..180; 0 = north, 90 = east).
  GimbalPitchDegree: 0 = horizon, -90 = nadir (straight down). GimbalRollDegree: about the optical
  axis. The three are absolute (earth frame, NED), yaw-pitch-roll (Z-Y-X) order, not relative to the
  aircraft. The gimbal frame's x axis is the optical axis; at pitch -90 the image top points to the
  yaw direction, which is the pipeline's nadir mount ("image top = forward").
- The pipeline's camera frame is reached through a virtual nadir body: R_wb = R_ENU_NED @
  Rz(yaw) Ry(pitch) Rx(roll) @ Ry(+90 deg) (turning the optical axis from the gimbal's x to the
  body's z); then the rig's mounting of each camera (lever arm, boresight) is applied in that body
  frame, exactly as CameraPose.from_pos does for a POS (body x = image top, y = image right, z = the
  optical axis). A nadir shot (pitch -90, roll 0, yaw Y) is the POS pose (roll 0, pitch 0, yaw Y).
- FlightYaw/Pitch/RollDegree: the aircraft's attitude (aerospace, same order). Kept in the frame
  table (yaw_deg = FlightYawDegree: the heading the time-offset compensation uses); the camera
  pose never uses them (the gimbal stabilises the camera).
- Position: drone-dji:GpsLatitude/GpsLongitude (H20T, M30T) or, where the XMP has none (M3T), the
  EXIF GPS. Height: AbsoluteAltitude (m), taken as the flight CRS's z as for a POS (no geoid: see
  docs/ingest.md "DJI M3T flight folder" for its datum on non-RTK drones); RelativeAltitude = height
  above the take-off point, so AbsoluteAltitude - RelativeAltitude = the take-off height.
- Capture time: drone-dji:UTCAtExposure (M3T, M30T: "YYYY:MM:DD hh:mm:ss.ffffff", UTC) or else the
  EXIF DateTimeOriginal + SubSecTimeOriginal (+ OffsetTimeOriginal; without it read as UTC, DJI
  writes local time there). POSIX seconds; `time_source` says which.
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from levee_inspect.errors import FrameSkip

XMP_HEADER = b"http://ns.adobe.com/xap/1.0/\x00"
DJI_NS = "http://www.dji.com/drone-dji/1.0/"

_ATTR = re.compile(r"([A-Za-z_][\w.-]*):([A-Za-z_]\w*)\s*=\s*\"([^\"]*)\"")
_ELEM = re.compile(r"<([A-Za-z_][\w.-]*):([A-Za-z_]\w*)>([^<]*)</\1:\2>")
_XMLNS = re.compile(r"xmlns:([A-Za-z_][\w.-]*)\s*=\s*\"([^\"]*)\"")


# ---------------------------------------------------------------------------------------------
# reading the packet and the tags
# ---------------------------------------------------------------------------------------------
def read_xmp_packet(path: str | Path) -> str | None:
    """The XMP text of a JPEG, or None when it has none. FrameSkip when the file is not a JPEG."""
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise FrameSkip(f"cannot read: {exc.strerror or exc}", path=path) from exc
    with fh:
        if fh.read(2) != b"\xff\xd8":
            raise FrameSkip("not a JPEG (no SOI marker): no DJI XMP metadata", path=path)
        while True:
            b = fh.read(1)
            if not b:
                return None
            if b != b"\xff":
                continue  # tolerate fill bytes / garbage between segments
            m = fh.read(1)
            while m == b"\xff":
                m = fh.read(1)
            if not m or m in (b"\xda", b"\xd9"):  # start of scan / end of image: no more metadata
                return None
            if m[0] in (0x01,) or 0xD0 <= m[0] <= 0xD7:
                continue
            ln = fh.read(2)
            if len(ln) < 2:
                return None
            n = int.from_bytes(ln, "big") - 2
            if m == b"\xe1":
                payload = fh.read(n)
                if payload.startswith(XMP_HEADER):
                    return payload[len(XMP_HEADER):].decode("utf-8", "replace")
            else:
                fh.seek(n, 1)


def parse_dji_tags(xmp: str) -> dict[str, str]:
    """{local name: value} of the DJI-namespace tags (and tiff:Make / tiff:Model) of a packet."""
    ns = {p: uri for p, uri in _XMLNS.findall(xmp)}
    dji_prefixes = {p for p, uri in ns.items() if "dji.com" in uri.lower()} | {"drone-dji", "DJI"}
    # drone-dji wins over other DJI prefixes (XT2: FLIR:..., XT S: DJI:...) when both name a tag
    order = {"drone-dji": 0}
    out: dict[str, tuple[int, str]] = {}
    for pre, name, val in _ATTR.findall(xmp) + _ELEM.findall(xmp):
        if pre == "xmlns":
            continue
        if pre == "tiff" and name in ("Make", "Model"):
            key, rank = name, 0
        elif pre in dji_prefixes:
            key, rank = name, order.get(pre, 1)
        else:
            continue
        if key not in out or rank < out[key][0]:
            out[key] = (rank, val.strip())
    return {k: v for k, (_, v) in out.items()}


def _num(tags: dict, key: str) -> float | None:
    v = tags.get(key)
    if v is None or v == "":
        return None
    try:
        x = float(v)
    except ValueError:
        return None
    return x if np.isfinite(x) else None


def parse_utc_at_exposure(s: str) -> float | None:
    """'2022:07:23 07:12:22.872778' (UTC) -> POSIX seconds, None if unparsable."""
    m = re.fullmatch(r"\s*(\d{4})[:-](\d{2})[:-](\d{2})[ T](\d{2}):(\d{2}):(\d{2})(?:\.(\d+))?\s*", s or "")
    if not m:
        return None
    y, mo, d, h, mi, se = (int(m.group(i)) for i in range(1, 7))
    frac = float("0." + m.group(7)) if m.group(7) else 0.0
    try:
        t = dt.datetime(y, mo, d, h, mi, se, tzinfo=dt.timezone.utc)
    except ValueError:
        return None
    return t.timestamp() + frac


@dataclass(frozen=True)
class DjiMeta:
    """One DJI photo's pose metadata (degrees, metres, POSIX seconds)."""

    path: str
    lat_deg: float
    lon_deg: float
    abs_alt_m: float
    rel_alt_m: float | None
    gimbal_roll_deg: float
    gimbal_pitch_deg: float
    gimbal_yaw_deg: float
    flight_roll_deg: float | None
    flight_pitch_deg: float | None
    flight_yaw_deg: float | None
    speed_ned_mps: tuple[float, float, float] | None
    t_s: float
    time_source: str  # "xmp UTCAtExposure" | "exif DateTimeOriginal"
    position_source: str  # "xmp GpsLatitude/GpsLongitude" | "exif GPS"
    make: str | None = None
    model: str | None = None
    rtk_flag: int | None = None
    altitude_type: str | None = None
    tags: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def takeoff_h_m(self) -> float | None:
        return None if self.rel_alt_m is None else self.abs_alt_m - self.rel_alt_m


def has_dji_pose(path: str | Path) -> bool:
    """True when the JPEG's XMP carries DJI gimbal angles (a photo of a DJI flight)."""
    try:
        x = read_xmp_packet(path)
    except FrameSkip:
        return False
    if not x:
        return False
    t = parse_dji_tags(x)
    return _num(t, "GimbalPitchDegree") is not None and _num(t, "GimbalYawDegree") is not None


def read_dji_meta(path: str | Path, exif: dict | None = None) -> DjiMeta:
    """The DJI pose metadata of one photo (see the module doc). exif: levee_inspect.io.rgb
    read_rgb_meta(path) when already read. FrameSkip with the reason when a part is missing."""
    from levee_inspect.io.rgb import read_rgb_meta

    path = Path(path)
    xmp = read_xmp_packet(path)
    if not xmp:
        raise FrameSkip("no XMP metadata: no DJI camera pose (drone-dji tags) in this photo", path=path,
                        hint="a DJI flight folder needs the photos as the drone wrote them (some tools strip XMP)")
    return meta_from_tags(parse_dji_tags(xmp), read_rgb_meta(path) if exif is None else exif, path)


def meta_from_tags(tags: dict, exif: dict, path: str | Path) -> DjiMeta:
    """DjiMeta from DJI tags ({local name: str}, parse_dji_tags) and the photo's EXIF in the form of
    levee_inspect.io.rgb.read_rgb_meta ({gps: {lat_deg, lon_deg, alt_m} | None, t_exif_s, make,
    model}). FrameSkip naming `path` when the pose or the time is incomplete."""
    path = Path(path)
    missing = [k for k in ("GimbalPitchDegree", "GimbalYawDegree", "AbsoluteAltitude") if _num(tags, k) is None]
    if missing:
        raise FrameSkip(f"DJI XMP lacks {', '.join(missing)}: no camera pose", path=path)
    lat, lon = _num(tags, "GpsLatitude"), _num(tags, "GpsLongitude")
    pos_src = "xmp GpsLatitude/GpsLongitude"
    if lat is None or lon is None:
        g = exif.get("gps")
        if not g:
            raise FrameSkip("no position: neither drone-dji:GpsLatitude/GpsLongitude nor EXIF GPS", path=path)
        lat, lon, pos_src = float(g["lat_deg"]), float(g["lon_deg"]), "exif GPS"
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat == 0.0 and lon == 0.0):
        raise FrameSkip(f"no GNSS fix (latitude {lat}, longitude {lon})", path=path)
    t = parse_utc_at_exposure(tags.get("UTCAtExposure", ""))
    t_src = "xmp UTCAtExposure"
    if t is None:
        t, t_src = exif.get("t_exif_s"), "exif DateTimeOriginal"
    if t is None:
        raise FrameSkip("no capture time (no drone-dji:UTCAtExposure, no EXIF DateTimeOriginal)", path=path)
    sp = [_num(tags, k) for k in ("FlightXSpeed", "FlightYSpeed", "FlightZSpeed")]
    rtk = _num(tags, "RtkFlag")
    return DjiMeta(
        path=str(path), lat_deg=float(lat), lon_deg=float(lon), abs_alt_m=float(_num(tags, "AbsoluteAltitude")),
        rel_alt_m=_num(tags, "RelativeAltitude"), gimbal_roll_deg=_num(tags, "GimbalRollDegree") or 0.0,
        gimbal_pitch_deg=float(_num(tags, "GimbalPitchDegree")), gimbal_yaw_deg=float(_num(tags, "GimbalYawDegree")),
        flight_roll_deg=_num(tags, "FlightRollDegree"), flight_pitch_deg=_num(tags, "FlightPitchDegree"),
        flight_yaw_deg=_num(tags, "FlightYawDegree"),
        speed_ned_mps=None if any(s is None for s in sp) else (sp[0], sp[1], sp[2]),
        t_s=float(t), time_source=t_src, position_source=pos_src,
        make=tags.get("Make") or exif.get("make"), model=tags.get("Model") or exif.get("model"),
        rtk_flag=None if rtk is None else int(rtk), altitude_type=tags.get("AltitudeType") or None, tags=dict(tags))


# ---------------------------------------------------------------------------------------------
# gimbal angles <-> the pipeline's poses
# ---------------------------------------------------------------------------------------------
def gimbal_body_rotation(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """(3, 3) world(ENU) <- virtual nadir body of a gimbal at (roll, pitch, yaw) DJI degrees."""
    from levee_inspect.geometry.pose import R_ENU_NED, r_ned_body, rot_y

    return R_ENU_NED @ r_ned_body(roll_deg, pitch_deg, yaw_deg) @ rot_y(np.pi / 2)


def camera_pose_from_gimbal(xyz_w, roll_deg: float, pitch_deg: float, yaw_deg: float, mounting=None):
    """CameraPose of a camera on a DJI gimbal: xyz_w (3,) the photo's position in the world frame,
    the gimbal angles, and the camera's mounting in the virtual nadir body (rig file)."""
    from levee_inspect.geometry.pose import CameraPose, Mounting

    mounting = mounting or Mounting()
    R_wb = gimbal_body_rotation(roll_deg, pitch_deg, yaw_deg)
    center = np.asarray(xyz_w, dtype=np.float64) + R_wb @ np.asarray(mounting.lever_arm_m, dtype=np.float64)
    return CameraPose(center_w=center, R_wc=R_wb @ mounting.r_body_cam())


def gimbal_angles(R_wb: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) DJI degrees of a virtual nadir body rotation R_wb (world <- body), yaw in
    (-180, 180]. At pitch -90 (gimbal lock: only yaw - roll is defined) roll is set to 0."""
    from levee_inspect.geometry.pose import R_ENU_NED, rot_y

    R = R_ENU_NED.T @ np.asarray(R_wb, dtype=np.float64) @ rot_y(-np.pi / 2)
    pitch = float(np.arcsin(-np.clip(R[2, 0], -1.0, 1.0)))
    if np.cos(pitch) > 1e-6:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    yaw_d = float(np.degrees(yaw))
    if yaw_d <= -180.0:
        yaw_d += 360.0
    return float(np.degrees(roll)), float(np.degrees(pitch)), yaw_d


def utm_crs_for(lat_deg: float, lon_deg: float) -> str:
    """The WGS84 / UTM zone CRS of a point (no Norway / Svalbard exceptions)."""
    zone = int((lon_deg + 180.0) // 6.0) % 60 + 1
    return f"EPSG:{32600 + zone if lat_deg >= 0 else 32700 + zone}"


# ---------------------------------------------------------------------------------------------
# writing (the simulator's DJI-format photos)
# ---------------------------------------------------------------------------------------------
def _fmt_signed(v: float, nd: int) -> str:
    return f"{v:+.{nd}f}"


def dji_xmp_packet(tags: dict, make: str = "DJI", model: str = "M3T", about: str = "DJI Meta Data") -> bytes:
    """An XMP packet laid out as DJI writes it (rdf:Description attributes in the drone-dji
    namespace; tiff:Make / tiff:Model). `tags`: {local name: str or number}; numbers are
    written as DJI does (sign always, given as str to control the digits)."""
    lines = [
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>',
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">',
        ' <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">',
        f'  <rdf:Description rdf:about="{about}"',
        '    xmlns:tiff="http://ns.adobe.com/tiff/1.0/"',
        '    xmlns:dc="http://purl.org/dc/elements/1.1/"',
        f'    xmlns:drone-dji="{DJI_NS}"',
        f'   tiff:Make="{make}"',
        f'   tiff:Model="{model}"',
        '   dc:format="image/jpg"',
    ]
    for k, v in tags.items():
        s = v if isinstance(v, str) else repr(v)
        s = s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
        lines.append(f'   drone-dji:{k}="{s}"')
    lines[-1] += ">"
    lines += ["  </rdf:Description>", " </rdf:RDF>", "</x:xmpmeta>", '<?xpacket end="w"?>']
    return "\n".join(lines).encode("utf-8")


def insert_app1(jpeg: bytes, payload: bytes) -> bytes:
    """Insert an APP1 segment (payload without marker / length) after SOI and any APP0 / EXIF APP1."""
    if jpeg[:2] != b"\xff\xd8":
        raise ValueError("not a JPEG")
    if len(payload) + 2 > 0xFFFF:
        raise ValueError("APP1 payload too large for one segment")
    i = 2
    while i + 4 <= len(jpeg) and jpeg[i] == 0xFF and jpeg[i + 1] in (0xE0, 0xE1):
        i += 2 + int.from_bytes(jpeg[i + 2:i + 4], "big")
    seg = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    return jpeg[:i] + seg + jpeg[i:]


def xmp_tags_for(lat_deg: float, lon_deg: float, abs_alt_m: float, rel_alt_m: float, gimbal_rpy_deg, flight_rpy_deg,
                 speed_ned_mps, t_utc: dt.datetime, image_source: str, with_latlon: bool = False) -> dict:
    """The drone-dji tags of one M3T photo, in the M3T's order and number formats (the real M3T
    writes no GpsLatitude/GpsLongitude: its position is in EXIF GPS; with_latlon adds them as the
    H20T / M30T do)."""
    gr, gp, gy = gimbal_rpy_deg
    fr, fp, fy = flight_rpy_deg
    tags = {"ImageSource": image_source, "GpsStatus": "Normal", "AltitudeType": "GpsFusionAlt"}
    if with_latlon:
        tags["GpsLatitude"] = _fmt_signed(lat_deg, 9)
        tags["GpsLongitude"] = _fmt_signed(lon_deg, 9)
    tags.update({
        "AbsoluteAltitude": _fmt_signed(abs_alt_m, 3), "RelativeAltitude": _fmt_signed(rel_alt_m, 3),
        "GimbalRollDegree": _fmt_signed(gr, 2), "GimbalYawDegree": _fmt_signed(gy, 2),
        "GimbalPitchDegree": _fmt_signed(gp, 2), "FlightRollDegree": _fmt_signed(fr, 2),
        "FlightYawDegree": _fmt_signed(fy, 2), "FlightPitchDegree": _fmt_signed(fp, 2),
        "FlightXSpeed": f"{speed_ned_mps[0]:.1f}", "FlightYSpeed": f"{speed_ned_mps[1]:.1f}",
        "FlightZSpeed": f"{speed_ned_mps[2]:.1f}", "CamReverse": "0", "GimbalReverse": "0", "SelfData": "",
        "SurveyingMode": "1",
        "UTCAtExposure": t_utc.strftime("%Y:%m:%d %H:%M:%S.%f"),
    })
    return tags
