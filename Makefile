# Two commands on a fresh machine:
#   make demo   install into .venv and run the main job on built-in demo data
#   make test   install into .venv (with test extras) and run ruff + the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= demo_out

.PHONY: demo test install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'

demo: install
	$(BIN)/rampgis synth $(DEMO_OUT) --tiles 1 --seed 7 --no-progress
	mkdir -p $(DEMO_OUT)/records
	for crop in $(DEMO_OUT)/crops/*.laz; do \
	  name=$$(basename $$crop .laz); \
	  $(BIN)/rampgis measure $$crop --json $(DEMO_OUT)/records/$$name.json \
	    --plot $(DEMO_OUT)/records/$$name.png || exit 1; \
	done

test: install-test
	$(BIN)/ruff check rampgis tests bench
	$(BIN)/python -m pytest -q -p no:cacheprovider

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache
