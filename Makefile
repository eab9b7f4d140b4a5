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

# Most of the suite is numba compiling, one core per engine: it runs on two pytest workers, a
# file each at a time (module fixtures start once). The tests that start the live programs or
# the console (their robots run in real time and fall behind on a busy machine) run after it,
# alone; the live system's in-process tests (mode machine, laws, messages, recorder, security)
# run with the rest.
LIVE_TESTS := tests/test_system_launcher.py tests/test_system_live.py tests/test_console_app.py \
	tests/test_console_browser.py tests/test_console_livesim.py tests/test_console_robot.py
test: $(STAMP)
	scripts/system-deps
	$(BIN)/ruff check src tests benchmarks scripts examples docs/gen
	$(BIN)/pytest -n 2 --dist loadfile $(addprefix --ignore=,$(LIVE_TESTS))
	$(BIN)/pytest $(LIVE_TESTS)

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
