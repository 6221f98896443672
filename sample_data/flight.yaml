rig: aa450_vuepro
crs: EPSG:32652
time_system: gps
thermal_format: flir_tiff
overrides:
  rgb:
    width: 1563
    height: 1042
    pixel_um: 14.96
