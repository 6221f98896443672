# DNA-Net detection flight d2 (issue 14; docs/dnanet.md): seed 82, 40 m, summer, simulator v2.
# Written down before the v2 network was trained or any default tuned; never tuned on. Not used for
# training (synth-dataset draws its own scenes from its own seeds).
seed: 82
strip_length_m: 120
strip_width_m: 140
n_lines: 1
coverage_center_m: -21.0
altitude_m: 40
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 0.25
season: summer
time_of_day: 14.0
n_hazards: 8
n_decoys: 9
nuc_interval_frames: 6
nuc_delay_s: [0.2, 0.6]
lidar_points_target: 1500000
sim_version: 2
