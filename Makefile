# offload_nav: every target does its own set-up first (idempotent; seconds when done).
SHELL := /bin/bash
.PHONY: setup demo test reliability perf bench clean

setup:
	@bash tools/setup.sh

demo: setup
	@bash tools/demo.sh

test: setup
	@bash tools/run_tests.sh

# the reliability suite alone (it is part of `make test` too): bad input, faults, kills, load
reliability: setup
	@bash tools/run_tests.sh -m reliability

# the checks that hold only on a fast, otherwise idle host (latency allowances, throughput, RSS bounds)
perf: setup
	@bash tools/run_tests.sh -m perf

bench: setup
	@bash tools/run_bench.sh

clean:
	rm -rf catkin_ws/build catkin_ws/devel catkin_ws/logs
