# The paper-scale flight (Su et al. 2024): 500 m x 140 m strip at 30 m, 3 m/s, a thermal
# frame every 2 s (~256 frames on three lines), full-size RGB, ~20 M LiDAR points.
# Generated on demand, never committed: levee-inspect synth --preset full --out /tmp/full
seed: 1
strip_length_m: 500
strip_width_m: 140
n_lines: 3
line_spacing_m: 12
coverage_center_m: -20.0
altitude_m: 30
speed_mps: 3.0
thermal_interval_s: 2.0
rgb_scale: 1.0
season: summer
time_of_day: 10.5
n_hazards: 21
n_decoys: 24
nuc_interval_frames: 8
nuc_delay_s: [0.15, 0.6]
trigger_baseline_s: 0.12
lidar_points_target: 20000000
