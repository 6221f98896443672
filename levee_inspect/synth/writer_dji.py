"""Write a simulated DJI M3T flight folder: thermal/*_T.JPG + rgb/*_W.JPG with DJI-style XMP and
EXIF GPS carrying the simulator's true poses; no lidar/, no POS file, no trigger log (docs/ingest.md,
"DJI M3T flight folder"). The scene, terrain, hazards and flight line are the simulator's
(levee_inspect.synth), the cameras are those of configs/rigs/dji_m3t.yaml.

Public API: write_dji_flight(cfg, out_dir, workers=1, log=print, agc="frame") -> dict (counts, seconds)
Command line: python -m levee_inspect.synth.writer_dji SCENE.yaml --out DIR [--seed N] [--agc frame|flight]

What is simulated, and what is not:
- One 3-axis gimbal carries both cameras (M3T): the XMP of the _T and _W photo of a shot carry
  the same position (the aircraft's, EXIF GPS + AbsoluteAltitude / RelativeAltitude) and the same
  gimbal angles: yaw = the aircraft's heading, pitch -90 + a small stabilisation residual
  (|N(0, 0.3 deg)|, never below -90), roll N(0, 0.05 deg), written (and used for rendering)
  with DJI's two decimals. Both photos are exposed at the same instant (UTCAtExposure).
- The true thermal camera sits on the gimbal with the scene's misalignment (extrinsic_yaw_deg,
  extrinsic_offset_px) relative to the rig's nominal mount, as for the POS flights; the XMP
  does not know it (as on a real drone); the RGB camera sits at the rig's nominal mount.
- Thermal frames are 8-bit AGC JPEGs (WhiteHot grey, as the R-JPEG's preview image): the
  non-radiometric path (thermal_format: auto), readable without the optional AGPL DJI decoder.
  agc="frame": each frame stretched between its own 0.5 / 99.5 percentiles (DJI's default
  look); agc="flight": one range for the whole flight. No radiometric APP3 data is written.
- EXIF Make is "levee_inspect-sim" (model "M3T (simulated)"), not "DJI": these are not DJI files,
  and a DJI-made *_T.JPG without its raw segments is refused by the thermal reader.
- No GNSS error: the positions are exact (a real non-RTK M3T is off by metres; docs/ingest.md).
truth/: hazards.geojson, masks/, cold_masks/, targets/, ignore/, labels.csv, dsm/dtm, extrinsics.yaml
as the POS writer writes them, and frames.csv with the true poses (imu_* = the gimbal position,
roll/pitch/yaw = the gimbal's virtual nadir body, see levee_inspect.io.dji_xmp, gimbal_* and
flight_* = the angles written, cam_* / rgb_cam_* = the true camera centres).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

from levee_inspect.synth.writer import exif_dms

RIG_NAME = "dji_m3t"
MAKE = "levee_inspect-sim"
MODEL = "M3T (simulated)"

_CTX: dict = {}


def load_dji_rig() -> dict:
    from levee_inspect.paths import rigs_dir
    from levee_inspect.yamlio import read_mapping

    return read_mapping(rigs_dir() / f"{RIG_NAME}.yaml", what="rig file")


def _exif(t_utc: dt.datetime, lat: float, lon: float, alt: float, width: int, height: int, focal_mm: float,
          focal_35: int) -> bytes:
    import piexif


    ds = t_utc.strftime("%Y:%m:%d %H:%M:%S")
    sub = f"{t_utc.microsecond // 1000:03d}"
    return piexif.dump({
        "0th": {piexif.ImageIFD.Make: MAKE.encode(), piexif.ImageIFD.Model: MODEL.encode(),
                piexif.ImageIFD.DateTime: ds.encode()},
        "Exif": {piexif.ExifIFD.DateTimeOriginal: ds.encode(), piexif.ExifIFD.SubSecTimeOriginal: sub.encode(),
                 piexif.ExifIFD.OffsetTimeOriginal: b"+00:00",
                 piexif.ExifIFD.FocalLength: (int(round(focal_mm * 100)), 100),
                 piexif.ExifIFD.FocalLengthIn35mmFilm: int(focal_35),
                 piexif.ExifIFD.PixelXDimension: int(width), piexif.ExifIFD.PixelYDimension: int(height)},
        "GPS": {piexif.GPSIFD.GPSVersionID: (2, 3, 0, 0),
                piexif.GPSIFD.GPSLatitudeRef: b"N" if lat >= 0 else b"S", piexif.GPSIFD.GPSLatitude: exif_dms(lat, 1_000_000),
                piexif.GPSIFD.GPSLongitudeRef: b"E" if lon >= 0 else b"W", piexif.GPSIFD.GPSLongitude: exif_dms(lon, 1_000_000),
                piexif.GPSIFD.GPSAltitudeRef: 0 if alt >= 0 else 1,
                piexif.GPSIFD.GPSAltitude: (int(round(abs(alt) * 1000)), 1000), piexif.GPSIFD.GPSMapDatum: b"WGS-84"},
    })


def _jpeg_with_meta(img: np.ndarray, exif: bytes, xmp: bytes, quality: int) -> bytes:
    import piexif

    from levee_inspect.io.dji_xmp import XMP_HEADER, insert_app1

    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    o = io.BytesIO()
    piexif.insert(exif, buf.tobytes(), o)
    return insert_app1(o.getvalue(), XMP_HEADER + xmp)


def agc_8bit(temp_c: np.ndarray, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """(H, W) uint8 WhiteHot grey levels: linear between lo and hi (default: the frame's 0.5 / 99.5
    percentiles), clipped."""
    if lo is None or hi is None:
        lo, hi = (float(v) for v in np.percentile(temp_c, [0.5, 99.5]))
    g = (temp_c.astype(np.float64) - lo) / max(hi - lo, 1e-3) * 255.0
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def _shot(k: int):
    """Everything about shot k that both photos share: time, position, angles."""
    from levee_inspect.io.dji_xmp import camera_pose_from_gimbal

    c = _CTX
    fl, cfg = c["flight"], c["cfg"]
    t = float(fl.th_exposure_t_s[k])
    xyz, r, p, y = fl.true_state(t)
    rng = np.random.default_rng([cfg.seed, 20, k])
    g_roll = round(float(rng.normal(0.0, 0.05)), 2)
    g_pitch = round(-90.0 + abs(float(rng.normal(0.0, 0.3))), 2)
    g_yaw = round(((float(y[0]) + 180.0) % 360.0) - 180.0, 2)
    tpose = camera_pose_from_gimbal(xyz[0], g_roll, g_pitch, g_yaw, c["m_th"])
    rpose = camera_pose_from_gimbal(xyz[0], g_roll, g_pitch, g_yaw, c["m_rgb"])
    return t, xyz[0], (float(r[0]), float(p[0]), float(y[0])), (g_roll, g_pitch, g_yaw), tpose, rpose


def _xmp_for(k: int, image_source: str) -> bytes:
    from levee_inspect.io.dji_xmp import dji_xmp_packet, xmp_tags_for
    from levee_inspect.synth.flight import utc_from_gps

    c = _CTX
    t, xyz, frpy, grpy, _, _ = c["shots"][k]
    lat, lon = c["latlon"][k]
    z = float(xyz[2])
    dt_ = 0.05
    a, _, _, _ = c["flight"].true_state(t - dt_)
    b, _, _, _ = c["flight"].true_state(t + dt_)
    v = (b[0] - a[0]) / (2 * dt_)  # ENU
    tags = xmp_tags_for(lat, lon, z, z - c["takeoff_h"], grpy, (frpy[0], frpy[1], ((frpy[2] + 180) % 360) - 180),
                        (v[1], v[0], -v[2]), utc_from_gps(c["flight"].gps_week, t), image_source)
    return dji_xmp_packet(tags, make=MAKE, model=MODEL)


def _thermal_job(k: int):
    from levee_inspect.synth.labels import frame_labels
    from levee_inspect.synth.thermal import render_thermal

    c = _CTX
    fl, w, th, out = c["flight"], c["world"], c["th"], c["out"]
    t, xyz, _, _, tpose, _ = c["shots"][k]
    rng = np.random.default_rng([c["cfg"].seed, 1, k])
    speed = float(np.interp(t, fl.t_s, fl.speed_mps))
    temp_c, s = render_thermal(w, th, tpose, rng, fpn=c["fpn"], speed_mps=speed, step=2, frame_index=k)
    haz, cold = w.visible_masks(s, (th.height, th.width))
    target, ignore, records = frame_labels(w, s, temp_c, c["cfg"].netd_mk)
    name = c["th_names"][k]
    stem = name[:-4]
    lo, hi = c["agc_range"] if c["agc_range"] is not None else (None, None)
    grey = agc_8bit(temp_c, lo, hi)
    from levee_inspect.synth.flight import utc_from_gps

    lat, lon = c["latlon"][k]
    exif = _exif(utc_from_gps(fl.gps_week, t), lat, lon, float(xyz[2]), th.width, th.height, c["th_focal_mm"], 40)
    data = _jpeg_with_meta(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), exif, _xmp_for(k, "InfraredCamera"), 95)
    (out / "thermal" / name).write_bytes(data)
    for sub, img in (("masks", haz), ("cold_masks", cold), ("targets", target), ("ignore", ignore)):
        cv2.imwrite(str(out / "truth" / sub / f"{stem}.png"), img)
    return k, tpose, records, int((target > 0).sum()), int((ignore > 0).sum()), float(temp_c.min()), float(temp_c.max())


def _rgb_job(k: int):
    from levee_inspect.synth.flight import utc_from_gps
    from levee_inspect.synth.rgb import render_rgb

    c = _CTX
    fl, w, out, rgb = c["flight"], c["world"], c["out"], c["rgb"]
    t, xyz, _, _, _, rpose = c["shots"][k]
    bgr = render_rgb(w, rgb, rpose, np.random.default_rng([c["cfg"].seed, 2, k]), grid_step=16)
    lat, lon = c["latlon"][k]
    exif = _exif(utc_from_gps(fl.gps_week, t), lat, lon, float(xyz[2]), rgb.width, rgb.height, c["rgb_focal_mm"], 24)
    (out / "rgb" / c["rgb_names"][k]).write_bytes(_jpeg_with_meta(bgr, exif, _xmp_for(k, "WideCamera"), 90))
    return k


def write_dji_flight(cfg, out_dir: str | Path, workers: int = 1, log=print, agc: str = "frame") -> dict:
    """Simulate cfg (a SceneConfig) into OUT as a DJI M3T flight folder (see the module doc)."""
    from pyproj import Transformer

    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.pose import Mounting
    from levee_inspect.synth.flight import simulate_flight, utc_from_gps
    from levee_inspect.synth.world import World
    from levee_inspect.synth.writer import (
        _camera_sensor,
        _map,
        _write_labels,
        _write_truth,
        true_thermal_mounting,
    )

    if agc not in ("frame", "flight"):
        raise ValueError(f"agc must be 'frame' or 'flight', got {agc!r}")
    out = Path(out_dir)
    for sub in ("thermal", "rgb", "truth/masks", "truth/cold_masks", "truth/targets", "truth/ignore"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    world = World.build(cfg, rng=np.random.default_rng([cfg.seed, 10]))
    flight = simulate_flight(cfg, world, np.random.default_rng([cfg.seed, 11]))
    rig = load_dji_rig()
    th = CameraModel.from_dict(rig["thermal"])
    rgb_full = CameraModel.from_dict(rig["rgb"])
    rgb = rgb_full if cfg.rgb_scale == 1.0 else rgb_full.scaled(cfg.rgb_scale)
    m_th = true_thermal_mounting(cfg, rig)
    m_th_nom = Mounting.from_dict(rig["thermal"].get("mounting"))
    m_rgb = Mounting.from_dict(rig["rgb"].get("mounting"))
    to_wgs = Transformer.from_crs(cfg.crs, "EPSG:4326", always_xy=True)
    ox, oy = world.origin_xy
    K = len(flight.th_exposure_t_s)
    _CTX.clear()
    _CTX.update(flight=flight, world=world, th=th, rgb=rgb, m_th=m_th, m_rgb=m_rgb, cfg=cfg, out=out,
                fpn=_camera_sensor(cfg, th), th_focal_mm=float(rig["thermal"]["focal_mm"]),
                rgb_focal_mm=float(rig["rgb"]["focal_mm"]))
    shots = [_shot(k) for k in range(K)]
    xyz0 = shots[0][1]
    # the drone took off from the ground under its first photo
    takeoff_h = float(world.levee.dtm_z(np.array([xyz0[0]]), np.array([xyz0[1]]))[0])
    names = []
    for k in range(K):
        stamp = utc_from_gps(flight.gps_week, shots[k][0]).strftime("%Y%m%d%H%M%S")
        names.append(f"DJI_{stamp}_{k + 1:04d}")
    lon, lat = to_wgs.transform(np.array([s[1][0] + ox for s in shots]), np.array([s[1][1] + oy for s in shots]))
    _CTX.update(shots=shots, takeoff_h=takeoff_h, latlon=list(zip(lat, lon, strict=True)),
                th_names=[f"{n}_T.JPG" for n in names], rgb_names=[f"{n}_W.JPG" for n in names], agc_range=None)
    if agc == "flight":
        # one AGC range for the flight: from a quick coarse render of every frame
        from levee_inspect.synth.thermal import render_thermal

        lo, hi = np.inf, -np.inf
        for k in range(K):
            tc, _ = render_thermal(world, th.scaled(0.25), shots[k][4], np.random.default_rng([cfg.seed, 21, k]),
                                   sensor=False)
            a, b = np.percentile(tc, [0.5, 99.5])
            lo, hi = min(lo, float(a)), max(hi, float(b))
        _CTX["agc_range"] = (lo, hi)
    timings = {"world_s": time.perf_counter() - t0}

    t1 = time.perf_counter()
    res = list(_map(_thermal_job, list(range(K)), workers))
    poses = {r[0]: r[1] for r in res}
    _write_labels(out, cfg, _CTX["th_names"], [r[:5] for r in res])
    timings["thermal_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    for _ in _map(_rgb_job, list(range(K)), workers):
        pass
    timings["rgb_s"] = time.perf_counter() - t2

    fy = {"rig": RIG_NAME, "crs": cfg.crs, "time_system": "gps", "thermal_format": "auto",
          "name": f"simulated DJI M3T flight (seed {cfg.seed})",
          "notes": "DJI layout: no POS, no trigger log, no LiDAR; poses in each photo's XMP / EXIF GPS"}
    if cfg.rgb_scale != 1.0:
        fy["overrides"] = {"rgb": {"width": rgb.width, "height": rgb.height,
                                   "pixel_um": round(rgb.pixel_size_m * 1e6, 6)}}
    (out / "flight.yaml").write_text(yaml.safe_dump(fy, sort_keys=False))

    # truth: hazards, DSM / DTM and extrinsics as the POS writer writes them ...
    _write_truth(out, cfg, world, flight, th, rgb, rgb_full, m_th, m_th_nom, m_rgb, poses, _CTX["th_names"],
                 [""] * len(flight.rgb_t_s), to_wgs, None)
    ext_p = out / "truth" / "extrinsics.yaml"
    ext = yaml.safe_load(ext_p.read_text())
    ext.update(delta_t_std_s=0.0, note=ext["note"] + "; DJI layout: both cameras on one gimbal, exposed together")
    ext_p.write_text(yaml.safe_dump(ext, sort_keys=False))
    # ... and the frames with the poses the XMP carry
    _write_frames_csv(out, shots, _CTX["th_names"], _CTX["rgb_names"], lat, lon, takeoff_h, (ox, oy), flight.gps_week,
                      {r[0]: r[5:7] for r in res}, rgb)
    timings["total_s"] = time.perf_counter() - t0
    return {"thermal_frames": K, "rgb_frames": K, "takeoff_h_m": round(takeoff_h, 3), "agc": agc,
            **{k: round(v, 2) for k, v in timings.items()}}


def _write_frames_csv(out, shots, th_names, rgb_names, lat, lon, takeoff_h, origin, gps_week, t_range, rgb) -> None:
    from levee_inspect.geometry.pose import R_ENU_NED, rpy_from_r_ned_body
    from levee_inspect.io.dji_xmp import gimbal_body_rotation
    from levee_inspect.synth.flight import utc_from_gps

    ox, oy = origin
    cols = ["file", "rgb_file", "t_utc", "t_posix_s", "imu_x_m", "imu_y_m", "imu_z_m", "roll_deg", "pitch_deg",
            "yaw_deg", "gimbal_roll_deg", "gimbal_pitch_deg", "gimbal_yaw_deg", "flight_roll_deg", "flight_pitch_deg",
            "flight_yaw_deg", "lat_deg", "lon_deg", "abs_alt_m", "rel_alt_m", "cam_x_m", "cam_y_m", "cam_z_m",
            "rgb_cam_x_m", "rgb_cam_y_m", "rgb_cam_z_m", "t_min_c", "t_max_c"]
    with open(out / "truth" / "frames.csv", "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(cols)
        for k, (t, xyz, frpy, grpy, tpose, rpose) in enumerate(shots):
            vr, vp, vy = rpy_from_r_ned_body(R_ENU_NED.T @ gimbal_body_rotation(*grpy))
            tu = utc_from_gps(gps_week, t).replace(tzinfo=dt.timezone.utc)
            c, rc = tpose.center_w, rpose.center_w
            tmin, tmax = t_range.get(k, (np.nan, np.nan))
            wr.writerow([th_names[k], rgb_names[k], tu.isoformat(), f"{tu.timestamp():.6f}", f"{xyz[0] + ox:.4f}",
                         f"{xyz[1] + oy:.4f}", f"{xyz[2]:.4f}", f"{vr:.6f}", f"{vp:.6f}", f"{vy:.6f}",
                         *(f"{a:.2f}" for a in grpy), *(f"{a:.4f}" for a in frpy), f"{lat[k]:.10f}", f"{lon[k]:.10f}",
                         f"{xyz[2]:.4f}", f"{xyz[2] - takeoff_h:.4f}", f"{c[0] + ox:.4f}", f"{c[1] + oy:.4f}",
                         f"{c[2]:.4f}", f"{rc[0] + ox:.4f}", f"{rc[1] + oy:.4f}", f"{rc[2]:.4f}", f"{tmin:.3f}",
                         f"{tmax:.3f}"])


def main(argv=None) -> int:
    import argparse

    from levee_inspect.synth.scene import load_scene

    ap = argparse.ArgumentParser(prog="python -m levee_inspect.synth.writer_dji",
                                 description="Simulate SCENE.yaml into OUT as a DJI M3T flight folder.")
    ap.add_argument("scene")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--agc", choices=("frame", "flight"), default="frame")
    a = ap.parse_args(argv)
    info = write_dji_flight(load_scene(a.scene, seed=a.seed), a.out, workers=a.workers, agc=a.agc)
    print(" ".join(f"{k}={v}" for k, v in info.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
