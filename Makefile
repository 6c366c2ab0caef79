# Two commands are the contract (see README): `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run follow test test-fast browser bench lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

## Set up and run the main job: sil-vessel + guidance-service over MAVLink and Zenoh (writes out/demo).
run: $(STAMP)
	$(VENV)/bin/sil-demo --out out/demo

## The in-process path-following demo of the control core (writes out/follow).
follow: $(STAMP)
	$(VENV)/bin/guidance-sim follow --out out/follow

## Debian's Chromium for the dashboard's browser test (installed when root and apt-get exist;
## otherwise that test skips, naming the missing package).
browser:
	@if [ ! -x /usr/bin/chromium ] && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's chromium for the browser test"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	fi

## Set up and run the whole test suite.
test: $(STAMP) browser
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -n 2 -q

## The unit and integration tiers only (tests/conftest.py, docs/testing.md): the development loop.
test-fast: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -n 2 -q -m "unit or integration"

## Benchmarks: prints a table of medians, hot and in situ (docs/performance.md).
bench: $(STAMP)
	$(PY) -m benchmarks

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) out .pytest_cache
