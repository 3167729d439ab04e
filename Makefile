PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-fast lint clean viewer blender-addon test-blender blender-screenshot

# the web viewer (viewer/ -> service/static/), built whenever npm exists; without it the API still runs
NPM := $(shell command -v npm 2>/dev/null)
VIEWER_BUILT := service/static/index.html
VIEWER_IF_NPM := $(if $(NPM),$(VIEWER_BUILT))

$(STAMP): pyproject.toml constraints.txt
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

viewer/node_modules/.package-lock.json: viewer/package.json viewer/package-lock.json
	cd viewer && npm ci --no-audit --no-fund

$(VIEWER_BUILT): viewer/node_modules/.package-lock.json viewer/vite.config.js viewer/index.html $(wildcard viewer/src/*)
	cd viewer && npm run build

viewer: $(VIEWER_BUILT)

run: $(STAMP) $(VIEWER_IF_NPM)
	$(BIN)/quadfield serve --host 127.0.0.1 --port 8000

test: $(STAMP) $(VIEWER_IF_NPM)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

# the edit loop: everything but the end-to-end checks marked slow
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check core service training tests bench clients

# the Blender add-on zip (clients/blender/ plus a copy of clients/quadfield_client.py); standard library only
BLENDER_ADDON := dist/quadfield_blender.zip

$(BLENDER_ADDON): clients/build_blender_addon.py clients/quadfield_client.py $(wildcard clients/blender/*.py)
	$(PYTHON) clients/build_blender_addon.py $@

blender-addon: $(BLENDER_ADDON)

# the add-on inside real Blender: bpy from PyPI ('Blender as a Python module', Python 3.11) in its own venv,
# never in .venv; tests/test_blender_addon.py runs it against a live server (QUADFIELD_BPY_PYTHON)
BPY_VERSION ?= 4.2.0
BPY_VENV := build/bpy-venv

$(BPY_VENV)/.installed: $(STAMP)
	rm -rf $(BPY_VENV)
	$(BIN)/python -m venv $(BPY_VENV)
	$(BPY_VENV)/bin/pip install bpy==$(BPY_VERSION)
	touch $@

test-blender: $(STAMP) $(BPY_VENV)/.installed
	QUADFIELD_BPY_PYTHON=$(CURDIR)/$(BPY_VENV)/bin/python $(BIN)/python -m pytest -q tests/test_blender_addon.py $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info viewer/node_modules service/static

# docs/blender_addon.png: the add-on at work in real Blender with a window (Debian's `blender`, 3.4, on a
# 1400x900 Xvfb screen: apt install blender xvfb; event simulation picks the sidebar's tab and widens it): a
# `quadfield serve` on a free loopback port, clients/blender_screenshot.py installs the zip, quadrangulates the
# MakeHuman body from the panel and takes screen.screenshot; learned when models/default.pt is there, else curvature
BLENDER ?= blender
SCREENSHOT ?= docs/blender_addon.png
SCREENSHOT_METHOD ?= $(if $(wildcard models/default.pt),learned,curvature)
SCREENSHOT_TARGET ?= 3000

blender-screenshot: $(STAMP) $(BLENDER_ADDON)
	@set -e; tmp=$$(mktemp -d); pid=; \
	trap 'status=$$?; test -z "$$pid" || { kill $$pid; wait $$pid || true; } 2>/dev/null; rm -rf "$$tmp"; exit $$status' EXIT; \
	port=$$($(BIN)/python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'); \
	url=http://127.0.0.1:$$port; \
	QUADFIELD_DATA_DIR="$$tmp/data" QUADFIELD_WORKERS=1 $(BIN)/quadfield serve --host 127.0.0.1 --port $$port \
		>"$$tmp/server.log" 2>&1 & pid=$$!; \
	$(BIN)/python -c 'import sys, time, urllib.request as u; exec("for _ in range(400):\n try: u.urlopen(sys.argv[1] + \"/healthz\", timeout=2); break\n except OSError: time.sleep(0.3)\nelse: sys.exit(\"quadfield serve is not up\")")' $$url \
		|| { cat "$$tmp/server.log"; exit 1; }; \
	echo "quadfield serve on $$url (method $(SCREENSHOT_METHOD))"; \
	BLENDER_USER_SCRIPTS="$$tmp/scripts" BLENDER_USER_CONFIG="$$tmp/config" TMPDIR="$$tmp" \
		xvfb-run -a -s "-screen 0 1400x900x24" $(BLENDER) --factory-startup --enable-event-simulate \
		--python clients/blender_screenshot.py -- --server $$url --zip $(BLENDER_ADDON) --out $(SCREENSHOT) \
		--method $(SCREENSHOT_METHOD) --target $(SCREENSHOT_TARGET) \
		|| { echo "--- server log"; tail -40 "$$tmp/server.log"; exit 1; }
