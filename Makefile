# The two set-up commands of README.md: `make demo` and `make test`.
# Both create .venv on first use and install groundling into it (editable, with dev tools).

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo daemon-demo test lint install bench clean

$(BIN)/groundling: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $@

install: $(BIN)/groundling

demo: install
	PATH="$(abspath $(BIN)):$$PATH" scripts/demo.sh

daemon-demo: install
	PATH="$(abspath $(BIN)):$$PATH" scripts/daemon_demo.sh

test: install
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder -m 'not serial'; parallel=$$?; $(BIN)/python -m pytest -q -m serial; serial=$$?; test $$parallel -eq 0 && test $$serial -eq 0

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

bench: install
	$(BIN)/python bench/tree_overhead.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache demo-audio demo.pgn
