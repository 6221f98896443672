"""Build a levee_inspect flight folder from the Devils River FLIR Vue Pro 640 frames.

    python benchmarks/devils_river_flight.py --out DIR [--frames N] [--first K] [--copy]

Source: <datasets_dir>/devils_river_vuepro (SOURCE.md there): 115 nadir frames, raw counts of a
NON-radiometric Vue Pro 640, and devils_cameras.txt, the Agisoft Photoscan cameras (230) of the
upstream project: X Y Z in an ungeoreferenced local metric frame, omega phi kappa, rotation matrix.
See docs/devils_river.md for the assumptions, each measured or stated there:

- Photoscan rotation matrix = world -> camera in the photogrammetric convention (x right, y up,
  z backward); OpenCV camera = diag(1, -1, -1) @ r. The local frame's Z points roughly DOWN and is
  tilted ~17 deg: the plane fitted through the camera centres and the mean optical axis agree
  within 1.6 deg. The builder levels it: world up = the normal of that plane, world north = the
  horizontal part of local -Y (the image top on the first flight line), east = north x up.
- Lens: the focal length and the camera height above the water were fitted together to the image
  motion between consecutive frames (phase correlation of frames with the median frame removed,
  96 pairs) under the Photoscan poses: f = 8.75 mm (515 px) +- 0.06 mm, h = 15.1 m. That is the
  9 mm Vue Pro lens. `--focal-mm` and `--height-m` override them.
- CRS: a Transverse Mercator centred on a NOMINAL origin on the Devils River (Val Verde County,
  Texas). The absolute position and the azimuth are unknown: the georeferencing is local.
- Time: the file names carry the capture second (20170209_110300 = 11:03:00 local, CST = UTC-6);
  GPS seconds of week = UTC + 18 s. The 230 cameras give the trajectory (10 Hz, positions linear,
  attitudes slerp, the camera instants exactly on it); one trigger per copied frame.
- Heights: world z = water surface height + the camera's height above the water plane; the water
  surface is put at WATER_H_M (nominal), so `--set lidar.flat_ground_h_m=<WATER_H_M>`.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

ORIGIN_LAT = 29.90  # nominal (Devils River, Val Verde County, TX); absolute position unknown
ORIGIN_LON = -100.99
WATER_H_M = 300.0  # nominal height of the water surface in the flight's height datum
FOCAL_MM = 8.75  # fitted (9 mm lens), see the module doc
HEIGHT_M = 15.1  # fitted camera height over the water plane
PIXEL_UM = 17.0
CRS = (f"+proj=tmerc +lat_0={ORIGIN_LAT} +lon_0={ORIGIN_LON} +k=1 +x_0=10000 +y_0=10000 "
       "+ellps=WGS84 +units=m +no_defs")
FALSE_EN = np.array([10000.0, 10000.0])
UTC_OFFSET_H = -6  # CST
GPS_UTC_LEAP_S = 18  # 2017
RIG_NAME = "vuepro640_devils"
R_CV_FROM_PHOTOGRAMMETRIC = np.diag([1.0, -1.0, -1.0])


def dataset_dir() -> Path:
    from levee_inspect.paths import datasets_dir

    return datasets_dir() / "devils_river_vuepro"


def read_cameras(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{stem: (centre (3,) local, R_cv (3, 3) local -> OpenCV camera)} from devils_cameras.txt."""
    cams = {}
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        p = line.split()
        if len(p) != 16:
            raise SystemExit(f"{path}: expected 16 columns per camera, got {len(p)} in {line[:40]!r}")
        R = np.array(p[7:16], dtype=np.float64).reshape(3, 3)
        cams[Path(p[0]).stem] = (np.array(p[1:4], dtype=np.float64), R_CV_FROM_PHOTOGRAMMETRIC @ R)
    return cams


def capture_time_s(stem: str) -> tuple[float, dt.datetime]:
    """GPS seconds of week of a file stem YYYYMMDD_HHMMSS (local CST) and the UTC datetime."""
    t_loc = dt.datetime.strptime(stem[:15], "%Y%m%d_%H%M%S")
    t_utc = t_loc - dt.timedelta(hours=UTC_OFFSET_H)
    week_start = t_utc.date() - dt.timedelta(days=(t_utc.weekday() + 1) % 7)  # GPS week starts on Sunday
    sow = (t_utc - dt.datetime.combine(week_start, dt.time())).total_seconds() + GPS_UTC_LEAP_S
    return float(sow), t_utc


def levelling(cams: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """(R_EL (3, 3) local -> ENU, c0 (3,) local reference point, info): up = normal of the plane
    through the camera centres (sign: against the mean optical axis)."""
    C = np.array([c for c, _ in cams.values()])
    view = np.array([R[2] for _, R in cams.values()])
    mv = view.mean(0) / np.linalg.norm(view.mean(0))
    c0 = C.mean(0)
    up = np.linalg.svd(C - c0)[2][2]
    if up @ mv > 0:
        up = -up
    north = np.array([0.0, -1.0, 0.0]) - up * (-up[1])
    north /= np.linalg.norm(north)
    east = np.cross(north, up)
    R_EL = np.stack([east, north, up])
    info = {"up_local": up.round(5).tolist(),
            "plane_vs_mean_axis_deg": round(float(np.degrees(np.arccos(np.clip(-up @ mv, -1, 1)))), 2),
            "plane_rms_m": round(float(np.sqrt(np.mean(((C - c0) @ up) ** 2))), 3)}
    return R_EL, c0, info


def world_poses(cams: dict, height_m: float = HEIGHT_M) -> tuple[dict, dict]:
    """{stem: (centre_w (3,) world ENU in the flight CRS, R_wc (3, 3) camera -> world)}, info.
    World z = WATER_H_M + height_m + (the camera's height relative to the mean camera plane)."""
    R_EL, c0, info = levelling(cams)
    out = {}
    for s, (c, R_cv) in cams.items():
        p = R_EL @ (c - c0)
        cw = np.array([FALSE_EN[0] + p[0], FALSE_EN[1] + p[1], WATER_H_M + height_m + p[2]])
        out[s] = (cw, R_EL @ R_cv.T)
    return out, info


def rpy_for_camera(R_wc: np.ndarray, mounting) -> tuple[float, float, float]:
    """Body roll, pitch, yaw such that CameraPose.from_pos(..., mounting).R_wc == R_wc."""
    from levee_inspect.geometry.pose import R_ENU_NED, rpy_from_r_ned_body

    R_wb = R_wc @ mounting.r_body_cam().T
    return rpy_from_r_ned_body(R_ENU_NED.T @ R_wb)


def rig_dict(focal_mm: float = FOCAL_MM) -> dict:
    cam = {"model": f"FLIR Vue Pro 640 (non-radiometric), 9 mm lens (focal fitted {focal_mm:g} mm)",
           "width": 640, "height": 512, "focal_mm": float(focal_mm), "pixel_um": PIXEL_UM,
           "distortion": [0.0, 0.0, 0.0, 0.0, 0.0],
           "mounting": {"lever_arm_m": [0.0, 0.0, 0.0], "boresight_deg": [0.0, 0.0, 0.0]}}
    return {"name": RIG_NAME, "thermal": cam,
            # no RGB camera on this flight; the rig schema needs the block: the thermal camera again
            "rgb": {**cam, "model": "none (thermal-only flight; copy of the thermal block)"},
            "extrinsics": {"H_thermal_to_rgb": None, "ref_altitude_m": float(HEIGHT_M), "delta_t_std_s": 0.0}}


def thermal_format_key() -> str | None:
    """The flight.yaml thermal_format for raw-count TIFFs, if this levee_inspect has it."""
    from levee_inspect.io import flight as fl

    fmts = getattr(fl, "THERMAL_FORMATS", ())
    return "raw_counts_tiff" if "raw_counts_tiff" in fmts else None


def _slerp_rows(t_cam, R_list, t_new):
    from scipy.spatial.transform import Rotation, Slerp

    return Slerp(t_cam, Rotation.from_matrix(np.array(R_list)))(t_new).as_matrix()


def build(out: Path, n_frames: int | None = None, first: int = 0, copy: bool = False,
          focal_mm: float = FOCAL_MM, height_m: float = HEIGHT_M, src: Path | None = None,
          rate_hz: float = 10.0) -> dict:
    """Write the flight folder; return a summary (counts, water height, verification)."""
    import yaml
    from pyproj import Transformer

    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.pose import Mounting

    src = src or dataset_dir()
    cam_txt = src / "devils_cameras.txt"
    tif_dir = src / "tiff_bias_removed"
    if not cam_txt.is_file() or not tif_dir.is_dir():
        raise SystemExit(f"{src}: devils_cameras.txt or tiff_bias_removed/ missing (see its SOURCE.md)")
    cams = read_cameras(cam_txt)
    frames = sorted(p for p in tif_dir.glob("*.tiff") if p.stem in cams)
    frames = frames[first:first + n_frames] if n_frames else frames[first:]
    if not frames:
        raise SystemExit(f"{tif_dir}: no frames selected (first={first}, frames={n_frames})")
    poses, info = world_poses(cams, height_m)
    rig = rig_dict(focal_mm)
    mount = Mounting.from_dict(rig["thermal"]["mounting"])
    cam_model = CameraModel.from_dict(rig["thermal"])

    # trajectory: every camera (1 s apart), from 1 s before the first selected frame to 1 s after
    stems = sorted(cams, key=lambda s: capture_time_s(s)[0])
    t_all = np.array([capture_time_s(s)[0] for s in stems])
    if np.any(np.diff(t_all) <= 0):
        raise SystemExit(f"{cam_txt}: two cameras share a capture second")
    t_sel = np.array([capture_time_s(p.stem)[0] for p in frames])
    keep = (t_all >= t_sel.min() - 1.0) & (t_all <= t_sel.max() + 1.0)
    t_cam = t_all[keep]
    C = np.array([poses[s][0] for s, k in zip(stems, keep, strict=True) if k])
    Rb = [poses[s][1] @ mount.r_body_cam().T for s, k in zip(stems, keep, strict=True) if k]
    step = 1.0 / rate_hz
    t_pos = np.round(np.arange(t_cam[0], t_cam[-1] + step / 2, step), 3)
    xyz = np.stack([np.interp(t_pos, t_cam, C[:, i]) for i in range(3)], axis=1)
    # the lever arm is zero: the POS reference point is the camera centre
    R_pos = _slerp_rows(t_cam, Rb, t_pos)
    from levee_inspect.geometry.pose import R_ENU_NED, rpy_from_r_ned_body

    rpy = np.array([rpy_from_r_ned_body(R_ENU_NED.T @ R) for R in R_pos])
    to_wgs = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
    lon, lat = to_wgs.transform(xyz[:, 0], xyz[:, 1])

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        if not (out / "flight.yaml").is_file():
            raise SystemExit(f"{out}: not empty and not a flight folder; give an empty or new --out")
        for sub in ("thermal", "pos", "events"):
            shutil.rmtree(out / sub, ignore_errors=True)
    for sub in ("thermal", "pos", "events"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for p in frames:
        dst = out / "thermal" / f"{p.stem}.tif"
        if copy:
            shutil.copy2(p, dst)
        else:
            try:
                os.link(p, dst)
            except OSError:
                shutil.copy2(p, dst)
    with open(out / "pos" / "trajectory.csv", "w", newline="") as f:
        f.write("gps_time_s,lat_deg,lon_deg,h_m,roll_deg,pitch_deg,yaw_deg\n")
        for i in range(len(t_pos)):
            f.write(f"{t_pos[i]:.3f},{lat[i]:.10f},{lon[i]:.10f},{xyz[i, 2]:.4f},"
                    f"{rpy[i, 0]:.5f},{rpy[i, 1]:.5f},{rpy[i, 2]:.5f}\n")
    with open(out / "events" / "triggers.csv", "w", newline="") as f:
        f.write("camera,file,gps_time_s\n")
        for p, t in zip(frames, t_sel, strict=True):
            f.write(f"thermal,{p.stem}.tif,{t:.3f}\n")
    (out / f"{RIG_NAME}.yaml").write_text(
        "# FLIR Vue Pro 640 (non-R) on the Devils River flight: written by benchmarks/devils_river_flight.py\n"
        + yaml.safe_dump(rig, sort_keys=False))
    fmt = thermal_format_key()
    fy = {"rig": f"{RIG_NAME}.yaml", "crs": CRS, "time_system": "gps",
          "thermal_format": fmt or "flir_tiff",
          "name": "Devils River (TX) 2017-02-09, FLIR Vue Pro 640, Abolt et al. 2018",
          "notes": (f"Local georeferencing: the origin {ORIGIN_LAT} N {ORIGIN_LON} E and the azimuth are nominal. "
                    f"Water surface at {WATER_H_M:g} m (nominal datum): --set lidar.flat_ground_h_m={WATER_H_M:g}. "
                    "Raw counts of a non-radiometric camera: relative values only.")}
    (out / "flight.yaml").write_text(yaml.safe_dump(fy, sort_keys=False))

    # verification: levee_inspect's own pose of each frame (POS interpolation included) against the
    # Photoscan camera: centre distance and the reprojection of points on the water plane
    from pyproj import CRS as PCRS

    from levee_inspect.io.pos import Trajectory

    traj = Trajectory.from_csv(out / "pos" / "trajectory.csv", PCRS.from_user_input(CRS))
    R_EL, c0, _ = levelling(cams)
    uv = np.array([[50.0, 40.0], [590.0, 40.0], [320.0, 256.0], [50.0, 470.0], [590.0, 470.0]])
    worst_c, worst_px = 0.0, 0.0
    for p, t in zip(frames, t_sel, strict=True):
        c_loc, R_cv = cams[p.stem]
        pose = traj.camera_pose_at(t, mount)
        cw = poses[p.stem][0]
        worst_c = max(worst_c, float(np.linalg.norm(pose.center_w - cw)))
        # points seen by the Photoscan camera on the water plane, in local coordinates
        d_loc = R_cv.T @ np.vstack([(uv[:, 0] - cam_model.cx) / cam_model.fx,
                                    (uv[:, 1] - cam_model.cy) / cam_model.fy, np.ones(len(uv))])
        up = R_EL[2]
        s = -(height_m + up @ (c_loc - c0)) / (up @ d_loc)
        X_loc = c_loc[:, None] + s * d_loc
        X_w = (R_EL @ (X_loc - c0[:, None])).T + np.array([FALSE_EN[0], FALSE_EN[1], WATER_H_M + height_m])
        uv2, _ = cam_model.project(pose.world_to_cam(X_w))
        worst_px = max(worst_px, float(np.abs(uv2 - uv).max()))
    summary = {"out": str(out), "frames": len(frames), "pos_rows": len(t_pos), "cameras_used": int(keep.sum()),
               "thermal_format": fy["thermal_format"], "crs": CRS, "water_h_m": WATER_H_M,
               "height_over_water_m": height_m, "focal_mm": focal_mm,
               "verify_worst_centre_m": worst_c, "verify_worst_reprojection_px": worst_px, **info}
    (out / "builder.json").write_text(json.dumps(summary, indent=1))
    return summary


def compact_png(path: Path) -> Path:
    """Rewrite a figure PNG with a 256-colour palette (docs figures stay small)."""
    from PIL import Image

    Image.open(path).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    return path


def plume_frames_figure(path: Path, indices=(18, 30, 42, 48, 54, 108), src: Path | None = None) -> Path:
    """Percentile-stretched (1-99.5 %) frames of the source folder, 3 x 2, names written on them."""
    import cv2
    import tifffile

    files = sorted(((src or dataset_dir()) / "tiff_bias_removed").glob("*.tiff"))
    tiles = []
    for i in indices:
        a = tifffile.imread(files[i]).astype(np.float32)
        lo, hi = np.percentile(a, [1, 99.5])
        b = cv2.cvtColor(np.clip((a - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
        cv2.putText(b, files[i].stem, (8, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 255, 255), 2)
        tiles.append(cv2.resize(b, (480, 384), interpolation=cv2.INTER_AREA))
    n = (len(tiles) + 2) // 3
    tiles += [np.zeros_like(tiles[0])] * (3 * n - len(tiles))
    cv2.imwrite(str(path), np.vstack([np.hstack(tiles[3 * r:3 * r + 3]) for r in range(n)]))
    return compact_png(path)


def masks_figure(run_out: Path, path: Path, stems=("20170209_110337", "20170209_110425", "20170209_110437",
                                                   "20170209_110637"), src: Path | None = None) -> Path:
    """The run's segmentation masks (masks/<stem>.png, red outlines) over the frames (1-99.5 %), 2 x 2."""
    import cv2
    import tifffile

    d = (src or dataset_dir()) / "tiff_bias_removed"
    tiles = []
    for st in stems:
        a = tifffile.imread(d / f"{st}.tiff").astype(np.float32)
        lo, hi = np.percentile(a, [1, 99.5])
        v = cv2.cvtColor(np.clip((a - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
        m = cv2.imread(str(run_out / "masks" / f"{st}.png"), cv2.IMREAD_GRAYSCALE)
        if m is not None:
            m = cv2.resize(m, (v.shape[1], v.shape[0]), interpolation=cv2.INTER_NEAREST)
            cnts, _ = cv2.findContours((m > 0).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(v, cnts, -1, (0, 0, 255), 2)
        cv2.putText(v, st, (8, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 255, 255), 2)
        tiles.append(cv2.resize(v, (480, 384), interpolation=cv2.INTER_AREA))
    cv2.imwrite(str(path), np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:4])]))
    return compact_png(path)


def placemarks_figure(run_out: Path, path: Path, max_px: int = 1400) -> Path:
    """The run's KMZ placemarks (rank numbers, urgency colours, outlines) over its thermal_ortho.tif,
    percentile-stretched; read from hazards.kmz (doc.kml) so the figure shows what the crew gets."""
    import re
    import xml.etree.ElementTree as ET
    import zipfile

    import rasterio
    from PIL import Image, ImageDraw
    from pyproj import Transformer

    with rasterio.open(run_out / "thermal_ortho.tif") as ds:
        a = ds.read(1).astype(np.float32)
        tr, crs = ds.transform, ds.crs
    fin = np.isfinite(a)
    lo, hi = np.percentile(a[fin], [1, 99.5])
    g = np.where(fin, np.clip((a - lo) / (hi - lo) * 255, 0, 255), 40).astype(np.uint8)
    sc = min(1.0, max_px / max(g.shape))
    img = Image.fromarray(g).convert("RGB")
    if sc < 1.0:
        img = img.resize((int(g.shape[1] * sc), int(g.shape[0] * sc)), Image.BILINEAR)
    dr = ImageDraw.Draw(img)
    to_crs = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    inv = ~tr

    def px(lon, lat):
        x, y = to_crs.transform(lon, lat)
        c, r = inv * (x, y)
        return c * sc, r * sc

    with zipfile.ZipFile(run_out / "hazards.kmz") as z:
        name = next(n for n in z.namelist() if n.endswith(".kml"))
        kml = z.read(name).decode()
    kml = re.sub(r'xmlns(:\w+)?="[^"]+"', "", kml, count=0)
    root = ET.fromstring(kml)
    colours = {"high": (255, 40, 40), "medium": (255, 170, 0), "low": (255, 255, 0)}
    n = 0
    for pm in root.iter("Placemark"):
        nm = (pm.findtext("name") or "").strip()
        if not nm or pm.find(".//Point") is None and pm.find(".//Polygon") is None:
            continue
        desc = (pm.findtext("description") or "") + (pm.findtext("styleUrl") or "")
        col = next((c for k, c in colours.items() if k in desc.lower()), (0, 255, 255))
        for ring in pm.iter("coordinates"):
            pts = [tuple(map(float, t.split(",")[:2])) for t in ring.text.split()]
            xy = [px(lo_, la_) for lo_, la_ in pts]
            if len(xy) > 2:
                dr.line(xy + [xy[0]], fill=col, width=2)
            elif len(xy) == 1:
                x, y = xy[0]
                dr.ellipse([x - 5, y - 5, x + 5, y + 5], outline=col, width=2)
                dr.text((x + 7, y - 7), nm.split()[0][:12], fill=col)
                n += 1
    img.save(path)
    return compact_png(path)


def report_screenshot(run_out: Path, path: Path, width: int = 1280, height: int = 1600) -> Path | None:
    """report.html rendered by headless Chromium (None when no chromium is on PATH)."""
    import subprocess

    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if exe is None:
        return None
    subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", f"--window-size={width},{height}",
                    f"--screenshot={Path(path).resolve()}", (run_out / "report.html").resolve().as_uri()],
                   check=True, capture_output=True, timeout=120)
    return compact_png(path)


def chips_figure(run_out: Path, path: Path, top: int = 8) -> Path:
    """The thermal chips of the top areas, side by side, with their file names (rank, area, Avg)."""
    from PIL import Image, ImageDraw

    chips = sorted((run_out / "chips").glob("r*_thermal.png"))[:top]
    if not chips:
        raise SystemExit(f"{run_out / 'chips'}: no thermal chips")
    ims = [Image.open(c).convert("RGB").resize((220, 220)) for c in chips]
    sheet = Image.new("RGB", (228 * len(ims), 240), (20, 20, 20))
    d = ImageDraw.Draw(sheet)
    for k, (im, c) in enumerate(zip(ims, chips, strict=True)):
        sheet.paste(im, (228 * k + 4, 18))
        d.text((228 * k + 4, 2), c.stem.replace("_thermal", ""), fill=(255, 255, 0))
    sheet.save(path)
    return compact_png(path)


def heuristic_water_plume(a: np.ndarray, res: float):
    """classify_areas' stated rule on a thermal mosaic `a` of cell `res` m: (a with NaN filled, finite
    mask, water, plume). Water = the largest smooth region (local std over 0.5 m below the 35th
    percentile, opened / closed); plume = water whose 1.5 m mean is above the water's 40th percentile
    + 0.35 x its p90 - p10, opened over 1.5 m. Also used by tests/stages/test_plume_stage.py."""
    import cv2

    fin = np.isfinite(a)
    b = np.where(fin, a, np.nanmedian(a)).astype(np.float32)
    k = int(round(0.5 / res)) | 1
    m = cv2.blur(b, (k, k))
    sd = np.sqrt(np.maximum(cv2.blur(b * b, (k, k)) - m * m, 0))
    water = ((sd < np.percentile(sd[fin], 35)) & fin).astype(np.uint8)
    water = cv2.morphologyEx(water, cv2.MORPH_OPEN, np.ones((k, k), np.uint8))
    water = cv2.morphologyEx(water, cv2.MORPH_CLOSE, np.ones((3 * k, 3 * k), np.uint8))
    _, lab, st, _ = cv2.connectedComponentsWithStats(water)
    water = lab == 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    wv = a[water]
    thr = np.percentile(wv, 40) + 0.35 * (np.percentile(wv, 90) - np.percentile(wv, 10))
    plume = (water & (cv2.blur(b, (3 * k, 3 * k)) > thr)).astype(np.uint8)
    plume = cv2.morphologyEx(plume, cv2.MORPH_OPEN, np.ones((3 * k, 3 * k), np.uint8)).astype(bool)
    return b, fin, water, plume


def classify_areas(run_out: Path, png: Path | None = None) -> dict:
    """Where the run's areas lie, from its own thermal mosaic (a doc heuristic, not a pipeline
    feature): water = the largest smooth region (local std over 0.5 m below the mosaic's 35th
    percentile, opened / closed); plume = water whose 1.5 m mean is warmer than the water's 40th
    percentile + 0.35 x its p90 - p10 spread. An area is `plume` if the plume is within 0.3 m of its
    point, `water` if most of that 0.3 m box is water, else `bank` (vegetation, rocks, gravel)."""
    from collections import Counter

    import cv2
    import rasterio

    with rasterio.open(run_out / "thermal_ortho.tif") as ds:
        a = ds.read(1).astype(np.float32)
        tr = ds.transform
    res = tr.a
    b, fin, water, plume = heuristic_water_plume(a, res)
    import csv

    rows = list(csv.DictReader(open(run_out / "hazards.csv")))
    inv = ~tr
    labels = []
    w = max(1, int(0.3 / res))
    for r in rows:
        c, rr = (int(v) for v in inv * (float(r["x_w"]), float(r["y_w"])))
        if not (0 <= rr < a.shape[0] and 0 <= c < a.shape[1]):
            labels.append("outside")
            continue
        box = np.s_[max(0, rr - w):rr + w + 1, max(0, c - w):c + w + 1]
        labels.append("plume" if plume[box].any() else ("water" if water[box].mean() > 0.5 else "bank"))
    if png is not None:
        g = np.clip((b - np.percentile(b[fin], 1)) / (np.percentile(b[fin], 99.5) - np.percentile(b[fin], 1)) * 255,
                    0, 255).astype(np.uint8)
        vis = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
        wo = water & ~plume
        vis[wo] = (0.5 * vis[wo] + [100, 40, 0]).astype(np.uint8)
        vis[plume] = (0.5 * vis[plume] + [0, 60, 120]).astype(np.uint8)
        col = {"plume": (0, 255, 255), "water": (255, 255, 0), "bank": (0, 0, 255)}
        for r, lb in zip(rows, labels, strict=True):
            c, rr = inv * (float(r["x_w"]), float(r["y_w"]))
            cv2.circle(vis, (int(c), int(rr)), 6, col.get(lb, (255, 255, 255)), 2)
        sc = 1400 / max(vis.shape[:2])
        cv2.imwrite(str(png), cv2.resize(vis, None, fx=sc, fy=sc, interpolation=cv2.INTER_AREA))
        compact_png(png)
    ranks = {lb: [int(r["rank"]) for r, x in zip(rows, labels, strict=True) if x == lb] for lb in set(labels)}
    area = [float(r["area_m2"]) for r in rows]
    return {"n_areas": len(rows), "counts": dict(Counter(labels)), "ranks": ranks,
            "area_m2_median": float(np.median(area)) if area else None, "area_m2_max": max(area, default=None),
            "water_m2": float(water.sum() * res * res), "plume_m2": float(plume.sum() * res * res)}


def figures(run_out: Path, prefix: str) -> list[str]:
    cls = classify_areas(run_out, Path(f"{prefix}_classes.png"))
    print(json.dumps(cls))
    outs = [placemarks_figure(run_out, Path(f"{prefix}_placemarks.png")), Path(f"{prefix}_classes.png"),
            masks_figure(run_out, Path(f"{prefix}_masks.png")),
            chips_figure(run_out, Path(f"{prefix}_chips.png")),
            report_screenshot(run_out, Path(f"{prefix}_report.png"))]
    return [str(p) for p in outs if p]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", type=Path, default=None, metavar="RUN_OUT",
                    help="instead of building: draw the figures of a finished run (needs --prefix)")
    ap.add_argument("--prefix", default=None, help="figure path prefix, e.g. docs/img/devils_winter")
    ap.add_argument("--frames-figure", type=Path, default=None, help="also write the plume frames figure here")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--frames", type=int, default=None, help="number of frames (default: all 115)")
    ap.add_argument("--first", type=int, default=0, help="index of the first frame")
    ap.add_argument("--copy", action="store_true", help="copy the TIFFs (default: hard links, else copies)")
    ap.add_argument("--focal-mm", type=float, default=FOCAL_MM)
    ap.add_argument("--height-m", type=float, default=HEIGHT_M)
    a = ap.parse_args(argv)
    if a.frames_figure:
        print(plume_frames_figure(a.frames_figure))
    if a.figures:
        print("\n".join(figures(a.figures, a.prefix or str(a.figures / "devils"))))
        return 0
    if a.out is None:
        return 0 if a.frames_figure else ap.error("--out is required")
    s = build(a.out, a.frames, a.first, a.copy, a.focal_mm, a.height_m)
    print(json.dumps(s, indent=1))
    if s["thermal_format"] != "raw_counts_tiff":
        print("warning: this levee_inspect has no thermal_format raw_counts_tiff: the frames would be read as "
              "0.04 K TIFFs (meaningless deg C)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
