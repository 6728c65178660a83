# The paper's protocol (ResNet34, Adam 1e-4, 50 epochs, batch 8 doubled by the reversed windows,
# scale [0.8, 1.25], crop 512x384, flip 0.5, no augmentation in the last 5 epochs) on DSEC with
# DSEC-MOTS masks: stage segmentation. Multi-GPU: torchrun --nproc_per_node=N -m evmoseg.train --config ...
stage: segmentation
model:
  encoder: resnet34
  decoder_channels: [256, 128, 64, 32, 16]
  # radians / metres per unit of the pose head: 0.05 rad as in the lite recipe (with 0.01 the lite
  # pose net turned half as far as the ground truth)
  pose_scale: 0.05
  pose_translation_scale: 1.0
data:
  train: [interlaken_00_c, interlaken_00_d, interlaken_00_f, interlaken_00_g, thun_00_a,
          zurich_city_00_a, zurich_city_00_b, zurich_city_01_a, zurich_city_01_b, zurich_city_01_c,
          zurich_city_01_d, zurich_city_01_f, zurich_city_02_a, zurich_city_02_b, zurich_city_02_c,
          zurich_city_02_d, zurich_city_03_a, zurich_city_04_a, zurich_city_04_b, zurich_city_04_c,
          zurich_city_04_d, zurich_city_04_f, zurich_city_05_a, zurich_city_05_b, zurich_city_06_a,
          zurich_city_07_a, zurich_city_08_a, zurich_city_09_a, zurich_city_09_b, zurich_city_09_c,
          zurich_city_09_d, zurich_city_10_a, zurich_city_10_b, zurich_city_11_a, zurich_city_11_b,
          zurich_city_11_c]
  val: [interlaken_00_e, zurich_city_01_e, zurich_city_02_e, zurich_city_04_e, zurich_city_09_e]
  windows:
    resolution: [640, 480]
    augment: {enabled: true, scale: [0.8, 1.25], crop: [512, 384], hflip: 0.5}
  masks:
    dir: "{data_root}/dsec_mots/{split}/{seq}"
    encoding: kitti_mots
  num_workers: 8
optim:
  lr: 0.0001
  epochs: 50
  batch_size: 8
  augment_off_last_epochs: 5
init: [out/train/paper/motion_compensation/best.pt, out/train/paper/optical_flow/best.pt]
out_dir: out/train/paper/segmentation
checkpoint_every_steps: 500
