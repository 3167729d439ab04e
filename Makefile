PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-fast lint clean viewer blender-addon test-blender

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
