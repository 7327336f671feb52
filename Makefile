# The README's two set-up commands. torch comes first, from the CPU build on disk, so that
# stable-baselines3 does not pull a multi-GB CUDA build.
PYTHON ?= python
PIP ?= $(PYTHON) -m pip

.PHONY: install install-test demo test test-slow test-faults lint bench

install:
	$(PIP) install -q "torch==2.13.0"
	$(PIP) install -q -e .

install-test:
	$(PIP) install -q "torch==2.13.0"
	$(PIP) install -q -e ".[test]"

demo: install
	sb3-robust-cl demo

test: install-test
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .
	$(PYTHON) -m pytest

test-slow: install-test
	$(PYTHON) -m pytest -m slow

# kill -9, SIGTERM, crafted files and bad input with real processes, the slow ones included
test-faults: install-test
	$(PYTHON) -m pytest -m "slow or not slow" tests/test_faults.py tests/test_faults_ray.py

bench: install
	$(PYTHON) benchmarks/noise_overhead.py
