# lerobot-embodied: `make test` and `make demo` do all setup on a fresh machine with Python 3.12 (uv optional).
PYTHON ?= python3
UV := UV_PYTHON_DOWNLOADS=never $(PYTHON) -m uv
VENV := .venv
# Offline, reproducible, CPU-friendly settings for every test and demo process.
RUN_ENV := HF_HUB_OFFLINE=1 MUJOCO_GL=egl OMP_NUM_THREADS=1 WANDB_MODE=disabled TOKENIZERS_PARALLELISM=false

.PHONY: setup test test-all lint demo bench bench-quick clean

# --compile-bytecode: every `lerobot` process (and every test that starts one) imports torch, transformers and
# LeRobot; where PYTHONDONTWRITEBYTECODE is set, nothing caches their bytecode and each start-up compiles it anew
# (import of lerobot.policies.factory: 27 CPU-s without, 12 with, 1-min load 3.2). uv compiles only what changed.
setup:
	@$(PYTHON) -m uv --version >/dev/null 2>&1 || $(PYTHON) -m pip install -q uv
	$(UV) sync --frozen --all-packages --extra ray --compile-bytecode

test: setup
	HF_HOME=$$(mktemp -d) $(RUN_ENV) $(VENV)/bin/python -m pytest -m "not slow" -q -n 2 --dist loadscope --durations=25

test-all: setup
	HF_HOME=$$(mktemp -d) $(RUN_ENV) $(VENV)/bin/python -m pytest -q

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# `lerobot demo` (lerobot_embodied/demo/): demos, BC vs DAgger, lerobot compare, push, reload by id, Rerun,
# demo_out/report.md. DEMO_ARGS passes key=value options, e.g. make demo DEMO_ARGS="seed=1 out=/tmp/demo".
DEMO_ARGS ?=
demo: setup
	$(RUN_ENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH bash examples/demo.sh $(DEMO_ARGS)

# Every bench/*.py, ratios against references measured in the same run, into bench/RESULTS.md (~30 min on 2 cores).
BENCH_THREADS ?= 2
bench: setup
	$(RUN_ENV) $(VENV)/bin/python bench/run_all.py --threads $(BENCH_THREADS) --write-results

bench-quick: setup
	$(RUN_ENV) $(VENV)/bin/python bench/run_all.py --quick --threads $(BENCH_THREADS)

clean:
	rm -rf demo_out .pytest_cache
