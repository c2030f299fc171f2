# One entry for set-up, the main job and the tests. Every target creates .venv from environment.lock when missing.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
export NO_ALBUMENTATIONS_UPDATE := 1
export WANDB_MODE ?= offline

.PHONY: setup run test test-slow lock bench

setup: $(VENV)/.installed

$(VENV)/.installed: environment.lock pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade "pip>=24"
	$(VENV)/bin/pip install --quiet -r environment.lock
	$(VENV)/bin/pip install --quiet --no-deps -e .
	touch $@

# The main job: the whole pipeline on the built-in phantom (trains tiny models on first use, then reuses them).
run: setup
	$(PY) -m angionav.demo

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

bench: setup
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

# Regenerate environment.lock from requirements.in (needs pip-tools in the venv).
lock: setup
	$(VENV)/bin/pip install --quiet pip-tools
	$(VENV)/bin/pip-compile --quiet --no-emit-index-url --no-emit-find-links --strip-extras -o environment.lock requirements.in
