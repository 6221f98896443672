# DNA-Net VALIDATION flight val3: seed 103, 25 m, winter, simulator v2 (issue 14; docs/dnanet.md).
# Written down 2026-12-25 15:19 UTC, before any weights were run on it. Used to CHOOSE the default weights (the rule in
# docs/dnanet.md, "Validation flights"), never to train; the held-out flights d13-d20 are reported, never chosen on.
seed: 103
strip_length_m: 120
strip_width_m: 140
n_lines: 1
coverage_center_m: -21.0
altitude_m: 25
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 0.25
season: winter
time_of_day: 12.0
n_hazards: 8
n_decoys: 9
nuc_interval_frames: 6
nuc_delay_s: [0.2, 0.6]
lidar_points_target: 1500000
sim_version: 2
