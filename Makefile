# softarm: two commands.  `make run` sets up and runs the main job; `make test` sets up
# and runs the test suite (inside a private network namespace where possible).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= fast,ros,plot,test,dask,docs

.PHONY: run test bench stress lint docs clean setup mutate

setup: $(STAMP)

$(STAMP): pyproject.toml setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[$(EXTRAS)]'
	$(PY) -c 'import softarm_model as sm; print(f"solver kernels compiled in {sm.warm_up():.0f} s")'
	touch $(STAMP)

run: $(STAMP)
	.ci/isolated $(PY) -m softarm_ros.demo

test: $(STAMP)
	SOFTARM_NO_SKIP=1 .ci/isolated $(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check softarm_model softarm_ros bench test docs launch
	$(VENV)/bin/mypy

docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -b html docs docs/_build/html

bench: $(STAMP)
	$(PY) bench/bench_solver.py
	$(PY) bench/bench_release.py
	$(PY) bench/bench_inverse.py
	$(PY) bench/bench_estimation.py
	.ci/isolated $(PY) bench/install_to_estimate.py

stress: $(STAMP)
	$(PY) bench/stress.py
	$(PY) bench/load_path.py

# Mutation testing (not in CI: hours on two cores): pyproject.toml [tool.mutmut] names the modules
# and the suites.  MUTANTS='softarm_model.calibration*' runs one module's mutants.
mutate: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[mutate]'
	mkdir -p mutants && touch mutants/COLCON_IGNORE    # colcon must not see its copies
	.ci/isolated $(VENV)/bin/mutmut run $(MUTANTS)
	$(VENV)/bin/mutmut results

clean:
	rm -rf $(VENV) build install log .pytest_cache .mypy_cache mutants docs/_build
