# Two commands on a fresh machine:
#   make demo   install into .venv and run the main job on built-in demo data:
#               synthetic tiles -> rampgis assess -> ramps.gpkg + ramps_map.png
#   make test   install into .venv (with test extras), the system packages some tests need
#               (tools/system_deps.sh), run ruff, the test suite and the QGIS plugin's tests
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= demo_out

.PHONY: demo test test-qgis system-deps plugin-zip mutate install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'

demo: install
	$(BIN)/rampgis demo -o $(DEMO_OUT)

test: install-test system-deps
	$(BIN)/ruff check rampgis tests bench qgis_plugin
	$(BIN)/python -m pytest -q -p no:cacheprovider
	bash qgis_plugin/run_tests.sh

# chromium, chromium-driver, gdal-bin, python3-qgis (apt, when root; else those tests skip)
system-deps:
	bash tools/system_deps.sh

# the QGIS plugin's tests alone, under Debian's QGIS (headless)
test-qgis: install
	bash qgis_plugin/run_tests.sh

# the installable QGIS plugin: dist/rampgis_qgis-<version>.zip
plugin-zip:
	$(PYTHON) qgis_plugin/build_zip.py

# mutation testing of the core modules (minutes per module; not part of CI)
mutate: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[mutate]'
	$(BIN)/python bench/mutate.py $(MODULES)

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache
