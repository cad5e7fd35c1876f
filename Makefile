# make demo: set up if needed, then run the main job. make test: set up if needed, then every test.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-done
BUILD := build
WARM_STAMP := $(BUILD)/.warm-done
# Test worker processes: most of a graph test's time is spent waiting on discovery and on other processes.
TEST_WORKERS ?= 2
PACKAGE_SETUPS := $(wildcard src/*/setup.py src/*/setup.cfg)
# The packages' modules (not their tests): numba compiles an edited module's kernels anew.
PACKAGE_MODULES := $(shell find src -path '*/test' -prune -o -name '*.py' -print)

# DDS stays on this machine; each test process, demo and benchmark claims a free ROS_DOMAIN_ID
# of its own (sail_common.domain) unless one is set; logs stay in the build tree.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_LOG_DIR := $(CURDIR)/$(BUILD)/ros_log
export NUMBA_CACHE_DIR := $(CURDIR)/$(BUILD)/numba_cache

.PHONY: setup warm test lint demo demo-teacher bench clean distclean

setup: $(STAMP) $(WARM_STAMP)

# setup_venv.sh ends with sail-warm.
$(STAMP): requirements.txt scripts/setup_venv.sh $(PACKAGE_SETUPS)
	@mkdir -p $(BUILD) $(ROS_LOG_DIR)
	@bash scripts/setup_venv.sh
	@touch $@ $(WARM_STAMP)

# Every node's numba kernels compiled into $(NUMBA_CACHE_DIR), again once a module changed: a node then
# listens within seconds of its start instead of compiling first.
warm: $(WARM_STAMP)

$(WARM_STAMP): $(STAMP) $(PACKAGE_MODULES)
	@mkdir -p $(BUILD) $(ROS_LOG_DIR)
	@$(VENV)/bin/sail-warm
	@touch $@

lint: setup
	@echo "[lint] ruff over src/ tests/ bench/"
	@$(PY) -m ruff check src tests bench

test: setup lint
	@mkdir -p $(ROS_LOG_DIR)
	@echo "[test] pytest in $(TEST_WORKERS) worker processes (each on a free ROS domain, logs in $(ROS_LOG_DIR))"
	@$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup

demo: setup
	@mkdir -p $(ROS_LOG_DIR)
	@$(PY) -m sail_bringup.demo $(DEMO_ARGS)

# A live human teacher: realtime mode, the arrow keys of this terminal steer the teacher boat.
demo-teacher: setup
	@mkdir -p $(ROS_LOG_DIR)
	@$(PY) -m sail_bringup.demo --teacher keyboard --frames 1000000 $(DEMO_ARGS)

bench: setup
	@for b in bench/bench_*.py; do echo "[bench] $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(BUILD) ros2_ws/build ros2_ws/install ros2_ws/log .pytest_cache

distclean: clean
	rm -rf $(VENV)
