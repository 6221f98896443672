# The simulator-v2 DNA-Net weights (docs/dnanet.md, "Which weights are the default"), with the rank
# settings re-fitted for their masks on the development flights configs/scenes/dev_v2_*.yaml (issue 14).
# Layer on base.yaml:  levee-inspect run FLIGHT -c configs/base.yaml -c configs/dnanet_v2.yaml
# The v2 masks cover a seep out to its wet margin (the v1 masks: its coldest fragments), so
# - the thermal evidence reads the region's core temperature (10th percentile for cold water, 90th for
#   warm), not its mean, which the margin pulls towards the ground's temperature;
# - the ring around a mask lies on the ground outside the object, so a region the LiDAR resolves that
#   is not at least 15 % darker than that ground is dry (well covers, cars, canopies). On the development
#   flights the v2 masks on hazards measured 0.40-0.80 of their ring, the dry decoys 0.86-1.8.
segment:
  weights: dnanet_sim_v2.pt
rank:
  core_pct: 10
  dry_ratio: 0.85
locate:
  max_dry_share: 0.5
