# fluidamp: `make run` and `make test` are all a user needs (README).
# Both create a local virtual environment in .venv and build the Rust
# extension into it; nothing is installed outside the repository.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: run test build venv bench clean

$(VENV)/.deps: requirements-dev.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements-dev.txt
	touch $@

venv: $(VENV)/.deps

build: venv
	$(VENV)/bin/maturin develop --release -q

run: build
	$(VENV)/bin/fluidamp reproduce --out results

test: build
	cargo test --release
	$(PY) -m pytest -q tests

clean:
	rm -rf $(VENV) target results
