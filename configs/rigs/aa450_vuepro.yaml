# CHC AlphaAir 450 (LiDAR + 24 MP RGB, hard-synced) with a FLIR Vue Pro R 640 rigidly
# attached (soft-synced). The paper's rig (Su et al. 2024, Tables 1-3).
# Conventions: levee_inspect/geometry/pose.py (body x fwd, y right, z down; nadir cameras,
# image top = forward) and levee_inspect/geometry/camera.py (OpenCV pinhole + Brown).
name: aa450_vuepro
thermal:
  model: FLIR Vue Pro R 640 19mm
  width: 640
  height: 512
  focal_mm: 19.0
  pixel_um: 17.0
  distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  mounting:
    lever_arm_m: [0.06, 0.0, 0.10]
    boresight_deg: [0.0, 0.0, 0.0]
rgb:
  model: AlphaAir 450 24MP
  width: 6252
  height: 4168
  focal_mm: 16.0
  pixel_um: 3.74
  distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  mounting:
    lever_arm_m: [0.0, 0.0, 0.12]
    boresight_deg: [0.0, 0.0, 0.0]
lidar:
  model: AlphaAir 450 (Livox-class line scanner)
  fov_deg: 70.4
  range_noise_m: 0.02
# Default thermal<->RGB relation before calibration: the nominal mount, no misalignment.
# `levee-inspect calibrate` overwrites these from matched pairs (paper 3.2.2, 4.1).
extrinsics:
  # 3x3 homography: thermal pixel (u, v, 1) -> full-resolution RGB pixel, at ref altitude
  H_thermal_to_rgb: null
  ref_altitude_m: 30.0
  delta_t_std_s: 0.0
