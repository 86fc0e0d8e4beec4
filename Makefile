# One target per stage. Every target sets up .venv itself on a fresh machine.
SHELL := bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS += --no-builtin-rules
# Stages and tests start many Python processes (the suite some hundreds): they keep the
# project's compiled modules in __pycache__ even where the environment turns that off (each
# process would compile the project's sources again: 0.15 s of CPU a start).
unexport PYTHONDONTWRITEBYTECODE

PYTHON_SYS ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
TRAJ ?= random
SEED ?= 0
# The render preset (test, fast, paper, high); QUALITY= is accepted as its old name.
PRESET ?= $(or $(QUALITY),fast)
CONFIG ?=
# The run that `make simulate` / `make render` write:
SIM_RUN ?= runs/$(TRAJ)-seed$(SEED)
# The run that `make evaluate` reads: RUN=..., else the latest simulated one.
RUN ?= $(if $(wildcard runs/LATEST),runs/$(shell cat runs/LATEST),$(SIM_RUN))
CONFIG_ARG := $(if $(CONFIG),--config $(CONFIG),)

.PHONY: help setup test check simulate render fly scene calibrate evaluate sweep gallery dataset paper consistency train export-policy bench clean

help:
	@echo "make setup | test | check | simulate | render | fly | scene | calibrate | evaluate | sweep | gallery | dataset | paper | consistency | train | export-policy | bench"
	@echo "variables: TRAJ=$(TRAJ) SEED=$(SEED) PRESET=$(PRESET) RUN=$(RUN) CONFIG=$(CONFIG) VISION=auto|frames|synthetic|none"

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON_SYS) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

setup: $(VENV)/.installed

# The whole suite over every core and one worker more, as its tests wait on the processes they
# start, kill and poll (pytest-xdist; tests that share a host-wide resource carry an
# xdist_group and run on one worker, in order: the fault tests, the dataset and Ray tests).
TEST_WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))
test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=25

check: setup
	$(PY) -m ruff check pipeline blender tests bench
	$(PY) -m ruff format --check pipeline blender tests bench
	$(PY) -m mypy pipeline
	$(PY) -m pytest -q -n auto --dist loadgroup -m "not bpy and not ray and not train and not slow"

$(SIM_RUN)/config.yaml: | setup
	$(PY) -m pipeline simulate --traj $(TRAJ) --run $(SIM_RUN) --seed $(SEED) $(CONFIG_ARG) --force

simulate: setup
	$(PY) -m pipeline simulate --traj $(TRAJ) --run $(SIM_RUN) --seed $(SEED) $(CONFIG_ARG) --force

# The world and its renders (docs/rendering.md). `make render` simulates $(SIM_RUN) if it does
# not exist yet; RUN=DIR on the command line renders that run instead.
SCENE ?= scenes/world.blend
RENDER_RUN := $(if $(filter command line environment,$(origin RUN)),$(RUN),$(SIM_RUN))
scene: setup
	$(PY) -m blender.scene --out $(SCENE) $(CONFIG_ARG)

render: $(RENDER_RUN)/config.yaml | setup
	$(PY) -m pipeline render --run $(RENDER_RUN) --preset $(PRESET) --scene $(SCENE)

# Fly and render in one (docs/flight.md "Vision in the loop"): FEEDBACK=vision closes the loop
# (every frame rendered, developed and detected as the vehicle flies, and the onboard ekf, which
# the controller flies on, takes its pose); truth or estimate simulate, then render. The run is
# $(SIM_RUN)-$(FEEDBACK); an interrupted flight resumes.
FEEDBACK ?= vision
fly: setup
	$(PY) -m pipeline fly --traj $(TRAJ) --run $(SIM_RUN)-$(FEEDBACK) --seed $(SEED) \
	  --preset $(PRESET) --feedback $(FEEDBACK) $(CONFIG_ARG) --force

# Camera calibration (docs/vision.md): render the 70 calibration views with preset PRESET
# (cached in runs/calib/<key>/, reused by every run with the same camera and preset) and fit K.
# PRESET=paper is the paper's 1920 x 1080 in one sample: about 70 x 2 s of Cycles on 2 cores
# (the per-frame cost of docs/results/2026-12-18-paper-preset.md).
calibrate: setup
	$(PY) -m pipeline calibrate --preset $(PRESET) $(CONFIG_ARG)

# PPO policy (docs/controller.md): resumes TRAIN_RUN if it has a checkpoint, else starts
# afresh (TRAIN_ARGS=--force to discard it); writes TRAIN_RUN/policy.npz, never the package's.
TRAIN_RUN ?= runs/train/ppo-seed$(SEED)
TRAIN_ARGS ?=
train: setup
	$(PY) -m pipeline train --run $(TRAIN_RUN) --seed $(SEED) --resume $(CONFIG_ARG) $(TRAIN_ARGS)

# Put TRAIN_RUN's policy into the package (controller.ppo_policy); says what it replaces.
export-policy: setup
	$(PY) -m pipeline export-policy --from $(TRAIN_RUN)/policy.npz $(CONFIG_ARG)

# Evaluate a run (docs/estimators.md): calibrate (cached, when the run has frames; PRESET= the
# preset it was rendered with), detect + PnP, every estimator, metrics.json, report.md, plots/.
# VISION (the vision source, same values for every target): auto | frames | synthetic | none.
evaluate: VISION ?= auto
evaluate: setup
	if [[ "$(VISION)" == auto || "$(VISION)" == frames ]] && \
	   compgen -G "$(RUN)/mav0/cam0/data/*.png" > /dev/null; then
	  $(PY) -m pipeline calibrate --run $(RUN) --preset $(PRESET)
	fi
	$(PY) -m pipeline evaluate --run $(RUN) --vision $(VISION)

# Reproduce the paper's Tables III-V: hover and random-start episodes at the paper's 1920 x 1080
# under the paper's conditions (configs/paper.yaml, or CONFIG=...; 1.7-2 h of rendering
# on 2 cores, 23 min with PRESET=fast: docs/estimators.md; resumes where it stopped). Quick version:
#   make paper PRESET=fast VISION=synthetic
# Its preset is paper unless PRESET= (or QUALITY=) is given on the command line.
paper: PRESET = $(if $(filter command line,$(origin QUALITY)),$(QUALITY),paper)
paper: VISION ?= frames
paper: setup
	$(PY) -m pipeline paper --out runs/paper-$(PRESET)-$(VISION) --preset $(PRESET) \
	  --vision $(VISION) --config $(or $(CONFIG),configs/paper.yaml)

# The ekf's NEES averaged over SEEDS seeds of hover and random starts (docs/estimators.md
# "Consistency over seeds"): VISION=synthetic (default; ≈ 4 s a run) or frames (rendered at
# PRESET, calibrated K); CONFIG=configs/paper.yaml for the paper profile; NOISE_SCALE= scales
# the filter's noise figures on the same flights (the tuning table). Resumes: runs are kept.
SEEDS ?= 20
NOISE_SCALE ?=
consistency: VISION ?= synthetic
consistency: setup
	$(PY) -m pipeline consistency --out runs/consistency-$(basename $(notdir $(or $(CONFIG),default)))-$(VISION) \
	  --seeds $(SEEDS) --vision $(VISION) --preset $(PRESET) $(CONFIG_ARG) \
	  $(if $(NOISE_SCALE),--noise-scale $(NOISE_SCALE),)
# One flight under a list of settings (docs/sweeps.md): every distinct render once, cached and
# resumed; results.csv, report.md and plots/ in runs/sweeps/<file stem>.
sweep: setup
	$(PY) -m pipeline sweep --config $(or $(CONFIG),configs/sweep-camera.yaml)

# One contact sheet of the world's variety (each ground, light, height, the vehicle's shadow,
# the camera's look) into docs/gallery.jpg; the tiles' runs in runs/gallery/ (resumed)
gallery: setup
	$(PY) -m pipeline gallery --config $(or $(CONFIG),configs/gallery.yaml)

# N seeded flights for other vision work (docs/datasets.md): rendered on Ray (a local instance,
# or the cluster of RAY_ADDRESS), exported as EuRoC, Kalibr, TUM and ROS 2 bags; resumes.
# WORKERS= render workers (default: CPUs / threads_per_worker); OUT= the dataset directory.
N ?= 4
WORKERS ?=
OUT ?= runs/datasets/$(basename $(notdir $(or $(CONFIG),configs/dataset.yaml)))
# --preset only when PRESET= (or QUALITY=) is on the command line: else the dataset file's
DATASET_PRESET_ARG = $(if $(filter command line,$(origin PRESET) $(origin QUALITY)),--preset $(PRESET),)
dataset: setup
	$(PY) -m pipeline dataset --config $(or $(CONFIG),configs/dataset.yaml) --out $(OUT) \
	  --flights $(N) $(DATASET_PRESET_ARG) \
	  $(if $(WORKERS),--workers $(WORKERS),)

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache

$(VENV)/.bench-installed: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[dev,bench]'
	touch $@

bench: $(VENV)/.bench-installed
	$(PY) -m bench $(BENCH)
