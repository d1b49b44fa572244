# Two commands do all set-up on a fresh Debian machine:  make demo  and  make test.
# Both are idempotent: the venv is rebuilt only when pyproject.toml changes.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSSTAMP := $(VENV)/.sysdeps
SAMPLE ?= samples/office.laz
DEMO_OUT ?= build/demo

.PHONY: demo test env sysdeps samples bench clean

env: $(STAMP)

# Open3D needs libusb-1.0 at import time; install it when missing (root, or sudo).
$(SYSSTAMP):
	@mkdir -p $(VENV)
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing system packages (libusb-1.0-0) ..."; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi
	@touch $@

$(STAMP): pyproject.toml $(wildcard tests/webifc/package.json) $(SYSSTAMP)
	@test -x $(BIN)/python || $(PY) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,blender]'
	@if [ -f tests/webifc/package.json ]; then npm install --silent --no-audit --no-fund --prefix tests/webifc; fi
	@$(BIN)/python -m pip check | grep -v 'bpy 5.0.1 is not supported on this platform' | grep -v '^No broken' && exit 1 || true
	@touch $@

demo: $(STAMP)
	$(BIN)/pcrecon-ifc info $(SAMPLE)
	$(BIN)/pcrecon-ifc build $(SAMPLE) -o $(DEMO_OUT)
	@echo "demo outputs are in $(abspath $(DEMO_OUT))"

test: $(STAMP)
	$(BIN)/python -m pytest -q

samples: $(STAMP)
	$(BIN)/python -m pcrecon.synth.samples samples

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf build .pytest_cache
