# The lite recipe (ResNet18 truncated after layer2, ~3.6 M parameters) on the synthetic world,
# sized for 2 CPU cores: what its stages share. Not a stage itself: run motion_compensation.yaml,
# optical_flow.yaml, then segmentation.yaml (make train-lite). Reasons: docs/CONFIGURATION.md.
model:
  encoder: resnet18
  encoder_stages: 3
  decoder_channels: [64, 32, 16]
  pose_scale: 0.05
  pose_translation_scale: 1.0
  counts_at_scale: 0.5  # 320x240 sensors seen at 160x120
data:
  train: [synth_city_00, synth_city_01, synth_city_02, synth_city_03, synth_city_04, synth_city_05, synth_suburb_00, synth_suburb_01, synth_suburb_02, synth_suburb_03, synth_dynamic_00, synth_dynamic_01, synth_dynamic_02, synth_dynamic_03, synth_dynamic_04, synth_dynamic_05, synth_city_06, synth_city_07, synth_city_08, synth_city_09, synth_city_10, synth_city_11]
  val: [synth_city_val_00, synth_city_val_01, synth_dynamic_val_00]
  windows:
    resolution: [160, 120]
    augment: {enabled: true, crop: [128, 96]}
  num_workers: 1
optim:
  lr: 0.0003
  epochs: 6
  augment_off_last_epochs: 1
  schedule: cosine
  min_lr: 0.00001
checkpoint_every_steps: 50
