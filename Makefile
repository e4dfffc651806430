# Quick start: `make demo` and `make test` each do all the set-up on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the operator page's tests drive Debian's chromium (Playwright's own browser download is not used)
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# the stand's firmware (firmware/stand): Debian's AVR toolchain and simavr, as the browser tests' chromium
AVR_PACKAGES := gcc-avr avr-libc simavr libsimavr-dev libelf-dev pkg-config
AVR_STAMP := /usr/include/simavr/sim_avr.h

.PHONY: demo test bench lint install clean protos serve firmware

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

$(CHROMIUM):
	@command -v apt-get >/dev/null || { echo "error: the browser tests need Debian's chromium at $(CHROMIUM)"; exit 1; }
	$(SUDO) apt-get install -y --no-install-recommends chromium || \
	  { $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends chromium; }

$(AVR_STAMP):
	@command -v apt-get >/dev/null || { echo "error: the stand firmware needs Debian's $(AVR_PACKAGES)"; exit 1; }
	$(SUDO) apt-get install -y --no-install-recommends $(AVR_PACKAGES) || \
	  { $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends $(AVR_PACKAGES); }

# the image to flash (firmware/stand/build/stand.hex) and the emulator harness; prints flash and RAM use
firmware: $(AVR_STAMP)
	$(MAKE) -C firmware/stand

demo: $(STAMP)
	$(BIN)/bench showcase --out demo-out

# five workers on two cores: three fly the real-time flights (mostly waiting on the clock), two run
# the CPU-bound rest, one per core, and never a flight (tests/scheduling.py)
# PYTHONDONTWRITEBYTECODE is set on these machines: unset for the suite, the hundreds of Python
# processes it starts (workers, CLI runs, services) reuse the bytecode the first one compiled
test: $(STAMP) $(CHROMIUM) firmware
	PYTHONDONTWRITEBYTECODE= BENCH_REQUIRE_FIRMWARE=1 $(BIN)/python -m pytest -q -n 5 --dist loadgroup

lint: $(STAMP)
	$(BIN)/ruff check bench tests benchmarks
	$(BIN)/ruff format --check bench tests benchmarks
	$(BIN)/mypy

serve: $(STAMP)
	$(BIN)/bench serve

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run_all

protos: $(STAMP)
	$(BIN)/python -m bench.telemetry.build_protos

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache firmware/stand/build
