# A tiny simulated flight for the fault suite: 30 m of levee, 5 thermal frames, reduced RGB,
# ~20 k LiDAR points; generated once per test session (about 5-10 s on 2 shared cores).
seed: 5
strip_length_m: 30
strip_width_m: 40
n_lines: 1
coverage_center_m: -21.0
altitude_m: 30
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 0.12
n_hazards: 2
n_decoys: 1
nuc_interval_frames: 3
lidar_points_target: 20000
lidar_tile_points: 20000
