# The segmentation network of the lite recipe's model fine-tuned on the lite training drives plus
# the sensor-varied drives of configs/sim/dataset_varied.yaml (other resolutions, thresholds and
# noise), on that model's frozen depth, pose and flow networks (make train-varied).
base: segmentation.yaml
data:
  train: [synth_city_00, synth_city_01, synth_city_02, synth_city_03, synth_city_04, synth_city_05, synth_suburb_00, synth_suburb_01, synth_suburb_02, synth_suburb_03, synth_dynamic_00, synth_dynamic_01, synth_dynamic_02, synth_dynamic_03, synth_dynamic_04, synth_dynamic_05, synth_city_06, synth_city_07, synth_city_08, synth_city_09, synth_city_10, synth_city_11, "train/synth_*_v*"]
optim:
  lr: 0.0001
  epochs: 8
  augment_off_last_epochs: 2
init: [out/train/lite/segmentation/best.pt]
out_dir: out/train/lite/segmentation_varied
