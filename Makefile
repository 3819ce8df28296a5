# The two commands of the README: `make demo` (the main job, end to end) and
# `make test` (`make lint`, then the test suite). Both create or reuse the virtual
# environment .venv.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
EXTRAS ?= dev,plot,dask,rl,cpsat,sb3,ros,formats

.PHONY: demo test test-fast test-all bench lint clean docs

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[$(EXTRAS)]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) examples/demo.py

test: lint
	$(PY) -m pytest -q -m "not slow" --doctest-modules --durations=15 coverage_opt solvers problems tests

# A quick subset (no lint, about 25 s): the tests marked `fast` and most doctests; it
# runs code of every module (tests/fast_coverage.py checks that).
test-fast: $(STAMP)
	$(PY) -m pytest -q -m fast --doctest-modules coverage_opt solvers problems tests

test-all: $(STAMP)
	$(PY) -m pytest -q -m "slow or not slow" --doctest-modules --durations=15 coverage_opt solvers problems tests

# The documentation site (Sphinx, numpydoc, sphinx-gallery) into docs/_build/html;
# warnings are errors. The docs extra is installed on top of the test environment.
DOCS_STAMP := $(VENV)/.docs-installed

$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(PY) -m pip install -q -e ".[$(EXTRAS),docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	rm -rf docs/_build docs/generated docs/auto_examples
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

# ruff; the layer contracts of pyproject.toml ([tool.importlinter]; the test suite
# also fails on any import cycle); the type check ([tool.mypy]); the docstrings of
# every public object ([tool.numpydoc_validation]).
SOURCES = $(shell find coverage_opt solvers problems -name '*.py' -not -path '*/__pycache__/*' | sort)

lint: $(STAMP)
	$(PY) -m ruff check coverage_opt solvers problems tests examples
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m mypy
	$(PY) -m numpydoc lint $(SOURCES)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache docs/_build docs/generated docs/auto_examples
