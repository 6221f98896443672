# The simulator-v2 DNA-Net weights and the rank settings fitted for their masks on the development flights
# configs/scenes/dev_v2_*.yaml (issue 14; docs/dnanet.md). Since 2026-12-21 these are the defaults
# (configs/base.yaml and the code), so layering this file changes nothing; it stays for the commands and
# docs that name it. The old defaults: configs/dnanet_v1.yaml; the weights of the default before 2026-12-21
# 23:30 UTC: --set segment.weights=dnanet_sim_v2_objects.pt; before 2026-12-25 16:00 UTC (chosen then on the
# validation flights val1-val4): --set segment.weights=dnanet_sim_v2_deep.pt.
# - the v2 masks cover a seep out to its wet margin: the thermal evidence reads the region's core (10th
#   percentile for cold water, 90th for warm), not its mean;
# - the ring around a mask lies on the ground outside the object, so a region the LiDAR resolves that is not
#   at least 15 % darker than that ground is dry (well covers, cars, canopies) ...
# - ... unless it is narrower than 0.5 m: a 3-10 cm trickle is a fraction of a LiDAR cell wide;
# - winter (polarity warm): measured against the frozen ground (the frames' median), not each frame's 90th
#   percentile, which warm ditch water fills.
segment:
  weights: dnanet_sim_v2_deep_wd.pt
rank:
  core_pct: 10
  dry_ratio: 0.85
  dry_min_width_m: 0.5
  warm_reference: median
locate:
  max_dry_share: 0.5
