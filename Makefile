# bvlos: every target creates the virtual environment and installs the project when it is missing.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin
AREA   ?= helsinki
# make routes: every area of pipeline/areas/, or AREAS="a b c"; WORKERS=N for N Dask workers
AREAS  ?= $(basename $(notdir $(wildcard pipeline/areas/*.toml)))
STAMP  := $(VENV)/.installed

.PHONY: route routes test lint docs bench nightly clean scenario

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,lint,dask,docs]'
	@touch $(STAMP)

route: $(STAMP)
	$(BIN)/bvlos route pipeline/areas/$(AREA).toml --out build/$(AREA)

routes: $(STAMP)
	$(BIN)/bvlos batch $(foreach a,$(AREAS),pipeline/areas/$(a).toml) --out build $(if $(WORKERS),--workers $(WORKERS))

test: $(STAMP)
	$(BIN)/python -m pytest -n auto

lint: $(STAMP)
	$(BIN)/ruff check src tests pipeline
	$(BIN)/ruff format --check src tests pipeline
	$(BIN)/mypy

# The mkdocs site (mkdocs.yml; API pages from the docstrings) in build/site; a warning fails it.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict -d build/site

bench: $(STAMP)
	$(BIN)/python pipeline/bench.py

# The property-based tests with 16 times the examples (hypothesis profile "nightly").
nightly: $(STAMP)
	BVLOS_HYPOTHESIS_PROFILE=nightly $(BIN)/python -m pytest tests/test_properties.py -q

# Regenerates the documented tower and no-fly scenario of sample_data/helsinki/ from the OSM extract.
scenario: $(STAMP)
	$(BIN)/python pipeline/scripts/make_helsinki_scenario.py

clean:
	rm -rf build
