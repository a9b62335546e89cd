# The two commands a new machine needs: `make demo` and `make test` (both set up .venv).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
LINTED := cellbrain tests examples benchmarks

.PHONY: install compile test test-all lint demo bench docs clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# CPU torch from this machine's wheel first; a plain `torch` would pull a CUDA build.
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	$(BIN)/python -m pip check
	touch $(STAMP)

# An editable install leaves the package uncompiled, and with PYTHONDONTWRITEBYTECODE set (as on
# this machine) every `cellbrain` process then compiles it again: ~0.25 s of a 1 s start-up.
compile: $(STAMP)
	$(BIN)/python -m compileall -q cellbrain

install: compile

lint: install
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)
	$(BIN)/mypy

# The default suite on every core (`-n auto`): each worker takes the next test when it is free.
# `make test-all` (the slow end-to-end runs too, some paced by the wall clock) runs one test at a time.
test: lint
	$(BIN)/pytest -n auto --dist worksteal

test-all: lint
	$(BIN)/pytest -m ''

demo: install
	$(BIN)/cellbrain simulate --policy rules --episodes 3 --seed 7
	$(BIN)/python examples/flag_assembly.py 3

docs: install
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

bench: install
	@for f in benchmarks/*.py; do echo "== $$f" >&2; $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) build dist site .mypy_cache .pytest_cache .ruff_cache
