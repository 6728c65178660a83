# Held-out sensor resolutions: the validation and test seeds of dataset.yaml seen by other
# sensors (python -m evmoseg.sim.dataset --config configs/sim/dataset_sensors.yaml --out
# data/sensors), for the count rescaling (docs/CONFIGURATION.md#sensor-resolution).
duration_s: 3
splits:
  val:
    - {seq: synth_city_val_160x120, profile: city, seed: 200, duration_s: 4, resolution: [160, 120]}
    - {seq: synth_city_val_320x240, profile: city, seed: 200}
    - {seq: synth_city_val_640x480, profile: city, seed: 200, resolution: [640, 480]}
    - {seq: synth_dynamic_val_160x120, profile: dynamic, seed: 220, duration_s: 4, resolution: [160, 120]}
    - {seq: synth_dynamic_val_640x480, profile: dynamic, seed: 220, resolution: [640, 480]}
  test:
    - {seq: synth_city_test_160x120, profile: city, seed: 300, resolution: [160, 120]}
    - {seq: synth_city_test_320x240, profile: city, seed: 300}
    - {seq: synth_city_test_640x480, profile: city, seed: 300, resolution: [640, 480]}
    - {seq: synth_dynamic_test_160x120, profile: dynamic, seed: 320, duration_s: 4, resolution: [160, 120]}
    - {seq: synth_dynamic_test_320x240, profile: dynamic, seed: 320, duration_s: 4}
    - {seq: synth_dynamic_test_640x480, profile: dynamic, seed: 320, duration_s: 4, resolution: [640, 480]}
