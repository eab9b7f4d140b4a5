# `make test`, `make demo` and `make docs` each create .venv if it is missing and install the package with its dev extras.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test demo docs lint bench clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

# two pytest workers, a test file each at a time (module fixtures such as the live robot start
# once): most of the suite is numba compiling, one core per engine; 11 min instead of 16
test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts examples docs/gen
	$(BIN)/pytest -n 2 --dist loadfile

demo: $(STAMP)
	$(BIN)/gyrover reproduce --out report

# Regenerate every generated block of README.md and docs/*.md (docs/gen); not part of `test`.
docs: $(STAMP)
	$(BIN)/python -m docs.gen

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts examples docs/gen

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) report
