# dev_v2_w2: seed 92, 45 m, winter, simulator v2.
# Winter development flight for the rank stage's thermal reference (issue 14, docs/dnanet.md):
# tuning on it is allowed. Not used for training, never reported as held-out.
seed: 92
strip_length_m: 120
strip_width_m: 140
n_lines: 1
coverage_center_m: -21.0
altitude_m: 45
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 0.25
season: winter
time_of_day: 15.0
n_hazards: 8
n_decoys: 9
nuc_interval_frames: 6
nuc_delay_s: [0.2, 0.6]
lidar_points_target: 1500000
sim_version: 2
