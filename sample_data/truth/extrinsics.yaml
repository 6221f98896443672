ref_altitude_m: 30.0
H_thermal_to_rgb:
- - 3.847734183729385
  - -0.06346084390729435
  - 1891.3939885922985
- - 0.06349192885719099
  - 3.826093041574522
  - 1093.5546173867056
- - 4.806811662947141e-06
  - -3.204568319380584e-06
  - 1.0
H_thermal_to_rgb_written_size:
- - 0.9619317434016266
  - -0.015864009110238806
  - 472.4734971352514
- - 0.015871179647870808
  - 0.9565244622534623
  - 273.01365434162824
- - 4.80681164324247e-06
  - -3.2045681212252803e-06
  - 1.0
H_thermal_to_rgb_nominal:
- - 3.830313045902992
  - 8.814245940850179e-08
  - 1901.71489978236
- - -1.7073330932823591e-07
  - 3.8303133007831422
  - 1096.264420466844
- - -8.230211526552941e-11
  - 2.8182562842171124e-11
  - 1.0
thermal_boresight_true_deg:
- -0.20505770379420443
- -0.30758491412761546
- 0.8
thermal_boresight_nominal_deg:
- 0.0
- 0.0
- 0.0
extrinsic_yaw_deg: 0.8
extrinsic_offset_px:
- 6.0
- -4.0
delta_t_std_s: 0.12
rgb_size_written:
- 1563
- 1042
gps_week: 2272
note: homographies map thermal pixels to RGB pixels for level flight over flat ground
  at ref_altitude_m with the RGB exposed at the same instant (no time offset)
