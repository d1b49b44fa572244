# Two commands do all set-up on a fresh Debian machine:  make demo  and  make test.
# Both are idempotent: the venv is rebuilt only when pyproject.toml changes.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSSTAMP := $(VENV)/.sysdeps
SAMPLE ?= samples/office.laz
DEMO_OUT ?= build/demo

.PHONY: demo test env sysdeps samples bench blender-addon clean compile

env: $(STAMP)

# System packages: libusb-1.0-0 (Open3D needs it at import time), gdal-bin (ogrinfo, the
# independent DXF reader in the tests), nodejs + npm (web-ifc, the independent IFC reader),
# chromium (headless, renders the deviation report.html in its test).
# Installed with apt-get only when missing (as root, else with sudo).
$(SYSSTAMP):
	@mkdir -p $(VENV)
	@missing=""; \
	ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || missing="$$missing libusb-1.0-0"; \
	command -v ogrinfo >/dev/null 2>&1 || missing="$$missing gdal-bin"; \
	command -v node >/dev/null 2>&1 || missing="$$missing nodejs"; \
	command -v npm >/dev/null 2>&1 || missing="$$missing npm"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi
	@touch $@

$(STAMP): pyproject.toml $(wildcard tests/webifc/package.json) $(SYSSTAMP)
	@test -x $(BIN)/python || $(PY) -m venv $(VENV) || python3 -m venv $(VENV)
	@# -qq: errors only (the machine's pip config may warn about every index location it skips)
	$(BIN)/python -m pip install -qq --upgrade pip
	$(BIN)/python -m pip install -qq -e '.[test,deviation,cluster,train,blender]'
	@if [ -f tests/webifc/package.json ]; then npm install --silent --no-audit --no-fund --prefix tests/webifc; fi
	@$(BIN)/python -m pip check | grep -v 'bpy 5.0.1 is not supported on this platform' | grep -v '^No broken' && exit 1 || true
	@touch $@

# Byte-compile pcrecon (an editable install is not compiled by pip, and some environments set
# PYTHONDONTWRITEBYTECODE, which would recompile every module on every run: ~0.1 s per command).
compile: $(STAMP)
	@$(BIN)/python -m compileall -q pcrecon

demo: compile
	$(BIN)/pcrecon-ifc info $(SAMPLE)
	$(BIN)/pcrecon-ifc build $(SAMPLE) -o $(DEMO_OUT)
	@echo "demo outputs are in $(abspath $(DEMO_OUT))"

test: $(STAMP) bsi-venv
	$(BIN)/python -m pytest -q

samples: $(STAMP)
	$(BIN)/python -m pcrecon.synth.samples samples

bench: compile
	$(BIN)/python bench/run_all.py

# One installable Blender extension zip per platform and Python (wheels bundled, numpy and Open3D
# excluded), in dist/: Python 3.11 for Blender 4.2-5.0, Python 3.13 for Blender 5.1+
blender-addon: $(STAMP)
	$(BIN)/python blender_addon/build_extension.py --python 3.11 --platform linux-x64 --platform windows-x64 --platform macos-arm64
	$(BIN)/python blender_addon/build_extension.py --python 3.13 --platform linux-x64 --platform windows-x64 --platform macos-arm64

clean:
	rm -rf build .pytest_cache

# buildingSMART's IFC validation rules (../shared/tools, tests/test_ifc_rules.py) need ifcopenshell
# 0.8.x, so they get a venv of their own; made once (stamp), quietly, only when the rules are there.
BSI_VENV := .venv-bsi
BSI_REQ := ../shared/tools/ifc-gherkin-rules/requirements-pinned.txt
.PHONY: bsi-venv
bsi-venv:
	@if [ -f $(BSI_REQ) ] && [ ! -f $(BSI_VENV)/.installed ]; then \
	  echo "making $(BSI_VENV) for the buildingSMART rules"; \
	  (test -x $(BSI_VENV)/bin/python || $(PY) -m venv $(BSI_VENV) || python3 -m venv $(BSI_VENV)) && \
	  $(BSI_VENV)/bin/python -m pip install -q -r $(BSI_REQ) 2>&1 | grep -v "^WARNING: Location" ; \
	  $(BSI_VENV)/bin/python -c "import ifcopenshell, behave" && touch $(BSI_VENV)/.installed; \
	fi
