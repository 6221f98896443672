"""Where the fitted boresight's error comes from (issue 17): the extrinsics stage's boresight fit
(imaging.calibration.fit_boresight) replayed on the same pairs with the TRUE thermal->RGB correspondences
(a ray per point of a 64 px grid through the truth DSM, true thermal pose and boresight, true RGB pose at
its trigger), once through the POS poses of the frame table (as the stage does) and once through the true
poses.

    python benchmarks/boresight_truth_fit.py RUN_DIR FLIGHT_DIR CACHE_DIR SCENE.yaml

RUN_DIR: a `levee-inspect run ... --set extrinsics.boresight=true` (e.g. -c configs/raycast.yaml) with its
--cache-dir CACHE_DIR; SCENE.yaml the scene it was simulated from. Prints the boresights (deg) and a JSON line.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    from eval_alignment import _cache_entry, true_rgb_poses

    from levee_inspect.geometry.camera import CameraModel
    from levee_inspect.geometry.georef import ground_points
    from levee_inspect.geometry.pose import CameraPose, Mounting
    from levee_inspect.geometry.rasters import Raster
    from levee_inspect.imaging.calibration import fit_boresight

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 4:
        print(__doc__)
        return 2
    run, flight, cache, scene = Path(args[0]), Path(args[1]), Path(args[2]), args[3]
    st = json.loads((run / "run.json").read_text())["stages"]
    ing = _cache_entry(cache, "ingest", st["ingest"]["key"])
    lid = _cache_entry(cache, "lidar", st["lidar"]["key"])
    ext = json.loads((_cache_entry(cache, "extrinsics", st["extrinsics"]["key"]) / "extrinsics.json").read_text())
    rows = {r["stem"]: r for r in json.loads((ing / "frames.json").read_text())}
    info = json.loads((ing / "flight.json").read_text())
    cam_t, cam_r = CameraModel.from_dict(info["thermal_cam"]), CameraModel.from_dict(info["rgb_cam"])
    truth = flight / "truth"
    text = yaml.safe_load((truth / "extrinsics.yaml").read_text())
    dj = json.loads((truth / "dsm.json").read_text())
    dsm = Raster(np.load(truth / "dsm.npy"), dj["x0_m"] - dj["res_m"] / 2, dj["y0_m"] + dj["res_m"] / 2, dj["res_m"])
    nominal = Mounting.from_dict(info["thermal_mount"])
    mount = Mounting(tuple(info["thermal_mount"]["lever_arm_m"]), tuple(text["thermal_boresight_true_deg"]))
    with open(truth / "frames.csv", newline="") as fh:
        trs = {Path(t["file"]).stem: t for t in csv.DictReader(fh)}
    stems = [p["frame"] for p in ext["pairs"] if p["ok"]]
    rgb_true = true_rgb_poses(scene, [trs[s] for s in stems], Mounting.from_dict(info.get("rgb_mount")))
    grid = np.mgrid[0:cam_t.width:64, 0:cam_t.height:64].reshape(2, -1).T.astype(np.float64)
    out = {"true_deg": text["thermal_boresight_true_deg"], "pipeline_deg": ext["boresight_fit"]["boresight_deg"],
           "pairs": len(stems)}
    for name, own_poses in (("truth_points_pos_poses_deg", False), ("truth_points_true_poses_deg", True)):
        samples = []
        for s in stems:
            t = trs[s]
            imu = np.array([float(t["imu_x_m"]), float(t["imu_y_m"]), float(t["imu_z_m"])])
            att = (float(t["roll_deg"]), float(t["pitch_deg"]), float(t["yaw_deg"]))
            q, _ = cam_r.project(rgb_true[s].world_to_cam(ground_points(cam_t, CameraPose.from_pos(imu, *att, mount),
                                                                        grid, dsm)))
            row = dict(rows[s])
            if own_poses:
                pn = CameraPose.from_pos(imu, *att, nominal)
                row.update(center_w=pn.center_w.tolist(), R_wc=pn.R_wc.tolist(),
                           rgb_center_w=rgb_true[s].center_w.tolist(), rgb_R_wc=rgb_true[s].R_wc.tolist())
            ok = np.isfinite(q).all(axis=1)
            samples.append((row, grid[ok], q[ok]))
        out[name] = fit_boresight(samples, info, lid)["boresight_deg"]
    for k in ("true_deg", "pipeline_deg", "truth_points_pos_poses_deg", "truth_points_true_poses_deg"):
        print(f"{k:28s} {[round(v, 4) for v in out[k]]}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
