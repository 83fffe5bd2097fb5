# Two commands on a fresh machine:
#   make demo   install into .venv and run the main job on built-in demo data:
#               synthetic tiles -> rampgis assess -> ramps.gpkg + ramps_map.png
#   make test   install into .venv (with test extras) and run ruff + the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= demo_out

.PHONY: demo test mutate install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'

demo: install
	$(BIN)/rampgis demo -o $(DEMO_OUT)

test: install-test
	$(BIN)/ruff check rampgis tests bench
	$(BIN)/python -m pytest -q -p no:cacheprovider

# mutation testing of the core modules (minutes per module; not part of CI)
mutate: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[mutate]'
	$(BIN)/python bench/mutate.py $(MODULES)

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache
