# inferact — every entry point sets up .venv itself on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PRESET ?= smoke
MOTIONS ?=
RUN    ?=
MOTION ?=
ROOT   ?= $(if $(filter smoke,$(PRESET)),runs,runs/$(PRESET))
EXECUTOR ?= local
ADDRESS ?=
STORAGE ?=
export MUJOCO_GL ?= egl
export MESA_SHADER_CACHE_DISABLE ?= true
export JAX_COMPILATION_CACHE_DIR ?= $(CURDIR)/.cache/jax
export PYTHONUNBUFFERED := 1

.PHONY: setup demo test test-all bench bench-executors view view-compare clean help reproduce-table1 ablation-curves

help:
	@echo "make demo   - set up .venv if missing, then write a kinematic preview (video + Rerun recording) of a built-in motion"
	@echo "make test   - set up, then run the fast tests (not marked slow; before every commit, under 15 min on 2 cores)"
	@echo "make test-all - set up, then run every test, the slow end-to-end ones too (Ray, interrupts, resumes, learning; CI runs this)"
	@echo "make bench  - physics and PPO throughput benchmark (writes results/bench/)"
	@echo "make view RUN=runs/...  - open a run's Rerun recording"
	@echo "make view-compare MOTION=NAME [ROOT=runs or runs/PRESET]  - open the Table 1 comparison recording of a motion (reference + every method)"
	@echo "make reproduce-table1 [PRESET=smoke|cpu|paper] [MOTIONS=DIR] [EXECUTOR=local|ray] [ADDRESS=HEAD] [STORAGE=DIR]"
	@echo "                     - run (or reuse) the Table 1 suite; writes table1.md/.csv/.tex (EXECUTOR=ray: on a Ray cluster)"
	@echo "make ablation-curves [PRESET=smoke|cpu|paper] [MOTIONS=DIR] [EXECUTOR=...] [ADDRESS=...] [STORAGE=...]"
	@echo "                     - run (or reuse) the ablation suite; writes ablation_curves.png/.csv"
	@echo "make bench-executors - time the smoke suite on the local and the Ray executor (writes results/bench/)"

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,ray]'
	@touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(BIN)/inferact demo

test: setup
	$(BIN)/python -m pytest -q -m "not slow" --durations=15

test-all: setup
	$(BIN)/python -m pytest -q --durations=25

bench: setup
	$(BIN)/inferact bench --force

SUITE_ARGS = --preset $(PRESET) $(if $(MOTIONS),--motions $(MOTIONS),) --executor $(EXECUTOR) \
             $(if $(ADDRESS),--address $(ADDRESS),) $(if $(STORAGE),--storage $(STORAGE),)

# the cpu preset's cells train for hours each: make builds its table from the published cells (results/table1_cpu)
reproduce-table1: setup
	$(BIN)/inferact suite table1 $(SUITE_ARGS) $(if $(filter cpu,$(PRESET)),--no-train,)

ablation-curves: setup
	$(BIN)/inferact suite ablation $(SUITE_ARGS) $(if $(filter cpu,$(PRESET)),--no-train,)

bench-executors: setup
	$(BIN)/python scripts/bench_suite_executors.py

view: setup
	@test -n "$(RUN)" || (echo "usage: make view RUN=runs/<suite>/<method>/<motion>/s<seed>" && exit 2)
	$(BIN)/rerun $(RUN)/recording.rrd

view-compare: setup
	@test -n "$(MOTION)" || (echo "usage: make view-compare MOTION=<motion name, e.g. sit_h0.45_s0> [ROOT=runs]" && exit 2)
	@test -f $(ROOT)/table1/compare/$(MOTION)/comparison.rrd || (echo "error: no $(ROOT)/table1/compare/$(MOTION)/comparison.rrd; run make reproduce-table1 first (it writes one per motion)" && exit 2)
	$(BIN)/rerun $(ROOT)/table1/compare/$(MOTION)/comparison.rrd

clean:
	rm -rf runs .cache
