PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-fast lint clean viewer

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

clean:
	rm -rf $(VENV) build *.egg-info viewer/node_modules service/static
