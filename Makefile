# gaitlab — every target sets itself up: the first one you run creates .venv and installs the lab.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
GAITLAB := $(VENV)/bin/gaitlab
STAMP := $(VENV)/.installed
export MPLBACKEND := Agg

.DEFAULT_GOAL := help
.PHONY: help install test lint urdf stand experiment-1 experiment-2 experiment-3 bench sweep study view clean
CONFIG ?= datasets/sweeps/example.toml
STUDY ?= datasets/studies/default.toml

help: ## Show this help
	@awk 'BEGIN {FS = ":.*## "} /^[a-zA-Z0-9_-]+:.*## / {printf "  \033[36m%-14s\033[0m %s\n", $$1, $$2}' $(MAKEFILE_LIST)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@# rerun reads no environment switch for its analytics: opt out the documented way
	-@$(VENV)/bin/rerun analytics disable >/dev/null 2>&1
	@touch $(STAMP)

install: $(STAMP) ## Create .venv and install gaitlab with its test tools

TEST_WORKERS ?= auto
PYTEST_ARGS ?=
test: $(STAMP) ## Run the test suite on every core (pytest-xdist; TEST_WORKERS=0: in this process; PYTEST_ARGS=--durations=20)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

lint: $(STAMP) ## Lint the package and the tests (ruff: pycodestyle, pyflakes, import order)
	$(VENV)/bin/ruff check gaitlab tests

urdf: $(STAMP) ## Regenerate urdf/wilson.urdf and urdf/wilson_rig.urdf from the body spec
	$(GAITLAB) urdf

stand: $(STAMP) ## Standing check: the free biped standing still (runs/stand/<id>/)
	$(GAITLAB) stand

experiment-1: $(STAMP) ## Walking pattern (preview-control ZMP; --pattern lipm: 3D-LIPM) + closed-form IK walk on the free-floating biped (runs/experiment-1/<id>/)
	$(GAITLAB) experiment 1

experiment-2: $(STAMP) ## Replay the embedded human walking clip on the trunk rig (runs/experiment-2/<id>/)
	$(GAITLAB) experiment 2

experiment-3: $(STAMP) ## Experiment 2 with hip roll/yaw and ankle roll locked, compared with 2 (runs/experiment-3/<id>/)
	$(GAITLAB) experiment 3

bench: $(STAMP) ## Benchmark the simulation loop against bare PyBullet (runs/bench/)
	$(GAITLAB) bench

sweep: $(STAMP) ## Run a parameter sweep on all cores (runs/sweep/<id>/; CONFIG=file.toml)
	$(GAITLAB) sweep $(CONFIG)

study: $(STAMP) ## Actuator requirements per joint: clip, dev walk, dev run x free, exoskeleton (runs/study/default/; resumes; STUDY=file.toml)
	$(GAITLAB) study $(STUDY)

view: $(STAMP) ## Open the newest recording in the rerun viewer (RRD=path to choose one)
	@rrd="$${RRD:-$$(ls -t runs/*/*/recording.rrd 2>/dev/null | head -n 1)}"; \
	if [ -z "$$rrd" ]; then echo "no recording under runs/: run 'make experiment-2' first" >&2; exit 2; fi; \
	echo "opening $$rrd"; $(VENV)/bin/rerun "$$rrd"

include make/view-check.mk

clean: ## Remove the virtual environment and caches (keeps runs/)
	rm -rf $(VENV) .pytest_cache *.egg-info
