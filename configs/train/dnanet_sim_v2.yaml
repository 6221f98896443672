# DNA-Net for simulator v2: the recipe of levee_inspect/models/weights/dnanet_sim_v2.pt (`make train-dnanet`;
# model card in docs/dnanet.md). Residual CSAM, DNIM, feature pyramid fusion and deep supervision as in the
# paper, 4 levels (widths 8..64, ResNet-10 stages), whole frames at input_scale 0.25 (640x512 -> 160x128: a
# blob is seen beside the band it lies in), one thread, fp32 (the AVX2 CPU this was trained on has no native
# bf16), batch 4, Soft-IoU, Adagrad 0.05 (kept by a short sweep against Adam 1e-3 and Adagrad 0.15) on a cosine.
# Data (whole seeds held out; each frame is its own simulated world):
#   train: levee-inspect synth-dataset --out DATA --n 1200 --no-pairs --seed 0  (all 1200 frames)
#   val:   levee-inspect synth-dataset --out VAL  --n 100  --no-pairs --seed 1  (checkpoints chosen here)
#   test:  levee-inspect synth-dataset --out TEST --n 200  --no-pairs --seed 2  (reported, never chosen on)
# Schedule: `--until-epoch 40` on this config's 100-epoch cosine, then `--resume --epochs 60` (anneals the
# rest on a 60-epoch cosine); best.pt (validation IoU) was epoch 50.
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  epochs: 100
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
  threads: 1
  bf16: false
  eval_every: 5
  checkpoint_minutes: 4
  max_minutes: 150
