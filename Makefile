# Two entry points: `make demo` and `make test`. Each creates .venv and installs what it needs.
# Also: `make lint` (ruff, as CI runs it) and `make test-fast` (the suite without the slow tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# Debian packages: an OpenGL backend for MuJoCo's offscreen renderer (EGL, Mesa's software
# rasteriser) and, for the tests, Chromium to open the interactive viewer. Installed when missing
# and possible; without them the pictures fall back to matplotlib and the browser test skips.
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6
TEST_PACKAGES := $(GL_PACKAGES) chromium fonts-dejavu-core

.PHONY: demo test test-fast lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[all]'
	touch $(STAMP)

demo: $(STAMP)
	@bash tools/system-packages.sh $(GL_PACKAGES)
	$(BIN)/tracktrav demo

test: $(STAMP)
	@bash tools/system-packages.sh $(TEST_PACKAGES)
	$(BIN)/python -m pytest -q

# a quick local loop: everything but the tests marked slow (make test and CI run those too)
test-fast: $(STAMP)
	@bash tools/system-packages.sh $(TEST_PACKAGES)
	$(BIN)/python -m pytest -q -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check src tests

bench: $(STAMP)
	@bash tools/system-packages.sh $(GL_PACKAGES)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .ruff_cache
