# Two commands for a fresh machine:  `make demo` runs the product, `make test` runs every test.
.PHONY: demo test install frontend chromium services

VENV   := .venv
PY     := $(VENV)/bin/python
PYTHON ?= python3

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $@

install: $(VENV)/.installed

frontend/node_modules/.installed: frontend/package-lock.json
	cd frontend && npm ci --no-audit --no-fund
	touch $@

frontend: install frontend/node_modules/.installed
	cd frontend && npm run build

# Debian's Chromium for the browser tests (Playwright cannot download browsers here).
chromium:
	@command -v /usr/bin/chromium >/dev/null || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq chromium; }

demo: frontend
	$(VENV)/bin/gausslab demo

test: frontend chromium
	cd frontend && npm test
	$(VENV)/bin/pytest
