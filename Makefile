# ffsm: maximum load-carrying capacity analysis of free-floating space manipulators.
#
#   make demo            set up, build and run the demo
#   make test            set up, build, run all tests (fails if none ran)
#   make test-fast       the core tier only (< 60 s: no ROS graph, no processes, nothing slow)
#   make docs            the documentation site (MkDocs, warnings as errors) -> ffsm_ws/build/site
#   make bench BENCH=x   run ffsm_ws/src/ffsm_analysis/benchmarks/x.py
#   make cli             install the real ros2 CLI + launch from ../shared/ros2cli
#                        (ROS2CLI_KIT=DIR for another wheel folder); then source ffsm_ws/tools/env.sh
#
# FFSM_USE_SYSTEM_ROS=1 uses a sourced ROS 2 Jazzy install instead of the .venv.

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
TOOLS := ffsm_ws/tools
ENV := source $(TOOLS)/env.sh

.PHONY: all setup build cli test test-fast demo docs bench freeze clean distclean

all: build

setup:
	bash $(TOOLS)/bootstrap.sh

build: setup
	bash $(TOOLS)/build.sh

test: build
	bash $(TOOLS)/test.sh

test-fast: build
	bash $(TOOLS)/test.sh --fast

# The ros2 command line for the PyPI-wheel environment, into ffsm_ws/build/ros2cli (env.sh
# picks it up). `make test` does the same when ../shared/ros2cli exists.
ROS2CLI_KIT ?= ../shared/ros2cli
cli: setup
	FFSM_ROS2CLI_KIT="$(abspath $(ROS2CLI_KIT))" bash $(TOOLS)/ros2cli.sh

demo: build
	$(ENV) && python -m ffsm_analysis.demo

docs: setup
	$(ENV) && mkdocs build --strict

bench: build
	@test -n "$(BENCH)" || { echo "usage: make bench BENCH=<name>"; exit 2; }
	$(ENV) && python ffsm_ws/src/ffsm_analysis/benchmarks/$(BENCH).py

# Regenerate the pinned ffsm_ws/requirements.txt from the current .venv.
freeze:
	bash $(TOOLS)/freeze.sh

clean:
	rm -rf ffsm_ws/build ffsm_ws/install ffsm_ws/log .stamps/build.sha256

distclean: clean
	rm -rf .venv .stamps
