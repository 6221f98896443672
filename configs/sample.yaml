# The embedded sample flight (sample_data/, from configs/scenes/sample.yaml): layered on base.yaml.
extrinsics:
  candidates: 8           # a short flight: fewer frames to examine for texture
export:
  title: "levee_inspect sample flight"
