# DNA-Net on NUAA-SIRST (SIRST v1, official idx_427 split) with whole-image context: the recipe of the
# 2026-12-21 run of docs/dnanet.md. As configs/train/dnanet_sirst.yaml (4 levels, widths 8..64, ResNet-10;
# residual CSAM, DNIM, feature pyramid fusion, deep supervision; half of the crops on a target; one thread),
# but crops of 256 px (NUAA's images are 250-400 px: nearly the whole image, so a large target is seen
# beside its background) in batches of 4 (2x the pixels of a 128-px batch of 8).
#   levee-inspect train --data ../shared/datasets/nuaa_sirst_v1 --split idx_427/train.txt \
#       --val-split idx_427/val.txt --test-split idx_427/test.txt -c configs/train/dnanet_sirst_ctx.yaml --out runs/nuaa_ctx
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  epochs: 100
  steps_per_epoch: 32
  batch_size: 4
  lr: 0.05
  min_lr: 1.0e-4
  crop_size: 256
  scale_min: 0.7
  scale_max: 1.3
  contrast_jitter: 0.3
  pos_fraction: 0.5
  seed: 0
  threads: 1
  bf16: false
  eval_every: 4
  checkpoint_minutes: 4
