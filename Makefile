# Workspace entry points. Every target bootstraps what it needs: a .venv with ROS 2 Jazzy
# from PyPI wheels and the pinned requirements, then a colcon build, then its own work.
# requirements.txt is what the robot runs; requirements-dev.txt adds colcon (make build and
# everything built on it), pytest and lint; requirements-train.txt adds training.
SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eo pipefail -c

PYTHON ?= python3
VENV := .venv
STAMP_SYSTEM := $(VENV)/.stamp-system
STAMP_VENV := $(VENV)/.stamp-requirements
STAMP_DEV := $(VENV)/.stamp-dev
STAMP_TRAIN := $(VENV)/.stamp-train
STAMP_BUILD := install/.stamp-build
SRC_FILES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)

# ROS traffic stays on this machine; each target has a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp
export PYTHONDONTWRITEBYTECODE := 1

# Activate the venv and the colcon install in a recipe.
ENV := source $(VENV)/bin/activate && source install/setup.bash

.PHONY: help bootstrap build test lint sim bench train eval stairs clean

help:
	@echo "make sim    bootstrap, then the simulated robot walking under the shipped policy"
	@echo "make test   bootstrap, then lint and the whole test suite"
	@echo "make bench  benchmarks, figures written to out/bench/"
	@echo "make train  two-stage PPO training (see training/README.md)"
	@echo "make eval   command-tracking sweep of the shipped policy, out/eval/"

# System libraries, best effort and once per venv: off-screen rendering (the video tests,
# run_sim --video) needs OSMesa, installed here when we are root with apt-get (the video
# tests skip without it).
$(STAMP_SYSTEM):
	mkdir -p $(VENV)
	has_osmesa() { $(PYTHON) -c 'import ctypes.util, sys; sys.exit(not ctypes.util.find_library("OSMesa"))'; }
	if ! has_osmesa && [ "$$(id -u)" = 0 ] && command -v apt-get > /dev/null; then
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6) \
	        > /dev/null 2>&1 || true
	fi
	has_osmesa || echo "libOSMesa not found, video tests will skip: sudo apt-get install libosmesa6"
	touch $@

$(STAMP_VENV): requirements.txt | $(STAMP_SYSTEM)
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $@

$(STAMP_DEV): requirements-dev.txt $(STAMP_VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-dev.txt
	touch $@

$(STAMP_TRAIN): requirements-train.txt $(STAMP_VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-train.txt
	touch $@

$(STAMP_BUILD): $(STAMP_DEV) $(SRC_FILES) colcon.meta
	source $(VENV)/bin/activate
	mkdir -p log
	colcon --log-base log build --base-paths src --metas colcon.meta \
	    --event-handlers console_cohesion- summary- status- terminal_title- > log/colcon-build.txt 2>&1 \
	    || { cat log/colcon-build.txt; exit 1; }
	touch $@

bootstrap: $(STAMP_VENV)

build: $(STAMP_BUILD)

lint: $(STAMP_DEV) $(STAMP_TRAIN)
	$(VENV)/bin/flake8 --max-line-length 99 src training benchmarks
	$(VENV)/bin/mypy

test: export ROS_DOMAIN_ID ?= 61
test: $(STAMP_BUILD) $(STAMP_TRAIN) lint
	$(ENV)
	python -m pytest src

sim: export ROS_DOMAIN_ID ?= 62
sim: $(STAMP_BUILD)
	$(ENV)
	install/hexapod_bringup/lib/hexapod_bringup/run_sim $(SIM_ARGS)

bench: export ROS_DOMAIN_ID ?= 63
bench: $(STAMP_BUILD)
	$(ENV)
	python benchmarks/run_all.py $(BENCH_ARGS)

stairs: export ROS_DOMAIN_ID ?= 65
stairs: $(STAMP_BUILD)
	$(ENV)
	install/hexapod_bringup/lib/hexapod_bringup/run_stairs $(STAIRS_ARGS)

train: export ROS_DOMAIN_ID ?= 64
train: $(STAMP_BUILD) $(STAMP_TRAIN)
	$(ENV)
	python -m training.train $(TRAIN_ARGS)

eval: export ROS_DOMAIN_ID ?= 66
eval: $(STAMP_BUILD) $(STAMP_TRAIN)
	$(ENV)
	python -m training.evaluate --sweep $(EVAL_ARGS)

clean:
	rm -rf build install log out
