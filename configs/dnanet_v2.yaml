# The simulator-v2 DNA-Net weights (docs/dnanet.md, "Which weights are the default"), with the rank
# settings re-fitted for their masks on the development flights configs/scenes/dev_v2_*.yaml (issue 14).
# Layer on base.yaml:  levee-inspect run FLIGHT -c configs/base.yaml -c configs/dnanet_v2.yaml
# The v2 masks cover a seep out to its wet margin (the v1 masks: its coldest fragments), so
# - the thermal evidence reads the region's core temperature (10th percentile for cold water, 90th for
#   warm), not its mean, which the margin pulls towards the ground's temperature;
# - the ring around a mask lies on the ground outside the object, so a region the LiDAR resolves that
#   is not at least 15 % darker than that ground is dry (well covers, cars, canopies). On the development
#   flights the v2 masks on hazards measured 0.40-0.80 of their ring, the dry decoys 0.86-1.8.
# - winter (polarity warm): the thermal evidence is measured against the frozen ground (the frames'
#   median), not against each frame's 90th percentile, which warm ditch water fills: a seep that only
#   partly wets the frozen ground stands 3-4 C above it and was scored 0 (winter development flights
#   dev_v2_t2, w1, w2: recall 0.83 / 0.80 / 0.75 -> 0.83 / 1.00 / 0.88, precision 1.00 / 1.00 / 0.75 ->
#   1.00 / 0.86 / 0.78). With the v1 weights' fragment masks the same change floods the map (precision
#   0.11-0.82), so it belongs to these weights.
# - a region narrower than 0.5 m (twice its largest inscribed radius) is never judged dry: a 3-10 cm
#   leakage trickle is a fraction of a LiDAR cell wide however long it runs, so the LiDAR sees the ground
#   beside it (the object-balanced weights segment trickles, and the dry rule dropped every one of them
#   on the development flights).
segment:
  weights: dnanet_sim_v2_objects.pt
rank:
  core_pct: 10
  dry_ratio: 0.85
  warm_reference: median
  dry_min_width_m: 0.5
locate:
  max_dry_share: 0.5
