# One command sets everything up and runs: `make run` (the main job) or `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup run test test-fast check lint layers docs bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

run: setup
	$(BIN)/delaysched report --out out

# Every core: pytest-xdist, one module per worker at a time (module fixtures built once), the
# costliest modules first (tests/conftest.py orders them from tests/slow_tests.txt).
XDIST  := -n auto --dist loadscope --no-loadscope-reorder
test: setup
	$(BIN)/python -m pytest -q $(XDIST)

# The fast tier: every property on at least one small case, the costly end-to-end runs left out.
test-fast: setup
	$(BIN)/python -m pytest -q $(XDIST) -m "not slow"

# The habits CI keeps besides the tests: the linter and a docs build without warnings.
check: lint layers docs

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The import contracts of pyproject.toml: the layers and no import cycle (import-linter).
layers: setup
	$(BIN)/lint-imports --no-cache

docs: setup
	$(BIN)/python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html

bench: setup
	for b in tests/benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) out build *.egg-info docs/_build docs/api
