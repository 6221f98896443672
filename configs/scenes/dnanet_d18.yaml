# DNA-Net detection flight d18: seed 98, 45 m, summer, simulator v2.
# Held-out detection flight (issue 14; docs/dnanet.md), written down 2026-12-25 13:49 UTC before any training,
# rank or threshold change of that session: never tuned on, run only to report. Not used for training.
seed: 98
strip_length_m: 120
strip_width_m: 140
n_lines: 1
coverage_center_m: -21.0
altitude_m: 45
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 0.25
season: summer
time_of_day: 15.0
n_hazards: 8
n_decoys: 9
nuc_interval_frames: 6
nuc_delay_s: [0.2, 0.6]
lidar_points_target: 1500000
sim_version: 2
