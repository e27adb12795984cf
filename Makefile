# vlaskills: `make demo` sets everything up and runs the main job; `make test` runs the tests.
# Both bootstrap the project venv at .venv (pip + npm from the package registries).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
VLASKILLS := $(VENV)/bin/vlaskills
INSTALLED := $(VENV)/.installed
MODELS := $(VENV)/.models
SAMPLES := build/samples

# ROS 2 processes (tests, node) must keep DDS discovery on the loopback here
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$((RANDOM % 100 + 1)))
export FASTRTPS_DEFAULT_PROFILES_FILE ?= $(CURDIR)/config/fastdds_localhost.xml
INTERFACES := $(VENV)/.interfaces

.PHONY: setup demo test lint bench eval clean

$(INSTALLED): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,ros,mcp,eval,colcon]'
	touch $@

# ROS 2 message and action packages (interfaces/) built into the venv prefix
$(INTERFACES): $(INSTALLED) scripts/build_interfaces.sh $(shell find interfaces -type f)
	scripts/build_interfaces.sh $(VENV)
	touch $@

# the catalogue: the store, the shared extraction steps and each built-in plugin's ModelSpec
# (pinned sources and hashes); the WordNet table's digest follows the reader and the rules
MODEL_CATALOGUE := vlaskills/models.py vlaskills/model_sources.py \
	$(addprefix vlaskills/perception_plugins/,mobilenet_ssd.py coco_detectors.py u2netp.py \
		text_matcher.py clip_onnx.py yolo_onnx.py)
$(MODELS): $(INSTALLED) $(MODEL_CATALOGUE) vlaskills/perception/label_overrides.py \
		vlaskills/perception/lexicon.py vlaskills/perception/wordnet.py vlaskills/convert/tfjs_onnx.py
	$(VLASKILLS) models pull
	touch $@

setup: $(MODELS) $(INTERFACES)

$(SAMPLES)/coffee.png: $(INSTALLED) scripts/export_samples.py
	$(PY) scripts/export_samples.py $(SAMPLES)

demo: setup $(SAMPLES)/coffee.png
	$(VLASKILLS) plugins
	$(VLASKILLS) find $(SAMPLES)/coffee.png --query "coffee cup" --annotate build/coffee_found.png
	$(VLASKILLS) find $(SAMPLES)/coffee.png --query mug --json
	@echo "# a real RGB-D frame (Middlebury 2014, 741x500, ground-truth depth): 6D poses"
	$(VLASKILLS) find $(SAMPLES)/motorcycle.png --query "the motorcycle" --depth $(SAMPLES)/motorcycle_depth.png \
		--intrinsics $$(cat $(SAMPLES)/motorcycle_intrinsics.txt) --annotate build/motorcycle_found.png
	$(VLASKILLS) find $(SAMPLES)/motorcycle.png --query "the yellow bottle" --depth $(SAMPLES)/motorcycle_depth.png \
		--intrinsics $$(cat $(SAMPLES)/motorcycle_intrinsics.txt) --annotate build/bottle_found.png
	@echo "# a miss, as a planner receives it (exit status 1 is expected): no detector here sees the cardboard boxes"
	-$(VLASKILLS) find $(SAMPLES)/motorcycle.png --query "a cardboard box"
	@echo "annotated images: build/coffee_found.png build/motorcycle_found.png build/bottle_found.png"

test: setup
	$(PY) -m pytest -q

lint: $(INSTALLED)
	$(VENV)/bin/ruff check vlaskills tests
	$(VENV)/bin/mypy vlaskills

bench: setup
	$(VLASKILLS) bench

eval: setup
	$(VLASKILLS) eval eval/ --report build/eval

clean:
	rm -rf build

# TFJS numerical reference for the CenterNet / NanoDet conversion (optional; node 18+ and npm):
# tests/perception_plugins/test_tfjs_reference.py runs it live when build/tfjs is present.
TFJS_REF := build/tfjs
.PHONY: tfjs-reference tfjs-fixtures
tfjs-reference: $(TFJS_REF)/node_modules/@tensorflow/tfjs/package.json

$(TFJS_REF)/node_modules/@tensorflow/tfjs/package.json:
	mkdir -p $(TFJS_REF)
	npm install --prefix $(TFJS_REF) --no-audit --no-fund --loglevel=error @tensorflow/tfjs@4.22.0

# rebuild tests/assets/tfjs/ (about a minute: 8 runs of the pure-JS backend)
tfjs-fixtures: tfjs-reference $(MODELS)
	$(PY) scripts/make_tfjs_fixtures.py --tfjs $(TFJS_REF)
