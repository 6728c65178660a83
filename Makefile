# Two entry points: `make demo` and `make test`. Both set up everything on a fresh machine:
# the virtual environment, the package with its dev extras, and libusb-1.0 for open3d.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.evmoseg-installed

.PHONY: setup demo test lint bench system-deps train-lite train-paper-synthetic ablation-lite results-lite \
	train-evimo-lite results-evimo-lite train-varied

setup: system-deps $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

# open3d links against libusb-1.0 even in its CPU build.
system-deps:
	@if ! ldconfig -p | grep -q 'libusb-1.0.so'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing libusb-1.0-0 (needed by open3d)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0; \
	  else \
	    echo "open3d needs libusb-1.0; run: sudo apt-get update && sudo apt-get install -y libusb-1.0-0"; \
	    exit 1; \
	  fi; \
	fi

demo: setup
	$(PY) -m evaluation.demo

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest -q

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

bench: setup
	$(PY) benchmarks/event_frame_stack.py
	$(PY) benchmarks/event_slicing.py
	$(PY) benchmarks/sim_throughput.py
	$(PY) benchmarks/pipeline_latency.py
	$(PY) benchmarks/commands_end_to_end.py
	$(PY) benchmarks/keypoint_tracker.py
	$(PY) benchmarks/ground_segmentation.py
	$(PY) benchmarks/odometry_backend.py
	$(PY) benchmarks/training_step.py
	$(PY) benchmarks/training_loader.py
	$(PY) benchmarks/stream_latency.py
	$(PY) benchmarks/cli_startup.py
	$(PY) benchmarks/viewing_cost.py

# The first two training stages of config folder $(1) side by side (they are independent), each
# command prefixed by $(2); fails if either fails.
first_two_stages = $(2) $(PY) -m evmoseg.train --config $(1)/motion_compensation.yaml --no-progress & mc=$$!; \
	$(2) $(PY) -m evmoseg.train --config $(1)/optical_flow.yaml --no-progress & of=$$!; \
	wait $$mc; a=$$?; wait $$of; b=$$?; test $$a = 0 && test $$b = 0

# The lite model on the synthetic splits: generate the training and validation data (resumable;
# the test and odometry splits are left to results-lite), then the three stages. The first two:
# one core each (faster than two threads each in turn).
LITE := configs/train/lite
train-lite: setup
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset.yaml --jobs 2 --splits train,val
	$(call first_two_stages,$(LITE),OMP_NUM_THREADS=1)
	$(PY) -m evmoseg.train --config $(LITE)/segmentation.yaml

# The EV-IMO variant (homography ego-motion, 25 ms windows) at the lite size on the indoor world
# in the EV-IMO npz layout: generate its splits under data/evimo (resumable), then the three
# stages, then export the model (out/evmoseg-lite-evimo.pt).
EVIMO_LITE := configs/train/evimo_lite
train-evimo-lite: setup
	$(PY) -m evmoseg.sim.dataset --out data/evimo --config configs/sim/evimo.yaml --jobs 2
	$(call first_two_stages,$(EVIMO_LITE),OMP_NUM_THREADS=1)
	$(PY) -m evmoseg.train --config $(EVIMO_LITE)/segmentation.yaml
	$(PY) -m evmoseg.export --checkpoint out/train/evimo_lite/segmentation/best.pt --out out/evmoseg-lite-evimo.pt

# The lite model's segmentation network fine-tuned for other sensors: train-lite first unless its
# model is there, generate the sensor-varied drives of configs/sim/dataset_varied.yaml
# (resumable), train ($(VARIED)), then export out/evmoseg-lite-varied.pt.
VARIED := configs/train/lite/segmentation_varied.yaml
train-varied: setup
	test -f out/train/lite/segmentation/best.pt || $(MAKE) train-lite
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset.yaml --jobs 2 --splits train,val
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset_varied.yaml --jobs 2
	$(PY) -m evmoseg.train --config $(VARIED)
	$(PY) -m evmoseg.export --checkpoint out/train/lite/segmentation_varied/best.pt --out out/evmoseg-lite-varied.pt

# The paper's architecture (ResNet34) on a subset of the synthetic world, for one GPU lent for about
# 15 minutes: each stage stops at its optim.max_minutes, then the test split is scored
# (out/segmentation/paper_synthetic). No set-up step: where pip cannot reach the registry, run it
# with the package importable, e.g. make train-paper-synthetic PY=python3.
PAPER_SYN := configs/train/paper_synthetic
DEVICE ?= cuda
train-paper-synthetic:
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset_small.yaml --jobs 12 --no-progress
	$(call first_two_stages,$(PAPER_SYN))
	$(PY) -m evmoseg.train --config $(PAPER_SYN)/segmentation.yaml --no-progress
	$(PY) -m evmoseg.export --checkpoint out/train/paper_synthetic/segmentation/best.pt --out out/paper-synthetic.pt
	$(PY) -m evaluation.split --split test --checkpoint out/paper-synthetic.pt --out out/segmentation/paper_synthetic --device $(DEVICE) --no-progress

# The paper's table 4 and the EV-IMO-style rows of table 1: train each row with the short schedule
# of configs/ablation/lite.yaml on the shipped checkpoint's depth, pose and flow networks and score
# it (out/ablation). It needs the test split (generated here) but no other training.
ablation-lite: setup
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset.yaml --jobs 2
	$(PY) -m evaluation.ablation --out out

# Tables 2 and 3 and the out-of-the-room table: the EV-IMO model on the indoor test split (25 ms
# windows) and each shipped model on the other domain's test split, then the tables.
EVIMO_CKPT := checkpoints/evmoseg-lite-evimo.pt
OUTDOOR_CKPT := checkpoints/evmoseg-lite-synthetic.pt
EVIMO_SPLIT := --data-root data/evimo --split eval --window-ms 25
results-evimo-lite: setup
	$(PY) -m evmoseg.sim.dataset --out data/evimo --config configs/sim/evimo.yaml --jobs 2 --splits test
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset.yaml --jobs 2 --splits test
	$(PY) -m evaluation.split $(EVIMO_SPLIT) --checkpoint $(EVIMO_CKPT) --out out/segmentation/lite_evimo
	$(PY) -m evaluation.split $(EVIMO_SPLIT) --checkpoint $(OUTDOOR_CKPT) --out out/domains/lite_synthetic_on_evimo
	$(PY) -m evaluation.split --split test --checkpoint $(OUTDOOR_CKPT) --out out/segmentation/lite
	$(PY) -m evaluation.split --split test --checkpoint $(EVIMO_CKPT) --out out/domains/lite_evimo_on_synthetic
	$(PY) -m evaluation.tables --results out --out out/tables.md

# Every stored result the tables read, on the synthetic test and odometry splits, then the tables
# (the applications segment each sequence once into out/<seq>/segmentation and share it).
# The simulator mounts its IMU at the LiDAR (graph.imu.T_lidar_imu: identity), so odometry fuses
# it as a third source here; DSEC ships no LiDAR-IMU calibration (off by default).
TEST_SEQS := synth_city_test_00 synth_suburb_test_00 synth_dynamic_test_00
ODOMETRY_SEQS := synth_city_odo_00 synth_suburb_odo_00 synth_dynamic_odo_00 synth_dynamic_odo_01
results-lite: setup
	$(PY) -m evmoseg.sim.dataset --out data --config configs/sim/dataset.yaml --jobs 2
	$(PY) -m evaluation.split --split test --checkpoint checkpoints/evmoseg-lite-synthetic.pt --out out/segmentation/lite
	for s in $(TEST_SEQS); do \
	  for app in keypoints ground; do \
	    $(PY) -m applications.$$app --seq $$s --masks model --out out --no-progress || exit 1; \
	  done; \
	done
	for s in $(TEST_SEQS) $(ODOMETRY_SEQS); do \
	  $(PY) -m applications.odometry --seq $$s --masks model --out out --no-progress \
	    --set graph.imu.enabled=true || exit 1; \
	done
	$(PY) -m evaluation.tables --results out --out out/tables.md
