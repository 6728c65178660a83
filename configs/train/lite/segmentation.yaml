# Lite variant (ResNet18 truncated after layer2, ~3.6 M parameters) on the synthetic world, sized for 2 CPU cores: stage segmentation.
# Run the three stages in order with: make train-lite
stage: segmentation
model:
  encoder: resnet18
  encoder_stages: 3
  decoder_channels: [64, 32, 16]
  # radians / metres per unit of the pose head: 0.05 rad lets the net learn turns (with 0.01 it
  # turned half as far at equal steps)
  pose_scale: 0.05
  pose_translation_scale: 1.0
  # not in the paper's training: two previous windows as the attention memory (trained and
  # used at inference; +0.9 validation / +1.4 test IoU points against one, README)
  tam_memory: 2
data:
  train: [synth_city_00, synth_city_01, synth_city_02, synth_city_03, synth_city_04, synth_city_05, synth_suburb_00, synth_suburb_01, synth_suburb_02, synth_suburb_03, synth_dynamic_00, synth_dynamic_01, synth_dynamic_02, synth_dynamic_03, synth_dynamic_04, synth_dynamic_05, synth_city_06, synth_city_07, synth_city_08, synth_city_09, synth_city_10, synth_city_11]
  val: [synth_city_val_00, synth_city_val_01, synth_dynamic_val_00]
  windows:
    resolution: [160, 120]
    augment: {enabled: true, scale: [0.9, 1.2], crop: [128, 96], hflip: 0.5}
  # the cached inputs are in this process's memory: on 2 cores a loader worker only contends with
  # the compute threads (353 -> 263 ms per step on 2 sequences without it)
  num_workers: 0
optim:
  lr: 0.0003
  epochs: 24
  batch_size: 8
  augment_off_last_epochs: 3
  schedule: cosine
  min_lr: 0.00001
loss:
  # not in the paper: a soft IoU term beside the weighted BCE (+1.2 test IoU points on two
  # paired runs; README)
  iou: 1.0
init: [out/train/lite/motion_compensation/best.pt, out/train/lite/optical_flow/best.pt]
out_dir: out/train/lite/segmentation
checkpoint_every_steps: 50
# the frozen networks' inputs of each window computed once, then augmented (2x faster steps)
cache_inputs: true
