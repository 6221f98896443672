"""Registration and time-offset compensation against the simulator's truth (issue 5).

Usage: python benchmarks/eval_alignment.py RUN_DIR FLIGHT_DIR [--cache-dir C] [--scene SCENE.yaml] [--json]

RUN_DIR is the --out folder of a `levee-inspect run` (it reads run.json for the cache keys of
ingest, lidar and extrinsics). For every thermal frame the true thermal->RGB pixel map is built
from the truth (true exposure-time pose of the thermal camera with its TRUE boresight, truth/frames.csv;
the RGB pose at its trigger; the truth DSM, a ray cast per pixel, no plane) and compared with the
pipeline's map H_i for each time-offset mode (none / eq4 / pos: the calibrated H shifted; pose: each
frame's own POS poses with the calibrated boresight, when extrinsics.json has one, fitted as a homography
through the DSM; raycast: the same poses, a ray per node of a grid through the DSM, bilinear between nodes). Errors are in thermal
pixels, at the frame centre and as the mean of the four corners, separately for NUC-delayed and normal
frames.

The RGB pose of the truth: truth/ holds the true state at each THERMAL exposure only. With --scene (the
scene file the flight was simulated from, e.g. configs/scenes/sample.yaml for sample_data/) the
simulator's trajectory is rebuilt (read only; checked against truth/frames.csv to 2 mm and 0.001 deg)
and the true RGB pose at t_RGB is used; without it, the POS-interpolated RGB pose of the ingest stage
stands in (the pre-2026-12-21 definition), which carries the POS error (2-4 cm, 0.03-0.09 deg on the
sample flight: about 1.3 thermal px at the centre) into the "truth".

Also reported: the relief parallax (how far the horizontal plane through the ground under the centre is from
the ray cast at the corners), the POS floor (the per-frame map from the POS poses with the TRUE boresight:
no method that predicts the map from the POS can beat it), the true attitude change of the thermal
camera relative to the RGB camera over delta_t, and the extrinsic errors: the calibrated H brought to
delta_t = 0 against truth/extrinsics.yaml (mean of the four corners, and the centre), and the fitted
boresight against the true one.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
import yaml


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("flight_dir")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--scene", default=None, help="the scene YAML the flight was simulated from: the truth then "
                                                  "uses the true RGB pose (rebuilt by the simulator, read only)")
    ap.add_argument("--raycast-step", type=int, default=8, help="node spacing of the raycast mode's map (thermal px; "
                                                                  "align.raycast_step_px)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = evaluate(Path(a.run_dir), Path(a.flight_dir), a.cache_dir, a.scene, a.raycast_step)
    if not a.json:
        print(f"truth RGB pose: {res['truth_rgb_pose']}")
        def errs(r):
            return (f"centre err NUC {r['centre_nuc_median_px']:.2f} px, normal {r['centre_normal_median_px']:.2f} px; "
                    f"corners NUC {r['corners_nuc_median_px']:.2f}, normal {r['corners_normal_median_px']:.2f}")

        for mode, r in res["modes"].items():
            print(f"{mode:5s} {errs(r)}")
        print(f"POS floor (POS poses + TRUE boresight, ray cast): {errs(res['pos_floor'])}")
        rp = res["relief_parallax_px"]
        print(f"relief parallax (plane at the centre ground vs ray cast, true poses), corners: NUC {rp['corners_nuc_median_px']:.2f}, "
              f"normal {rp['corners_normal_median_px']:.2f} px")
        if res.get("true_relative_rotation_px") is not None:
            print(f"true attitude change thermal vs RGB over delta_t: median {res['true_relative_rotation_px']:.2f} "
                  f"thermal px; truth POS vs true RGB pose at the centre: {res['truth_pos_vs_true_centre_px']:.2f} px")
        print(f"extrinsic corner error vs truth: {res['extrinsic_corner_err_px']:.2f} thermal px, centre "
              f"{res['extrinsic_centre_err_px']:.2f} px ({res['extrinsics_method']})")
        if res.get("boresight") is not None:
            b = res["boresight"]
            print(f"fitted boresight {[round(v, 3) for v in b['fitted_deg']]} vs true "
                  f"{[round(v, 3) for v in b['true_deg']]} deg; its H at the reference geometry: corners "
                  f"{b['corner_err_px']:.2f}, centre {b['centre_err_px']:.2f} px")
        le = res["lidar_ground_err_px"]
        print(f"LiDAR image ground error (median over frames, mean of centre + corners): ortho {le['ortho']:.2f} px, "
              f"direct {le['direct']:.2f} px")
    print(json.dumps(res))
    return 0


def _cache_entry(cache_root: Path, stage: str, key: str) -> Path:
    return cache_root / "objects" / stage / key[:2] / key


def true_rgb_poses(scene_path: str, truth_rows: list[dict], rgb_mount) -> dict:
    """{thermal file stem: CameraPose of the RGB camera at its trigger, TRUE state}, from the simulator's
    trajectory rebuilt from the scene file (the writer's seeds), checked against truth/frames.csv."""
    from levee_inspect.geometry.pose import CameraPose
    from levee_inspect.synth.flight import simulate_flight
    from levee_inspect.synth.scene import load_scene
    from levee_inspect.synth.world import World

    cfg = load_scene(scene_path)
    world = World.build(cfg, rng=np.random.default_rng([cfg.seed, 10]))
    flight = simulate_flight(cfg, world, np.random.default_rng([cfg.seed, 11]))
    ox, oy = world.origin_xy
    out, worst_m, worst_deg = {}, 0.0, 0.0
    for t in truth_rows:
        xyz, r, p, y = flight.true_state(float(t["t_exposure_true_s"]))
        worst_m = max(worst_m, float(np.abs(xyz[0] + [ox, oy, 0.0] - [float(t["imu_x_m"]), float(t["imu_y_m"]),
                                                                        float(t["imu_z_m"])]).max()))
        dy = (float(y[0]) - float(t["yaw_deg"]) + 180.0) % 360.0 - 180.0
        worst_deg = max(worst_deg, abs(float(r[0]) - float(t["roll_deg"])), abs(float(p[0]) - float(t["pitch_deg"])),
                        abs(dy))
        xyz, r, p, y = flight.true_state(float(t["t_rgb_s"]))
        out[Path(t["file"]).stem] = CameraPose.from_pos(xyz[0] + [ox, oy, 0.0], float(r[0]), float(p[0]), float(y[0]),
                                                        rgb_mount)
    if worst_m > 2e-3 or worst_deg > 1e-3:
        raise SystemExit(f"{scene_path}: this scene does not reproduce truth/frames.csv (max difference {worst_m:.3f} m, "
                         f"{worst_deg:.4f} deg); pass the scene file the flight was simulated from")
    return out


def evaluate(run_dir: Path, flight_dir: Path, cache_dir: str | None = None, scene: str | None = None,
             raycast_step: int = 8) -> dict:
    from levee_inspect.geometry.alignment import (
        apply_h,
        frame_homography,
        ground_homography,
        time_offset_shift_px,
    )
    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.georef import ground_points
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.geometry.timeoffset import pose_homography, raycast_map, with_boresight
    from levee_inspect.io.artifacts.lidar import read_rasters

    rec = json.loads((run_dir / "run.json").read_text())
    cache_root = Path(cache_dir) if cache_dir else None
    if cache_root is None:
        from levee_inspect.cache import default_cache_dir

        cache_root = default_cache_dir()
    st = rec["stages"]
    ing = _cache_entry(cache_root, "ingest", st["ingest"]["key"])
    ext = json.loads((_cache_entry(cache_root, "extrinsics", st["extrinsics"]["key"]) / "extrinsics.json").read_text())
    pipe_dsm = read_rasters(_cache_entry(cache_root, "lidar", st["lidar"]["key"]))["dsm_m"]
    rows = {r["stem"]: r for r in json.loads((ing / "frames.json").read_text())}
    info = json.loads((ing / "flight.json").read_text())
    cam_t = CameraModel.from_dict(info["thermal_cam"])
    cam_r = CameraModel.from_dict(info["rgb_cam"])
    truth = flight_dir / "truth"
    text = yaml.safe_load((truth / "extrinsics.yaml").read_text())
    dj = json.loads((truth / "dsm.json").read_text())
    dsm = Raster(np.load(truth / "dsm.npy"), dj["x0_m"] - dj["res_m"] / 2, dj["y0_m"] + dj["res_m"] / 2, dj["res_m"])
    nominal = Mounting.from_dict(info["thermal_mount"])
    rgb_mount = Mounting.from_dict(info.get("rgb_mount"))
    mount = Mounting(tuple(info["thermal_mount"]["lever_arm_m"]), tuple(text["thermal_boresight_true_deg"]))
    with open(truth / "frames.csv", newline="") as fh:
        truth_rows = [t for t in csv.DictReader(fh) if Path(t["file"]).stem in rows]
    rgb_true = true_rgb_poses(scene, truth_rows, rgb_mount) if scene else None
    boresight = ext.get("thermal_boresight_deg")

    w, h = cam_t.width, cam_t.height
    pts = np.array([[cam_t.cx, cam_t.cy], [0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], dtype=float)
    g_ratio = (cam_r.pixel_size_m / cam_r.focal_m) / (cam_t.pixel_size_m / cam_t.focal_m)
    H_cal = np.asarray(ext["H_thermal_to_rgb"])
    names = ("none", "eq4", "pos") + (("pose", "raycast") if boresight is not None else ())
    per = {m: {"nuc_c": [], "nor_c": [], "nuc_k": [], "nor_k": []} for m in names + ("floor", "relief")}
    lid = {"ortho": [], "direct": []}
    rel_rot, truth_diff = [], []

    def add(key, nuc, e):
        per[key]["nuc_c" if nuc else "nor_c"].append(float(e[0]))
        per[key]["nuc_k" if nuc else "nor_k"].append(float(e[1:].mean()))

    for t in truth_rows:
        stem = Path(t["file"]).stem
        row = rows[stem]
        pose_true = CameraPose.from_pos(np.array([float(t["imu_x_m"]), float(t["imu_y_m"]), float(t["imu_z_m"])]),
                                        float(t["roll_deg"]), float(t["pitch_deg"]), float(t["yaw_deg"]), mount)
        pose_r_pos = CameraPose(np.asarray(row["rgb_center_w"]), np.asarray(row["rgb_R_wc"]))
        pose_r = rgb_true[stem] if rgb_true is not None else pose_r_pos
        gp = ground_points(cam_t, pose_true, pts, dsm)
        q_true, _ = cam_r.project(pose_r.world_to_cam(gp))
        if rgb_true is not None:
            q_pos, _ = cam_r.project(pose_r_pos.world_to_cam(gp))
            truth_diff.append(float(np.linalg.norm(q_pos[0] - q_true[0]) / g_ratio))
            # attitude of the thermal camera relative to the RGB camera, true at t_TIR vs at t_RGB
            R_rel = pose_r.R_wc.T @ pose_true.R_wc
            R_rel0 = rgb_mount.r_body_cam().T @ mount.r_body_cam()
            c = np.clip((np.trace(R_rel0.T @ R_rel) - 1.0) / 2.0, -1.0, 1.0)
            rel_rot.append(float(np.arccos(c)) * cam_t.fx)
        agl = float(pose_true.center_w[2] - gp[0, 2])
        gsd = cam_t.gsd_m(agl)
        nuc = t["nuc_delayed"] == "1"
        err = lambda q, qt=q_true: np.linalg.norm(q - qt, axis=1) / g_ratio  # noqa: E731
        # LiDAR image geometry: which ground point each pixel samples, ortho (through H_i and
        # the RGB camera, the paper) vs direct (the thermal pose at t_TIR, nominal mount)
        s_pos = time_offset_shift_px("pos", row["delta_t_s"], ext["delta_t_std_s"], row["speed_mps"],
                                     row["yaw_deg"], row["velocity_w"], row["R_wc"], gsd)
        g_ortho = ground_points(cam_r, pose_r_pos, apply_h(frame_homography(H_cal, s_pos), pts), dsm)
        pose_nom = CameraPose(np.asarray(row["center_w"]), np.asarray(row["R_wc"]))
        g_direct = ground_points(cam_t, pose_nom, pts, dsm)
        lid["ortho"].append(float(np.linalg.norm(g_ortho[:, :2] - gp[:, :2], axis=1).mean() / gsd))
        lid["direct"].append(float(np.linalg.norm(g_direct[:, :2] - gp[:, :2], axis=1).mean() / gsd))
        for mode in names:
            if mode == "raycast":
                pmap = raycast_map(cam_t, with_boresight(pose_nom, nominal, boresight), cam_r, pose_r_pos, pipe_dsm,
                                   step_px=raycast_step)
                add(mode, nuc, err(pmap.at(pts)))
                continue
            if mode == "pose":
                Hi = pose_homography(cam_t, with_boresight(pose_nom, nominal, boresight), cam_r, pose_r_pos, pipe_dsm)
            else:
                s = time_offset_shift_px(mode, row["delta_t_s"], ext["delta_t_std_s"], row["speed_mps"],
                                         row["yaw_deg"], row["velocity_w"], row["R_wc"], gsd)
                Hi = frame_homography(H_cal, s)
            add(mode, nuc, err(apply_h(Hi, pts)))
        # the floor: the POS poses with the TRUE boresight, ray cast through the truth DSM
        pose_f = with_boresight(pose_nom, nominal, text["thermal_boresight_true_deg"])
        q_f, _ = cam_r.project(pose_r_pos.world_to_cam(ground_points(cam_t, pose_f, pts, dsm)))
        add("floor", nuc, err(q_f))
        # relief parallax: the plane through the truth ground under the centre, true poses
        add("relief", nuc, err(apply_h(ground_homography(cam_t, pose_true, cam_r, pose_r, float(gp[0, 2])), pts)))
    med = lambda v: float(np.median(v)) if v else float("nan")  # noqa: E731
    summ = {m: {"centre_nuc_median_px": med(v["nuc_c"]), "centre_normal_median_px": med(v["nor_c"]),
                "corners_nuc_median_px": med(v["nuc_k"]), "corners_normal_median_px": med(v["nor_k"]),
                "n_nuc": len(v["nuc_c"]), "n_normal": len(v["nor_c"])} for m, v in per.items()}
    out = {"modes": {m: summ[m] for m in names}, "pos_floor": summ["floor"], "relief_parallax_px": summ["relief"],
           "truth_rgb_pose": "simulator (true pose at t_RGB)" if rgb_true is not None else "POS (ingest)",
           "true_relative_rotation_px": med(rel_rot) if rel_rot else None,
           "truth_pos_vs_true_centre_px": med(truth_diff) if truth_diff else None,
           "lidar_ground_err_px": {k: med(v) for k, v in lid.items()}, "extrinsics_method": ext["method"],
           "delta_t_std_s": ext["delta_t_std_s"], "delta_t_std_true_s": text["delta_t_std_s"]}
    out.update(extrinsic_errors(ext, rows, info, truth))
    return out


def extrinsic_errors(ext: dict, rows: dict, info: dict, truth: Path, agl_m: float | None = None) -> dict:
    """The extrinsics of extrinsics.json (ext) against truth/extrinsics.yaml, in thermal px: the calibrated H
    brought to delta_t = 0 (the mid frame's velocity, the truth's reference altitude) at the four corners (mean)
    and the centre; and, when ext has a fitted boresight, that boresight's own map at the truth's reference
    geometry (level, flat, ref altitude, no delta_t). rows: {stem: frame row}, info: flight.json.
    agl_m: the flight's height above ground when it is not the reference altitude (a 40 m flight): the
    calibrated H is then compared with the true mount's map at that height (level, flat, from the true
    boresight) and delta_t is undone at that height's GSD, since both the lever-arm parallax and the
    delta_t shift in px scale with 1 / height."""
    from levee_inspect.geometry.alignment import (
        apply_h,
        frame_homography,
        ground_homography,
        time_offset_shift_px,
    )
    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.imaging.geometric_checks import corner_error_px

    text = yaml.safe_load((truth / "extrinsics.yaml").read_text())
    cam_t = CameraModel.from_dict(info["thermal_cam"])
    cam_r = CameraModel.from_dict(info["rgb_cam"])
    w, h = cam_t.width, cam_t.height
    mid = rows[sorted(rows)[len(rows) // 2]]
    gsd_ref = cam_t.gsd_m(float(agl_m if agl_m is not None else text["ref_altitude_m"]))
    s0 = time_offset_shift_px("pos", 0.0, ext["delta_t_std_s"], mid["speed_mps"], mid["yaw_deg"], mid["velocity_w"],
                              mid["R_wc"], gsd_ref)
    H0 = frame_homography(np.asarray(ext["H_thermal_to_rgb"]), s0)
    written = text.get("rgb_size_written")
    full = written is None or int(written[0]) == 6252
    H_true = np.asarray(text["H_thermal_to_rgb" if full or cam_r.width == 6252 else "H_thermal_to_rgb_written_size"])
    nominal = Mounting.from_dict(info["thermal_mount"])
    rgb_mount = Mounting.from_dict(info.get("rgb_mount"))

    def level_map(boresight_deg, h_m: float) -> np.ndarray:  # level flight over flat ground h_m below, no delta_t
        imu = np.array([0.0, 0.0, float(h_m)])
        p_t = CameraPose.from_pos(imu, 0.0, 0.0, 0.0, Mounting(nominal.lever_arm_m, tuple(boresight_deg)))
        return ground_homography(cam_t, p_t, cam_r, CameraPose.from_pos(imu, 0.0, 0.0, 0.0, rgb_mount), 0.0)

    H_true_b = H_true
    if agl_m is not None:
        H_true = level_map(text["thermal_boresight_true_deg"], agl_m)
    centre = np.array([[cam_t.cx, cam_t.cy]])
    centre_err = lambda H, Ht=H_true: float(np.linalg.norm(apply_h(np.linalg.inv(Ht) @ H, centre) - centre))  # noqa: E731
    # corner_error_px measures in thermal px through H_true^-1
    out = {"extrinsic_corner_err_px": float(corner_error_px(H0, H_true, w, h)), "extrinsic_centre_err_px": centre_err(H0),
           "boresight": None}
    boresight = ext.get("thermal_boresight_deg")
    if boresight is not None:
        H_b = level_map(boresight, float(text["ref_altitude_m"]))
        out["boresight"] = {"fitted_deg": [float(v) for v in boresight],
                            "true_deg": [float(v) for v in text["thermal_boresight_true_deg"]],
                            "corner_err_px": float(corner_error_px(H_b, H_true_b, w, h)),
                            "centre_err_px": centre_err(H_b, H_true_b)}
    return out


if __name__ == "__main__":
    sys.exit(main())
