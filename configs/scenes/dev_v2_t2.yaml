# Development flight for re-fitting rank/locate on the tighter DNA-Net v2 masks (issue 14, docs/dnanet.md):
# a copy of configs/scenes/polarity_t2.yaml with sim_version: 2. Tuning the rank/locate rules on it is allowed.
#
# Polarity tuning flight t2 (docs/polarity.md): seed 72, 40 m, winter. The polarity rule may be tuned on it.
# Not used for training (synth-dataset draws its own scenes).
seed: 72
strip_length_m: 120
strip_width_m: 140
n_lines: 1
coverage_center_m: -21.0
altitude_m: 40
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
