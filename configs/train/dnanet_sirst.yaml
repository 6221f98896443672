# DNA-Net on NUAA-SIRST (SIRST v1, official idx_427 split: trainval 341 / test 86), sized for a
# 2-core shared CPU: the small variant (widths 8..128, ResNet-10 stages), crop 128, 3 x 16 steps of batch 8 (~1.1 passes over trainval), fp32 (bf16
# autocast was slower for training here), and a wall-time cap. The published schedule (ResNet-18,
# widths 16..256, crop 256, 1500 epochs) is the default in code.
model:
  nb_filter: [8, 16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
training:
  epochs: 3
  steps_per_epoch: 16
  batch_size: 8
  lr: 0.05
  min_lr: 1.0e-4
  crop_size: 128
  scale_min: 0.5
  scale_max: 1.5
  contrast_jitter: 0.3
  seed: 0
  threads: 2
  bf16: false
  eval_every: 3
  max_minutes: 28
