# One-command set-up and runs. `make` = main job, `make test` = tests (both bootstrap .venv).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
NOTEBOOKS := notebooks/part1_trajectory_optimization.ipynb notebooks/part2_mpc.ipynb notebooks/bonus_positive_altitude.ipynb
export MPLBACKEND := Agg
export PYTHONHASHSEED := 0
# one BLAS thread: on a 2-core shared machine multithreaded BLAS only adds contention
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: all setup tex notebooks report test lint benchmark clean

all: setup notebooks report

$(VENV)/.installed: environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m pip install --quiet --no-deps -e .
	@echo "Compiling the QP solver's numba kernels (about a minute, once; cached in quadrotor_lib/engine/solver/qp/__pycache__)"
	$(PY) -c "from quadrotor_lib.engine.solver.qp import load_kernels; load_kernels()"
	touch $@

setup: $(VENV)/.installed

tex:
	bash tools/ensure_tex.sh

# Sync each notebook with its jupytext pair notebooks/*.py (the newer side wins), then execute
# it in place: regenerates figures/ (and the macros the report quotes). The notebooks are
# independent (each writes its own figures), so they run NOTEBOOK_JOBS at a time.
NOTEBOOK_JOBS ?= 2
notebooks: setup
	$(VENV)/bin/jupytext --sync $(NOTEBOOKS)
	printf '%s\n' $(NOTEBOOKS) | xargs -P $(NOTEBOOK_JOBS) -I{} $(VENV)/bin/jupyter nbconvert --to notebook \
	  --execute --inplace --ExecutePreprocessor.timeout=900 --ExecutePreprocessor.record_timing=False {}
	$(VENV)/bin/jupytext --sync $(NOTEBOOKS)  # sources unchanged; keeps each .py newer than its .ipynb

report: tex
	$(PY) tools/report.py build

lint: setup
	$(VENV)/bin/ruff check quadrotor_lib tests benchmarks tools notebooks

# The report's checks, pytest and nbval, writing nothing tracked (the notebooks' outputs go to a
# temporary folder); fails when the run changed the working tree (tools/run_tests.sh).
test: setup tex lint
	VENV=$(VENV) bash tools/run_tests.sh

# Benchmarks (not part of the tests): timings and the 1000-seed closed-loop studies -> benchmarks/results/
benchmark: setup
	$(PY) benchmarks/bench_sqp.py
	$(PY) benchmarks/bench_mpc.py
	$(PY) benchmarks/bench_robustness.py
	$(PY) benchmarks/bench_excursions.py
	$(PY) benchmarks/bench_safeguards.py
	$(PY) benchmarks/bench_push_phases.py

# also the numba kernels' cache: numba checks a cached kernel against its own module's source only, so after
# editing a kernel that other modules' kernels call (riccati's) they would run the old one until it is deleted
clean:
	rm -rf report/build .pytest_cache
	find quadrotor_lib -name '*.nbi' -delete -o -name '*.nbc' -delete
