# The EV-IMO variant (homography ego-motion, 25 ms windows at the GT frames) at the lite size,
# sized for 2 CPU cores, on the indoor synthetic world in the EV-IMO npz layout (make
# train-evimo-lite). Not a stage itself: run motion_compensation.yaml, optical_flow.yaml, then
# segmentation.yaml. Reasons: docs/CONFIGURATION.md.
base: ../evimo/_common.yaml
model:
  encoder: resnet18
  encoder_stages: 3
  decoder_channels: [64, 32, 16]
  counts_at_scale: 0.461983  # the DAVIS346's 346x260 seen at 160x120
data:
  val: [box/val/*, fast/val/*, floor/val/*, table/val/*, wall/val/*]
  windows:
    resolution: [160, 120]
    augment: {crop: [128, 96]}
  num_workers: 0
optim:
  lr: 0.0003
  epochs: 3
  augment_off_last_epochs: 1
  schedule: cosine
  min_lr: 0.00001
checkpoint_every_steps: 50
