# DJI Mavic 3 Thermal (M3T): thermal + wide RGB on one 3-axis gimbal, no LiDAR, no POS export.
# Poses come from each photo's DJI XMP (docs/ingest.md, "DJI M3T flight folder").
# Figures: the real M3T R-JPEG's EXIF (FocalLength 9.1 mm, 35 mm equivalent 40 mm, 640x512;
# 7.68 x 6.14 mm sensor at 12 um: 9.83 mm diagonal = 43.27 / 4.4 crop) and DJI's specification
# (thermal 12 um VOx 640x512, DFOV 61 deg; wide 1/2-inch 48 MP, 24 mm equivalent, DFOV 84 deg).
# 9.1 mm over the 12 um sensor gives DFOV 56.8 deg (HFOV 45.7 deg): the EXIF focal length is used,
# DJI's 61 deg is a rounder marketing figure. The wide camera's 12 MP mode (4000x3000, 1.6 um binned;
# 4.4 mm = 24 mm equivalent over the 8.0 mm diagonal) is the default; 48 MP photos need
#   overrides: {rgb: {width: 8000, height: 6000, pixel_um: 0.8}}   in flight.yaml.
# Mounting: in the gimbal's virtual nadir body (x = image top, y = image right, z = optical axis);
# the two lenses sit a few cm apart (below one thermal pixel from 15 m up): taken as co-located.
# No distortion model is published; `levee-inspect calibrate` refines the thermal->RGB relation.
name: dji_m3t
thermal:
  model: DJI M3T thermal 640x512 9.1mm
  width: 640
  height: 512
  focal_mm: 9.1
  pixel_um: 12.0
  distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  mounting:
    lever_arm_m: [0.0, 0.0, 0.0]
    boresight_deg: [0.0, 0.0, 0.0]
rgb:
  model: DJI M3T wide 12MP (48MP binned) 4.4mm
  width: 4000
  height: 3000
  focal_mm: 4.4
  pixel_um: 1.6
  distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  mounting:
    lever_arm_m: [0.0, 0.0, 0.0]
    boresight_deg: [0.0, 0.0, 0.0]
extrinsics:
  H_thermal_to_rgb: null
  ref_altitude_m: 30.0
  delta_t_std_s: 0.0
