# Phase 1 of the shipped weights (see docs/registration.md): real train pairs + mono thermal frames,
# sampled correspondences only, small view shifts. Superseded by configs/train/superpoint.yaml (the recipe).
# single-modality thermal frames (HIT-UAV nadir, M2ED facade) with a random intensity remap as the second view,
# and simulated aligned pairs from `levee-inspect synth-dataset` when synth_dir is set.
widths: [16, 32, 64, 64, 128]
desc_dim: 128
crop_px: 160
batch_size: 8
minutes: 35
lr: 0.001
weight_decay: 0.0001
warmup_steps: 50
temperature: 0.07
neg_radius_px: 8.0
det_weight: 1.0
desc_weight: 1.0
mono_prob: 0.25
synth_dir: null
seed: 0
threads: 2
bf16: true
save_every_steps: 100
log_every_steps: 20
