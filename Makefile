# lerobot-embodied: `make test` and `make demo` do all setup on a fresh machine with Python 3.12 (uv optional).
PYTHON ?= python3
UV := UV_PYTHON_DOWNLOADS=never $(PYTHON) -m uv
VENV := .venv
# Offline, reproducible, CPU-friendly settings for every test and demo process.
RUN_ENV := HF_HUB_OFFLINE=1 MUJOCO_GL=egl OMP_NUM_THREADS=1 WANDB_MODE=disabled TOKENIZERS_PARALLELISM=false

.PHONY: setup test test-all lint demo clean

setup:
	@$(PYTHON) -m uv --version >/dev/null 2>&1 || $(PYTHON) -m pip install -q uv
	$(UV) sync --frozen --all-packages

test: setup
	HF_HOME=$$(mktemp -d) $(RUN_ENV) $(VENV)/bin/python -m pytest -m "not slow" -q

test-all: setup
	HF_HOME=$$(mktemp -d) $(RUN_ENV) $(VENV)/bin/python -m pytest -q

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

demo: setup
	$(RUN_ENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH bash examples/demo.sh

clean:
	rm -rf demo_out .pytest_cache
