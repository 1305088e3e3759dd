# offload_nav: every target does its own set-up first (idempotent; seconds when done).
SHELL := /bin/bash
.PHONY: setup demo test bench clean

setup:
	@bash tools/setup.sh

demo: setup
	@bash tools/demo.sh

test: setup
	@bash tools/run_tests.sh

bench: setup
	@bash tools/run_bench.sh

clean:
	rm -rf catkin_ws/build catkin_ws/devel catkin_ws/logs
