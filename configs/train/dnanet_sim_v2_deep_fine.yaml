# DNA-Net for simulator v2, five levels with the fine head (issue 14; models.dnanet FINE HEAD): the frames at
# input scale 0.5 (320x256), the nested U at 0.25 as before, one residual CSAM block at 0.5 that corrects the
# fused logit. Warm start: every tensor of dnanet_sim_v2_deep.pt (training.init_partial; the head's last 1x1
# starts at zero, so the first step computes what the deep weights compute). Why: the deep weights' errors
# in the 4 px band around target boundaries are 5.6 % of the union on the validation frames, and at input
# scale 0.25 that band is decided on 1/16 of its pixels; truth masks brought to 0.5 and back keep IoU 98.3 %
# (96.6 % at 0.25). A step (one thread, batch 4) cost 0.87 s against the control's 0.63 s, side by side.
# The recipe of dnanet_sim_v2_deep_long.yaml otherwise (its control, run beside it): same data, seeds, lr.
model:
  nb_filter: [8, 16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
  fine_factor: 2
  fine_width: 8
training:
  init_weights: dnanet_sim_v2_deep.pt
  init_partial: true
  epochs: 100
  steps_per_epoch: 50
  batch_size: 4
  lr: 0.01
  min_lr: 1.0e-4
  crop_size: 0
  input_scale: 0.5
  mask_coverage: 0.25
  object_lambda: 1.0
  scale_min: 0.9
  scale_max: 1.1
  contrast_jitter: 0.5
  pos_fraction: 0.0
  seed: 7
  threads: 1
  bf16: false
  eval_every: 10
  checkpoint_minutes: 4
  max_minutes: 88
