# Two commands on a fresh machine:
#   make demo   install into .venv and run the main job on built-in demo data:
#               a synthetic tile -> detect -> segment -> measure and judge every ramp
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
	$(BIN)/rampgis synth $(DEMO_OUT) --tiles 1 --seed 7 --no-progress
	$(BIN)/rampgis detect $(DEMO_OUT)/tile_000_unlabeled.laz -o $(DEMO_OUT)/detections.gpkg \
	  --crops $(DEMO_OUT)/detected --no-progress
	mkdir -p $(DEMO_OUT)/labeled $(DEMO_OUT)/records
	for crop in $(DEMO_OUT)/detected/*.laz; do \
	  name=$$(basename $$crop .laz); \
	  $(BIN)/rampgis segment $$crop -o $(DEMO_OUT)/labeled/$$name.laz && \
	  $(BIN)/rampgis measure $(DEMO_OUT)/labeled/$$name.laz \
	    --json $(DEMO_OUT)/records/$$name.json --plot $(DEMO_OUT)/records/$$name.png \
	    || echo "$$name: not measured (see the message above)"; \
	done
	@echo "records: $(DEMO_OUT)/records/*.json (status, measurements, corners)"

test: install-test
	$(BIN)/ruff check rampgis tests bench
	$(BIN)/python -m pytest -q -p no:cacheprovider

# mutation testing of the core modules (minutes per module; not part of CI)
mutate: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[mutate]'
	$(BIN)/python bench/mutate.py $(MODULES)

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache
