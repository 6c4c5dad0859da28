# cdpr-afg — every target sets itself up; nothing needs `source env.sh` first.
SHELL := /bin/bash
.DEFAULT_GOAL := help

# Extra pytest arguments, e.g.  make test PYTEST_ARGS="-k interfaces -x"
PYTEST_ARGS ?=
# Per-test time limit [s] (pytest-timeout); a hung node process fails its test instead of CI.
TEST_TIMEOUT ?= 600
# Arguments for every bench script, e.g.  make bench BENCH_ARGS=--quick
BENCH_ARGS ?=
export BENCH_ARGS

.PHONY: help setup test test-unit test-integration bench demo clean distclean

help: ## show this help
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-17s %s\n", $$1, $$2}'

setup: ## create .venv from requirements/lock.txt and colcon-build install/ (idempotent)
	@bash scripts/setup.sh

test: setup ## setup, then the whole pytest suite (unit + integration over real DDS)
	@scripts/in_env.sh python -m pytest tests --timeout=$(TEST_TIMEOUT) $(PYTEST_ARGS)

test-unit: setup ## setup, then only the unit tests (no ROS)
	@scripts/in_env.sh python -m pytest tests/unit --timeout=$(TEST_TIMEOUT) $(PYTEST_ARGS)

test-integration: setup ## setup, then only the integration tests
	@scripts/in_env.sh python -m pytest tests/integration --timeout=$(TEST_TIMEOUT) $(PYTEST_ARGS)

bench: setup ## setup (+ optional OMPL), then every bench/bench_*.py
	@bash scripts/bench.sh

demo: setup ## setup, then the end-to-end demo (ros2 run cdpr_bringup demo)
	@bash scripts/demo.sh

clean: ## remove colcon build/install/log and the setup stamps (keeps .venv)
	rm -rf build install log .stamps/build .stamps/build-mode .stamps/colcon.log

distclean: clean ## also remove .venv and all stamps
	rm -rf .venv .stamps
