# Defaults for the paper's rig (AlphaAir 450 + FLIR Vue Pro R, configs/rigs/aa450_vuepro.yaml).
# Values only, one key per stage id of pipelines/multilevel.yaml; works for any flight of the
# rig (its flight.yaml supplies what differs). Every key is optional: code defaults fill in.
ingest:
  max_pair_dt_s: 1.0
lidar:
  returns_per_cell: 8     # cell from the point density (~6 cm at the paper's 1900/m2; thermal GSD 2.7 cm)
extrinsics:
  method: superpoint      # paper 3.2.2; sift/orb/akaze are the classical fallbacks
  model: homography
  ratio: 0.9
  slope_deg: 5.0          # eq. 2 tolerance
  n_pairs: 4              # paper 4.1: four pairs pooled
  boresight: false        # fit the thermal boresight too; only align.time_offset: pose | raycast need it (docs/registration.md)
enhance:
  method: percentile      # eq. 3 with robust limits
  polarity: auto          # the polarity stage decides per flight (cold: summer flood, invert so cold is bright)
  low_pct: 0.5
  high_pct: 99.5
segment:
  weights: dnanet_sim_v2_deep_wd.pt   # simulator v2, 5 levels, trained with hazard-free winter frames, chosen on the validation flights (docs/dnanet.md); before 2026-12-25: dnanet_sim_v2_deep.pt; v1: -c configs/dnanet_v1.yaml
  threshold: 0.5
align:
  time_offset: pos        # eq. 4 with the POS velocity vector
  lidar_view: ortho       # the paper's point-cloud image, cropped like the RGB
dilate:
  units: px               # the paper: bbox < 10 px -> dilate 5 px
  min_size_px: 10
  dilate_px: 5
rank:
  rule: evidence
  core_pct: 10            # the v2 masks cover a seep to its wet margin: the core's temperature, not the mean
  dry_ratio: 0.85         # a region the LiDAR resolves that is not 15 % darker than its ring is dry
  dry_min_width_m: 0.5    # ... unless narrower than this (a trickle is a fraction of a LiDAR cell wide)
  warm_reference: median  # winter: the frozen ground, not each frame's 90th percentile
  cold_reference: p10     # summer: each frame's 10th percentile (median: the ground; more false alarms)
  unresolved_min_contrast_c: 1.0  # a region too small for the LiDAR to judge must be 1 C colder (winter: warmer) than its ring
  polarity: auto
  urgency_avg: 10.0       # the paper's Avg < 10 on the 8-bit intensity image
locate:
  max_dry_share: 0.5
  through: rgb
  merge_m: 0.5
ortho:
  through: calibrated     # thermal pose + one boresight fitted to the calibrated thermal->RGB route (docs/ortho.md)
  gsd_factor: 1.0         # mosaic cell = the thermal GSD, coarsened to stay under max_cells
plume:                    # flight-level water plumes (docs/outputs.md, docs/devils_river.md)
  enabled: true
  polarity: auto          # the polarity enhance used; warm / cold / both to override
  cell_m: 0.10            # working grid cell (m)
  level: auto             # per-frame offset levelling, only for non-radiometric (relative) flights
  water_source: auto      # LiDAR water cells, else a DEM's low area, else the mosaic's smooth region
  smooth_window_m: 0.5    # thermal water: texture window (local std)
  smooth_ratio: 0.35      # thermal water: local std below this x its median over the mosaic
  min_water_m2: 50.0      # smallest water body
  k_sigma: 3.0            # plume: beyond the water's median by k x its robust spread (1.4826 MAD)
  min_area_m2: 5.0        # plume: smallest area
  bank_m: 1.0             # plume: reaches within this distance of the bank
export:
  chip_px: 192
