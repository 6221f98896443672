# DNA-Net for simulator v2, a long leg (issue 14): the objects recipe (area-resized masks, object-balanced
# loss; configs/train/dnanet_sim_v2_objects.yaml) continued from dnanet_sim_v2_objects.pt for 38,000 frames (3x the frames
# every earlier leg saw), on the final simulator's renders. Why: every earlier leg's validation IoU was still
# rising when its cosine ran out (the first leg: 43 -> 57 % over 8000 frames at lr 0.05-0.03), and the
# objects weights fit their own training frames no better than held-out ones (summer IoU 73 % on 200
# training frames, 66 % held out): under-trained, not over-fitted.
# Data (whole seeds, fixed before this leg; each frame its own simulated world):
#   train: levee-inspect synth-dataset --out F/train --n 2400 --no-pairs --seed 0   (all 2400 frames)
#   val:   levee-inspect synth-dataset --out F/val   --n 100  --no-pairs --seed 1   (checkpoints chosen here)
#   test:  levee-inspect synth-dataset --out F/test  --n 200  --no-pairs --seed 2   (reported, never chosen on)
model:
  nb_filter: [8, 16, 32, 64]
  num_blocks: resnet10
  deep_supervision: true
training:
  init_weights: dnanet_sim_v2_objects.pt
  epochs: 190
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
