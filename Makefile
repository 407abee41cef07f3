# Two entry points (README): `make run` runs the default scenario end to end, `make test` the tests.
# Both create the virtual environment first if it is missing.
PY ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
SCENARIO ?= wmr_dob2_harmonic_n80
# Keep DDS discovery on this machine (no multicast to the network).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup run test suite bench mutation clean

$(VENV)/.installed: requirements.txt
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --upgrade pip
	$(VPY) -m pip install -r requirements.txt
	touch $@

setup: $(VENV)/.installed

run: setup
	$(VPY) -m dob_control_ros.runner run $(SCENARIO)

suite: setup
	$(VPY) -m dob_control_ros.runner suite

bench: setup
	$(VPY) benchmarks/bench_drmpc.py

test: setup
	$(VPY) -m pytest -q test

# Mutation score of observers/, controllers/, models/ against the unit tests (slow: hours; not part of `test`).
mutation: setup
	$(VPY) -m pip install -q -r tools/requirements-mutation.txt
	$(VPY) tools/mutation_score.py

clean:
	rm -rf build install log bags/*_2*
