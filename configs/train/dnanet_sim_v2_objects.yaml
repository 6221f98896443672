# DNA-Net for simulator v2 with an object-balanced loss: the recipe of
# levee_inspect/models/weights/dnanet_sim_v2_objects.pt (docs/dnanet.md). Started from
# dnanet_sim_v2_thin.pt (area-resampled masks, same scale 0.25, data and seeds). The change: the loss adds
# 1 - the mean soft recall per target object (training.object_lambda 1.0), so a 200 px trickle counts as
# much as a 30,000 px seep; with DNA-Net's soft IoU alone every weights file left bright 3-10 cm trickles at
# probability ~0. Checkpoints chosen on seed 1, figures on seed 2 (as dnanet_sim_v2.yaml).
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_thin.pt
  epochs: 30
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
  seed: 4
  threads: 1
  bf16: false
  eval_every: 3
  checkpoint_minutes: 4
  max_minutes: 60
