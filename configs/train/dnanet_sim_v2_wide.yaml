# DNA-Net for simulator v2, twice as wide: the width point of the learning-curve study in docs/dnanet.md
# (issue 14: the 8..64 network's validation curve is flat at 60-63 % while its training loss still falls).
# Same recipe as dnanet_sim_v2.yaml (residual CSAM, DNIM, feature pyramid fusion, deep supervision; 4 levels,
# ResNet-10 stages; whole frames at input_scale 0.25; Soft-IoU; Adagrad 0.05 on a cosine; batch 4) with widths
# 16..128 and two threads, trained from scratch on the same data:
#   train: levee-inspect synth-dataset --out DATA --n 1200 --no-pairs --seed 0  (all 1200 frames)
#   val:   levee-inspect synth-dataset --out VAL  --n 100  --no-pairs --seed 1  (checkpoints chosen here)
#   test:  levee-inspect synth-dataset --out TEST --n 200  --no-pairs --seed 2  (reported, never chosen on)
model:
  nb_filter: [16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
training:
  epochs: 60
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.05
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.25
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 0
  threads: 2
  bf16: false
  eval_every: 5
  checkpoint_minutes: 4
  max_minutes: 40
