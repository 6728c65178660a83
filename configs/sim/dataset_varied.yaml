# Training drives with the sensor variation users' cameras have (python -m evmoseg.sim.dataset
# --config configs/sim/dataset_varied.yaml --out data): other resolutions (DAVIS240, DAVIS346,
# 480x360, DSEC's 640x480), contrast thresholds and their per-pixel spread, refractory period,
# leak, shot noise, hot pixels and ego speeds. Seeds 500-519, disjoint from dataset.yaml's splits;
# they join its training split for the long recipe (docs/TRAINING.md#make-train-long).
duration_s: 5
splits:
  train:
    # DAVIS240-like 240x180: higher thresholds, more noise, a few hot pixels
    - {seq: synth_city_v00, profile: city, seed: 500, resolution: [240, 180],
       overrides: [events.contrast_on=0.3, events.contrast_off=0.35, events.contrast_sigma=0.06,
                   events.shot_rate_hz=3.0, events.hot_pixel_fraction=0.002]}
    - {seq: synth_suburb_v01, profile: suburb, seed: 501, resolution: [240, 180],
       overrides: [events.contrast_on=0.25, events.contrast_off=0.3, events.leak_rate_hz=0.5,
                   events.refractory_us=1000]}
    - {seq: synth_dynamic_v02, profile: dynamic, seed: 502, resolution: [240, 180],
       overrides: [events.contrast_sigma=0.08, events.shot_rate_hz=5.0,
                   events.hot_pixel_fraction=0.001, events.hot_pixel_rate_hz=200.0]}
    - {seq: synth_city_v03, profile: city, seed: 503, resolution: [240, 180],
       overrides: ["street.cruise_mps=[8,12]"]}
    - {seq: synth_dynamic_v04, profile: dynamic, seed: 504, resolution: [240, 180]}
    # DAVIS346-like 346x260
    - {seq: synth_city_v05, profile: city, seed: 505, resolution: [346, 260],
       overrides: [events.contrast_on=0.3, events.contrast_off=0.3, events.refractory_us=500,
                   events.hot_pixel_fraction=0.001]}
    - {seq: synth_suburb_v06, profile: suburb, seed: 506, resolution: [346, 260],
       overrides: [events.contrast_on=0.15, events.contrast_off=0.2, events.shot_rate_hz=0.3]}
    - {seq: synth_dynamic_v07, profile: dynamic, seed: 507, resolution: [346, 260],
       overrides: [events.leak_rate_hz=1.0, events.leak_rate_sigma=0.5]}
    - {seq: synth_city_v08, profile: city, seed: 508, resolution: [346, 260],
       overrides: ["street.cruise_mps=[2,4]"]}
    - {seq: synth_dynamic_v09, profile: dynamic, seed: 509, resolution: [346, 260],
       overrides: ["street.cruise_mps=[8,12]", events.contrast_sigma=0.05]}
    # the trained 320x240 with other event-camera settings
    - {seq: synth_city_v10, profile: city, seed: 510,
       overrides: [events.contrast_on=0.35, events.contrast_off=0.35, events.shot_rate_hz=2.0]}
    - {seq: synth_suburb_v11, profile: suburb, seed: 511,
       overrides: [events.contrast_on=0.12, events.contrast_off=0.15, events.refractory_us=0]}
    - {seq: synth_dynamic_v12, profile: dynamic, seed: 512,
       overrides: [events.hot_pixel_fraction=0.003, events.hot_pixel_rate_hz=100.0,
                   events.leak_rate_hz=0.5]}
    - {seq: synth_city_v13, profile: city, seed: 513,
       overrides: [events.contrast_sigma=0.1, "street.cruise_mps=[7,11]"]}
    # 480x360 and DSEC's 640x480 (the most expensive to simulate: shorter drives)
    - {seq: synth_city_v14, profile: city, seed: 514, resolution: [480, 360], duration_s: 4,
       overrides: [events.contrast_on=0.25, events.contrast_off=0.25]}
    - {seq: synth_dynamic_v15, profile: dynamic, seed: 515, resolution: [480, 360], duration_s: 4,
       overrides: [events.shot_rate_hz=2.0, events.hot_pixel_fraction=0.0005]}
    - {seq: synth_city_v16, profile: city, seed: 516, resolution: [640, 480], duration_s: 3}
    - {seq: synth_dynamic_v17, profile: dynamic, seed: 517, resolution: [640, 480], duration_s: 3,
       overrides: [events.contrast_on=0.3, events.contrast_off=0.3, events.refractory_us=500]}
