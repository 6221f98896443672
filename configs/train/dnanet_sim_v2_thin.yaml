# DNA-Net for simulator v2, fine-tuned with masks that keep thin targets at the training scale: the recipe
# of levee_inspect/models/weights/dnanet_sim_v2_thin.pt (docs/dnanet.md, model card). Same network, scale
# (input_scale 0.25: 640x512 -> 160x128), data and seeds as dnanet_sim_v2.yaml, started from its weights.
# The change: masks are brought to the training scale by area (a cell is a target where targets cover
# >= 1/4 of it, training.mask_coverage) instead of nearest neighbour, which erased a 1-3 px wide leakage
# trickle in about half of the frames while the area-resized image still shows it; the network had learnt
# to leave bright lines unlabelled. Checkpoints chosen on seed 1, figures on seed 2:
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
  input_scale: 0.25
  mask_coverage: 0.25
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 3
  threads: 1
  bf16: false
  eval_every: 3
  checkpoint_minutes: 4
  max_minutes: 60
