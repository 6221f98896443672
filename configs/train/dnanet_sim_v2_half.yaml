# DNA-Net for simulator v2 at input_scale 0.5 (640x512 -> 320x256), fine-tuned from
# dnanet_sim_v2_fine.pt (0.375) for the thin and small targets the coarser scales do not resolve: a
# 3-10 cm leakage trickle is 1-3 px wide at full resolution, under one pixel at 0.25 or 0.375; a 0.4 m2
# boil at 40 m is ~300 px. Same network, data, seeds and split rule as dnanet_sim_v2_fine.yaml
# (checkpoints chosen on seed 1, figures on seed 2). Inference at 0.5 costs ~1.8x the 0.375 model.
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_fine.pt
  epochs: 18
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.01
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.5
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 2
  threads: 1
  bf16: false
  eval_every: 3
  checkpoint_minutes: 4
  max_minutes: 60
