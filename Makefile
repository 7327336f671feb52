# The README's two set-up commands. torch comes first, from the CPU build on disk, so that
# stable-baselines3 does not pull a multi-GB CUDA build.
# Both install from a committed lock of exact versions (requirements/README.md), then the
# package itself without resolving anything again.
PYTHON ?= python
PIP ?= $(PYTHON) -m pip
UV ?= uv
LOCK_FLAGS = --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
	-c requirements/constraints.in --find-links /opt/wheels --no-emit-find-links

.PHONY: install install-test demo test test-slow test-faults test-latest lock lint bench

install:
	$(PIP) install -q "torch==2.13.0"
	$(PIP) install -q -r requirements/run.lock
	$(PIP) install -q --no-deps -e .

install-test:
	$(PIP) install -q "torch==2.13.0"
	$(PIP) install -q -r requirements/test.lock
	$(PIP) install -q --no-deps -e .

# Regenerate the locks with the newest versions the ranges in setup.cfg allow; run.lock is
# resolved inside test.lock so that the two agree on every package they share.
lock:
	$(UV) pip compile setup.cfg --extra test --extra video $(LOCK_FLAGS) -o requirements/test.lock
	$(UV) pip compile setup.cfg --extra fast -c requirements/test.lock $(LOCK_FLAGS) -o requirements/run.lock

demo: install
	$(PYTHON) -m sb3_robust_cl.cli demo

test: install-test
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .
	$(PYTHON) -m pytest

test-slow: install-test
	$(PYTHON) -m pytest -m slow

# kill -9, SIGTERM, crafted files and bad input with real processes, the slow ones included
test-faults: install-test
	$(PYTHON) -m pytest -m "slow or not slow" tests/test_faults.py tests/test_faults_ray.py
	$(PYTHON) -m pytest -m slow tests/test_sweep_cluster.py

# Drift, found by us: a throwaway venv with the newest versions setup.cfg's ranges allow (not
# the lock), then the quick tests. Not part of .ci/run, whose result must not depend on the day.
LATEST_VENV ?= $(or $(TMPDIR),/tmp)/sb3-robust-cl-latest
test-latest:
	rm -rf $(LATEST_VENV)
	$(PYTHON) -m venv $(LATEST_VENV)
	$(LATEST_VENV)/bin/python -m pip install -q "torch==2.13.0"
	$(LATEST_VENV)/bin/python -m pip install -q --upgrade --upgrade-strategy eager -e ".[test,video]"
	$(LATEST_VENV)/bin/python -m pip freeze --exclude-editable > $(LATEST_VENV)/versions.txt
	@echo "newest allowed versions: $(LATEST_VENV)/versions.txt (diff it against requirements/test.lock)"
	PATH="$(LATEST_VENV)/bin:$$PATH" $(LATEST_VENV)/bin/python -m pytest -q -x

bench: install
	$(PYTHON) benchmarks/noise_overhead.py
