# DNA-Net for simulator v2, five levels (issue 14): the long leg (configs/train/dnanet_sim_v2_long.yaml) with
# the published depth, widths 8..128 (a fifth level at stride 16: twice the receptive field). Why: the
# 4-level network misses the interior of large objects of moderate contrast (a 240 px square of grey 180 on
# grey 60 at full resolution: IoU 0.17-0.35; 40-160 px squares 0.83-0.99), and summer shadows, canopies and
# roofs of that size are most of the summer target pixels. Warm start: training.init_partial loads every
# tensor of dnanet_sim_v2_objects.pt that fits (the nested nodes X^{i,j}, i + j <= 3, compute what they
# computed there); the fifth level, its up path, the fusion block and the last head start fresh.
# Data and seeds as the long leg (train seed 0, 2400 frames; val seed 1; test seed 2).
model:
  nb_filter: [8, 16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_objects.pt
  init_partial: true
  epochs: 130
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.02
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.25
  mask_coverage: 0.25
  object_lambda: 1.0
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 6
  threads: 1
  bf16: false
  eval_every: 10
  checkpoint_minutes: 4
  max_minutes: 125
