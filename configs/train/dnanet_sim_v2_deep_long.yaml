# DNA-Net for simulator v2, five levels, continued (issue 14): dnanet_sim_v2_deep.pt trained on for another
# 20,000 frames on a fresh cosine from half the first lr. Why: the deep leg's validation IoU was still rising
# at its last epoch (78.8 % at epoch 130, the best), and its errors on the validation frames are mostly away
# from target boundaries: of the union, 8.7 % false pixels farther than 4 px from any target and 7.0 %
# target pixels deeper than 4 px inside one, against 5.6 % in the 4 px band around boundaries.
# Data and seeds as the long and deep legs (train seed 0, 2400 frames; val seed 1; test seed 2).
model:
  nb_filter: [8, 16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_deep.pt
  epochs: 100
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.01
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.25
  mask_coverage: 0.25
  object_lambda: 1.0
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 7
  threads: 1
  bf16: false
  eval_every: 10
  checkpoint_minutes: 4
  max_minutes: 88
