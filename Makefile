PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed
LINT_STAMP := $(VENV)/.lint-installed
MIN_VENV := .venv-min
RL_VENV := .venv-rl

.PHONY: demo test soak test-min test-rl bench docs lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test,dask]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/slungload demo --out results

test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -n auto -q -m "not soak"

# The results store's fault soaks (50 SIGKILLs of a study, 10 Dask workers killed): minutes.
soak: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -n auto -q -m soak

# The oldest releases pyproject.toml allows: uv's `--resolution lowest-direct` installs every
# direct dependency at its lower bound (pip has no such mode). The venv is made anew whenever
# pyproject.toml changes, so nothing newer is left over from an earlier install.
$(MIN_VENV)/.installed: pyproject.toml
	rm -rf $(MIN_VENV)
	$(PYTHON) -m venv $(MIN_VENV)
	$(MIN_VENV)/bin/python -m pip install --quiet "uv>=0.5"
	$(MIN_VENV)/bin/uv pip install --quiet --python $(MIN_VENV)/bin/python --resolution lowest-direct -e ".[test]"
	touch $@

# The fast part of the suite on those releases; the bitwise comparisons with recordings made
# on the newest releases are left out, and the Dask tests skip (no dask extra).
test-min: $(MIN_VENV)/.installed
	OPENBLAS_NUM_THREADS=1 $(MIN_VENV)/bin/python -m pytest -n auto -q -m "not slow and not bitwise"

# The extra rl (stable-baselines3 on torch) in a venv of its own, so that .venv stays light.
# torch==2.13.0 goes first: it is the CPU build (a plain `pip install torch` fetches the
# multi-GB CUDA one), and the extra's lower bounds keep it.
$(RL_VENV)/.installed: pyproject.toml
	test -x $(RL_VENV)/bin/python || $(PYTHON) -m venv $(RL_VENV)
	$(RL_VENV)/bin/python -m pip install --quiet "torch==2.13.0"
	$(RL_VENV)/bin/python -m pip install --quiet -e ".[test,rl]"
	touch $@

# Train -> export -> a study row on a short training, its reproduction and its resumption,
# and the NumPy forward against stable-baselines3's (the tests marked rl; `make test` skips them).
test-rl: $(RL_VENV)/.installed
	OPENBLAS_NUM_THREADS=1 $(RL_VENV)/bin/python -m pytest -n auto -q -m rl

$(DOCS_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test,dask,docs]"
	touch $(DOCS_STAMP)

# The HTML documentation (docs/_build/html): the conventions, the API reference and the
# example gallery (sphinx-gallery runs every script in examples/ and shows its output and
# figures; a failing example fails the build). Every Sphinx warning is an error. The
# generated pages go first, so every example runs anew.
docs: $(DOCS_STAMP)
	rm -rf docs/_build docs/api/generated docs/gallery docs/sg_execution_times.rst
	$(BIN)/sphinx-build -W --keep-going -q -b html docs docs/_build/html

$(LINT_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test,dask,lint]"
	touch $(LINT_STAMP)

# ruff (pyflakes, pycodestyle, import order, bugbear, ...: [tool.ruff] in pyproject.toml) over
# the package, the tests and the examples; mypy ([tool.mypy]) over the package, with the
# dependencies installed so their types are checked too; then the grep lists every
# `# type: ignore[code]` not followed on its line by `  # why`. All three run, so one
# call shows every finding; any finding fails the target.
lint: $(LINT_STAMP)
	@status=0; \
	$(BIN)/ruff check slungload tests examples || status=1; \
	$(BIN)/mypy || status=1; \
	if grep -rnE '# type: ignore(\[[^]]*\])?[[:space:]]*$$' slungload; then \
		echo 'each "# type: ignore[code]" above needs "  # why" after it on its line'; status=1; \
	fi; \
	exit $$status

bench: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/slungload bench --json results/bench.json

clean:
	rm -rf $(VENV) $(MIN_VENV) $(RL_VENV) results docs/_build docs/api/generated docs/gallery docs/sg_execution_times.rst .mypy_cache .ruff_cache
