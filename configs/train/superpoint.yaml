# `make train-superpoint`: cross-modal SuperPoint, single run with the final settings of the shipped weights.
# (The shipped levee_inspect/models/weights/superpoint_xmodal.pt came from a chain of shorter runs on a
#  shared 2-core machine; docs/registration.md lists each phase. This file is the same recipe in one go.)
# Simulated pairs: `levee-inspect synth-dataset --out runs/synth_pairs --n 40 --seed 11` first; without that
# folder training runs on the real `train` pairs and mono thermal frames only.
widths: [16, 32, 64, 64, 128]
desc_dim: 128
crop_px: 160
batch_size: 8
minutes: 60
lr: 0.001
warmup_steps: 50
temperature: 0.07
neg_radius_px: 8.0
mono_prob: 0.2
synth_dirs: [runs/synth_pairs]
synth_prob: 0.3
dense_desc: true
zoom_range: [0.75, 1.3]
max_shift_frac: 0.5
seed: 0
threads: 2
bf16: true
save_every_steps: 50
log_every_steps: 20
