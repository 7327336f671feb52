# The README's two set-up commands. torch comes first, from the CPU build on disk, so that
# stable-baselines3 does not pull a multi-GB CUDA build.
PYTHON ?= python
PIP ?= $(PYTHON) -m pip

.PHONY: install install-test demo test test-slow lint bench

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

bench: install
	$(PYTHON) benchmarks/noise_overhead.py
