"""Time-offset shift (eq. 4 / POS), ground homography, and merging of detections."""

import numpy as np

from levee_inspect.geometry.alignment import (
    apply_h,
    frame_homography,
    ground_homography,
    time_offset_shift_px,
)
from levee_inspect.geometry.areas import aggregate, merge_detections
from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import CameraPose


def test_eq4_shift_is_along_track_in_image_axes():
    # heading east at 3 m/s, frame 0.4 s later than the calibration: 1.2 m / 2.68 cm = 44.8 px
    pose = CameraPose.from_pos(np.array([0.0, 0.0, 30.0]), 0.0, 0.0, 90.0)
    gsd = 30 * 17e-6 / 19e-3
    s = time_offset_shift_px("eq4", 0.52, 0.12, 3.0, 90.0, [3.0, 0.0, 0.0], pose.R_wc, gsd)
    # moving forward, the ground slides toward the bottom of the image (image top = forward)
    assert abs(s[0]) < 1e-9 and abs(s[1] - 1.2 / gsd) < 1e-6
    # POS mode with a 10 deg crab: the track is not the heading, so a cross-track part appears
    v = 3.0 * np.array([np.sin(np.radians(100)), np.cos(np.radians(100)), 0.0])
    sp = time_offset_shift_px("pos", 0.52, 0.12, 3.0, 90.0, v, pose.R_wc, gsd)
    assert abs(np.hypot(*sp) - 1.2 / gsd) < 1e-6 and abs(sp[0]) > 5


def test_frame_homography_undoes_the_shift():
    H = np.eye(3)
    Hi = frame_homography(H, np.array([3.0, -2.0]))
    assert np.allclose(apply_h(Hi, [[10.0, 10.0]]), [[7.0, 12.0]])


def test_ground_homography_maps_the_same_ground_point():
    cam_t = CameraModel(640, 512, 19e-3, 17e-6, 319.5, 255.5)
    cam_r = CameraModel(1563, 1042, 16e-3, 14.96e-6, 781.0, 520.5)
    pt = CameraPose.from_pos(np.array([0.0, 0.0, 30.0]), 0.3, -0.2, 40.0)
    pr = CameraPose.from_pos(np.array([0.05, 0.02, 30.0]), 0.3, -0.2, 40.0)
    H = ground_homography(cam_t, pt, cam_r, pr, 0.0)
    uv = np.array([[100.0, 400.0]])
    d = pt.cam_to_world_dirs(cam_t.rays(uv))[0]
    g = pt.center_w + (-pt.center_w[2] / d[2]) * d
    q, _ = cam_r.project(pr.world_to_cam(g[None]))
    assert np.linalg.norm(apply_h(H, uv) - q) < 0.05


def _det(frame, cx, score, off):
    ring = [[cx - 0.3, -0.3], [cx + 0.3, -0.3], [cx + 0.3, 0.3], [cx - 0.3, 0.3]]
    return {"frame": frame, "center_w": [cx, 0.0, 10.0], "outline_w": ring, "score": score,
            "center_offset_px": off, "avg_intensity": 5.0, "void_fraction": 0.5, "delta_t_c": -4.0,
            "mean_temp_c": 20.0, "area_m2": 0.36}


def test_merge_joins_overlapping_views_and_keeps_distinct_spots():
    dets = [_det("f1", 0.0, 0.9, 200.0), _det("f2", 0.1, 0.7, 20.0), _det("f3", 5.0, 0.5, 10.0)]
    groups = merge_detections(dets, merge_m=0.5)
    assert groups == [[0, 1], [2]]
    a = aggregate(dets, groups[0])
    assert a["n_views"] == 2 and a["best_frame"] == "f2" and abs(a["score"] - 0.8) < 1e-9
    assert abs(a["center_w"][0] - 0.05) < 1e-9
