# Two entry points (see README): `make demo` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
EXTRAS ?= test,gan
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml pyproject.toml

.PHONY: setup demo test lint test-rust test-python chromium bench clean

# the marker names the extras, so asking for other extras installs them
comma := ,
MARKER := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))

setup: $(MARKER)

$(MARKER): $(RUST_SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $@

demo: setup
	$(BIN)/pavedem demo --overwrite

# lint first: it is the fastest to fail
test: setup lint test-rust test-python

# ruff (lint and format), rustfmt, clippy, mypy, and the extension's stub _core.pyi against the built module
lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(BIN)/mypy
	$(BIN)/python -m mypy.stubtest pavedem._core

test-rust:
	cargo test --release -p dem2d -p imaging-kernels

SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

# the report's browser test (tests/report) opens the page in headless Chromium: Debian's chromium, installed where missing
chromium:
	@test -n "$$PAVEDEM_CHROMIUM" || command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
		{ $(SUDO) apt-get update -q && $(SUDO) apt-get install -y -q chromium; }

test-python: setup chromium
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) target results
