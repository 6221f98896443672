# Per-frame thermal->RGB maps to under a thermal pixel, NUC-delayed frames included (issue 17; docs/registration.md
# "Per-frame ray-cast maps"). Layer after base.yaml. The extrinsics stage fits the thermal camera's boresight on
# 8 calibration pairs (4 by default: one pair's POS error then weighs in), and align maps every frame through
# its own thermal and RGB poses with a ray per node of an 8 px grid through the DSM, so the relief parallax of
# long thermal-RGB baselines (NUC-delayed frames) stays in the map; the RGB crop, the LiDAR view and the areas'
# ground positions follow it. Simulated flights (sample, dev_v2_t1, dev_v2_w1): NUC-delayed frames 0.79-0.92 px
# at the centre and 0.86-0.96 px at the corners, against 1.4-2.6 / 2.3-3.1 px with the default shift.
extrinsics:
  boresight: true
  n_pairs: 8
align:
  time_offset: raycast
