# The paper's architecture (ResNet34 encoder, five decoder stages) on the synthetic world at its
# 320x240, sized for one GPU lent for 15 minutes: each stage stops when its training time
# (optim.max_minutes) is spent; constant rate as in the paper, 3x its value for the short budget.
# Stage segmentation. Run the three stages with: make train-paper-synthetic
stage: segmentation
model:
  encoder: resnet34
  decoder_channels: [256, 128, 64, 32, 16]
  pose_scale: 0.05
  pose_translation_scale: 1.0
  tam_memory: 2
data:
  train: [synth_city_00, synth_city_01, synth_city_06, synth_city_07, synth_suburb_00,
          synth_suburb_01, synth_dynamic_00, synth_dynamic_01]
  val: [synth_dynamic_val_00]
  windows:
    resolution: [320, 240]
    augment: {enabled: true, scale: [0.8, 1.25], crop: [256, 192], hflip: 0.5}
  num_workers: 0
optim:
  lr: 0.0003
  epochs: 50
  batch_size: 8
  augment_off_last_epochs: 0
  max_minutes: 2.5
init: [out/train/paper_synthetic/motion_compensation/best.pt, out/train/paper_synthetic/optical_flow/best.pt]
out_dir: out/train/paper_synthetic/segmentation
checkpoint_every_steps: 200
loss:
  iou: 1.0
cache_inputs: true
