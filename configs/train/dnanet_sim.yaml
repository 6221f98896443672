# DNA-Net for the shipped weights (levee_inspect/models/weights/dnanet_sim.pt), trained on the
# simulator's cold-region masks (`levee-inspect synth-dataset`). Sized for a 2-core shared CPU:
# small variant (widths 8..128, ResNet-10 stages), frames at half resolution (input_scale 0.5:
# 640x512 -> 320x256; the runner resizes the probabilities back), crop 128 of that, fp32, and a
# wall-time cap. Cold regions in the simulated frames span tens to thousands of pixels.
model:
  nb_filter: [8, 16, 32, 64, 128]
  num_blocks: resnet10
  deep_supervision: true
training:
  epochs: 60
  steps_per_epoch: 20
  batch_size: 8
  lr: 0.05
  min_lr: 1.0e-4
  crop_size: 128
  input_scale: 0.5
  scale_min: 0.8
  scale_max: 1.25
  contrast_jitter: 0.5
  seed: 0
  threads: 2
  bf16: false
  eval_every: 4
  max_minutes: 60
