# Set-up, the main job and the tests. Every target but lock creates .venv from environment.lock when missing.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP_VERSION       := 26.3.1
PIP_TOOLS_VERSION := 7.7.0
export NO_ALBUMENTATIONS_UPDATE := 1
export WANDB_MODE ?= offline

.PHONY: setup run test test-slow lint lock bench

setup: $(VENV)/.installed

# The lock holds every extra (dicom, notebooks, bench, cluster, wandb, dev) with hashes; the package goes on top.
$(VENV)/.installed: environment.lock pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet "pip==$(PIP_VERSION)"
	$(VENV)/bin/pip install --quiet -r environment.lock  # hashes are checked (pip requires them when the lock has them)
	$(VENV)/bin/pip install --quiet --no-deps -e .
	touch $@

# The main job: the whole pipeline on the built-in phantom (trains tiny models on first use, then reuses them).
run: setup
	$(PY) -m angionav.demo

# Default tier: everything but the slow / integration tests (under 5 minutes on 2 CPU cores).
test: setup
	$(PY) -m pytest -q --durations=25 --timeout=300

# The slow tier: training subprocesses, notebooks, DDP, Optuna sweeps, the command line.
test-slow: setup
	$(PY) -m pytest -q -m "slow or integration" --timeout=1800

# What CI runs: the default tier with timings and a per-test time limit.
lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: setup
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

# Regenerate environment.lock from pyproject.toml (core + all extras) and requirements.in (the target's exact
# torch pins), then hash it for the target (tools/hash_lock.py: pip's own resolver reports the sha256 of each
# file it would install here; pip-compile --generate-hashes would hash every platform's files, over an hour).
# Same inputs, same index -> same lock (pip-compile keeps the pins already in the file). The tools (pip and
# pip-tools, pinned) have their own small venv: locking needs neither the environment it describes nor a
# working lock. pip-compile resolves for the Python it runs on, so that must be the target's (3.11).
LOCK_VENV ?= .venv-lock

$(LOCK_VENV)/.tools: Makefile
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11) and "make lock: environment.lock targets Python 3.11 (make lock PYTHON=python3.11)")'
	$(LOCK_VENV)/bin/pip install --quiet "pip==$(PIP_VERSION)" "pip-tools==$(PIP_TOOLS_VERSION)"
	touch $@

lock: $(LOCK_VENV)/.tools
	CUSTOM_COMPILE_COMMAND="make lock" $(LOCK_VENV)/bin/pip-compile --quiet --allow-unsafe --all-extras \
	  --strip-extras --no-emit-index-url --no-emit-find-links \
	  --output-file environment.lock pyproject.toml requirements.in
	$(LOCK_VENV)/bin/python tools/hash_lock.py environment.lock
	cat .lock-header environment.lock > environment.lock.tmp && mv environment.lock.tmp environment.lock
