# The simulator-v1 DNA-Net weights (dnanet_sim.pt, the default until 2026-12-21) with the rank and locate
# settings they were fitted with (docs/dnanet.md): their masks are cold fragments, not whole objects, so the
# thermal evidence reads the mean, the dry rule is off, winter is measured against each frame's 90th
# percentile, and no local contrast is asked of small regions. Layer on base.yaml:
#   levee-inspect run FLIGHT -c configs/base.yaml -c configs/dnanet_v1.yaml
segment:
  weights: dnanet_sim.pt
rank:
  core_pct: null
  dry_ratio: null
  dry_min_width_m: 0.0
  warm_reference: p90
  unresolved_min_contrast_c: null
locate:
  max_dry_share: null
