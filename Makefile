# hp115id: `make all` sets up .venv and runs the pipeline; `make test` sets up and runs the checks.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
HP     := $(BIN)/hp115id
RAW    := data/raw/hp115
AIRCRAFT := $(RAW)/aircraft.toml
PROC   := data/processed/hp115
FIG    := reports/figures

.DEFAULT_GOAL := help
.PHONY: help setup all pipeline test lint typecheck pytest bench data clean

help: ## Show this help
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | sort | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $@

setup: $(STAMP) ## Create .venv and install hp115id with its dev extra

all: $(STAMP) pipeline ## Set up, then run the whole pipeline on the bundled data

pipeline: $(PROC)/raw-verified.txt $(PROC)/model_flight_a21.json $(FIG)/fig12_frequency_damping.png

$(PROC)/raw-verified.txt: $(STAMP) $(wildcard $(RAW)/*)
	@mkdir -p $(PROC)
	$(HP) verify-data $(RAW) > $@.tmp && mv $@.tmp $@

$(PROC)/model_flight_a21.json: $(STAMP) $(AIRCRAFT)
	@mkdir -p $(PROC)
	$(HP) model --aircraft $(AIRCRAFT) --alpha-deg 21 --variant flight --json > $@.tmp && mv $@.tmp $@

$(PROC)/modes_%.csv: $(STAMP) $(AIRCRAFT)
	$(HP) modes --aircraft $(AIRCRAFT) --variant $* --alpha-deg-from 2 --alpha-deg-to 32 --points 121 --out $@ --quiet

$(FIG)/fig12_frequency_damping.png: $(PROC)/modes_flight.csv $(PROC)/modes_simulator.csv
	$(HP) plot-modes flight=$(PROC)/modes_flight.csv simulator=$(PROC)/modes_simulator.csv --out $(FIG)/fig12_frequency_damping

test: $(STAMP) lint typecheck pytest ## Set up, then ruff, mypy and pytest

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP)
	$(BIN)/pytest -q

bench: $(STAMP) ## Run the benchmarks (ratios against baselines run in the same process)
	$(BIN)/python benchmarks/run.py

data: $(STAMP) ## Regenerate the bundled synthetic records in data/raw/hp115
	$(HP) bundle-data --aircraft $(AIRCRAFT) --out $(RAW)

clean: ## Remove generated outputs (never data/raw)
	rm -rf data/processed reports/figures .pytest_cache .mypy_cache .ruff_cache .hypothesis
