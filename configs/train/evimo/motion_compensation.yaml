# The paper's EV-IMO training (supplementary): its networks and protocol, with a homography network
# (the depth net's architecture, regressing the four corner displacements) instead of depth + pose
# for the motion compensation, since EV-IMO has no background depth: stage motion_compensation.
# Data: the EV-IMO npz files under data/evimo as released (<background>/train/*.npz); every train
# file is used and, as the paper names no EV-IMO validation split, the last checkpoint is kept.
# Windows: 25 ms (a choice: the paper does not state it) ending at each GT frame. Run the stages in
# order: python -m evmoseg.train --config configs/train/evimo/<stage>.yaml; segment and score with
# --set slicer.window_ms=25 (evmoseg.segment) and python -m evaluation.segmentation.
stage: motion_compensation
model:
  encoder: resnet34
  decoder_channels: [256, 128, 64, 32, 16]
  ego_motion: homography
data:
  root: data/evimo
  train: [box/train/*, fast/train/*, floor/train/*, table/train/*, wall/train/*]
  val: []
  windows:
    resolution: [346, 260]
    window_ms: 25
    anchor: masks
    time_tolerance_us: 2000
    augment: {enabled: true, scale: [0.8, 1.25], crop: [320, 240], hflip: 0.5}
  num_workers: 8
optim:
  lr: 0.0001
  epochs: 50
  batch_size: 8
  augment_off_last_epochs: 5
init: []
out_dir: out/train/evimo/motion_compensation
checkpoint_every_steps: 500
