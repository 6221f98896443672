# DNA-Net for simulator v2, fifth leg: dnanet_sim_v2_objects.pt fine-tuned on frames of the final simulator
# v2, whose decoys vary by kind (puddles in ruts and furrows, five vehicle kinds, sheds to barns, tree clumps)
# and whose RGB and trajectory changed with it (docs/simulator.md). The legs before trained on renders from
# before those changes, and their false alarms on the held-out winter flights are such decoys. Same network,
# scale, loss (soft IoU + the object-balanced recall term) and augmentation as the objects leg; a lower lr
# (fine-tune). Data: 2400 frames of seed 0; checkpoints chosen on seed 1,
# figures on seed 2. Tried, not shipped: docs/dnanet.md, "Fine-tuned on the final simulator v2".
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_objects.pt
  epochs: 30
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.005
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.25
  mask_coverage: 0.25
  object_lambda: 1.0
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 5
  threads: 1
  bf16: false
  eval_every: 3
  checkpoint_minutes: 4
  max_minutes: 60
