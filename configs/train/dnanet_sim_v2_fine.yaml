# DNA-Net for simulator v2, fine-tuned at a finer input scale: the recipe of
# levee_inspect/models/weights/dnanet_sim_v2_fine.pt (docs/dnanet.md, model card). Same network as
# dnanet_sim_v2.yaml (residual CSAM, DNIM, feature pyramid fusion, deep supervision; 4 levels, widths 8..64,
# ResNet-10 stages), started from its weights (dnanet_sim_v2.pt) and trained at input_scale 0.375
# (640x512 -> 240x192: a 300 px seep is 42 px there instead of 19; the one-core inference stays near the
# 0.15 s limit, where 0.5 would take ~0.25 s), on the first leg's 1200 frames of seed 0, a fresh Adagrad at
# 0.01 on a 30-epoch cosine. Checkpoints chosen on seed 1, figures on seed 2 (seeds fixed before the first
# leg was trained):
#   train: levee-inspect synth-dataset --out DATA --n 1200 --no-pairs --seed 0  (all 1200 frames)
#   val:   levee-inspect synth-dataset --out VAL  --n 100  --no-pairs --seed 1
#   test:  levee-inspect synth-dataset --out TEST --n 200  --no-pairs --seed 2
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2.pt
  epochs: 30
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.01
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.375
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 1
  threads: 1
  bf16: false
  eval_every: 3
  checkpoint_minutes: 4
  max_minutes: 150
