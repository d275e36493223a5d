# hp115id: `make all` sets up .venv and runs the pipeline; `make test` sets up and runs the checks.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEVSTAMP := $(VENV)/.installed-dev
HP     := $(BIN)/hp115id
RAW    := data/raw/hp115
AIRCRAFT := $(RAW)/aircraft.toml
PROC   := data/processed/hp115
FIG    := reports/figures

.DEFAULT_GOAL := help
.PHONY: help setup all pipeline test lint typecheck layers docs pytest bench data clean

help: ## Show this help
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | sort | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  make %-10s %s\n", $$1, $$2}'

# The pipeline needs hp115id alone; the checks add the dev tools and dask (the distributed
# extra). uv (a PyPI package, installed into the venv by pip once) installs the packages: it
# resolves and links from its cache in seconds where pip takes most of a minute.
UV      := $(BIN)/uv
UVPIP   := $(UV) pip install --quiet --python $(BIN)/python

$(UV):
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check uv

$(STAMP): pyproject.toml | $(UV)
	$(UVPIP) -e .
	@touch $@

$(DEVSTAMP): $(STAMP)
	$(UVPIP) -e '.[dev,distributed]'
	@touch $@

setup: $(DEVSTAMP) ## Create .venv and install hp115id with its dev and distributed extras

all: $(STAMP) pipeline ## Set up, then run the whole pipeline on the bundled data and write the reports

# The stages of each pipeline file are Make rules generated from it (hp115id run --makefile):
# one rule per stage output, with the files it reads, the package modules its result depends
# on it and its command as prerequisites. Make only asks: `hp115id run --stage NAME` compares
# the sha256 of those files with the last run, runs the stage when they differ and otherwise
# touches its output. Twin Otter, ATTAS and the FVSysID turbulence case read HP115ID_REFERENCE_DATA (never
# copied); their stages say so and do nothing when it is absent.
BUILD  := .build
PIPES  := hp115 twin_otter
ifneq ($(filter pipeline-%,$(MAKECMDGOALS)),)
-include $(foreach p,$(PIPES),$(BUILD)/$(p).mk)
endif

$(BUILD)/%.mk: pipelines/%.toml src/hp115id/pipeline.py src/hp115id/pipeline_config.py \
  src/hp115id/estimation/settings.py $(STAMP)
	@mkdir -p $(BUILD)
	$(HP) run $< --makefile > $@.tmp && mv $@.tmp $@

# Two stages at a time (the machine has 2 cores); each stage's own progress is silenced.
pipeline: $(STAMP)
	@$(MAKE) --no-print-directory -j2 $(foreach p,$(PIPES),pipeline-$(p))
	@for p in $(PIPES); do echo "== pipelines/$$p.toml"; $(HP) run pipelines/$$p.toml --summary; done

test: $(DEVSTAMP) lint typecheck layers docs pytest ## Set up, then ruff, mypy, the import layers, the docs and pytest

lint: $(DEVSTAMP)
	$(BIN)/ruff check src tests benchmarks examples

layers: $(DEVSTAMP) ## Check the import layers (import-linter contracts in pyproject.toml)
	$(BIN)/lint-imports

typecheck: $(DEVSTAMP)
	$(BIN)/mypy

pytest: $(DEVSTAMP)
	$(BIN)/pytest -q

bench: $(DEVSTAMP) ## Run the benchmarks (ratios against baselines run in the same process)
	$(BIN)/python benchmarks/run.py

data: $(STAMP) ## Regenerate the bundled synthetic records in data/raw/hp115
	$(HP) bundle-data --aircraft $(AIRCRAFT) --out $(RAW)

clean: ## Remove generated outputs (never data/raw)
	rm -rf data/processed reports/figures reports/*.html reports/*.pdf reports/*_headline.md \
	  $(BUILD) .pytest_cache .mypy_cache .ruff_cache .hypothesis

docs: $(DEVSTAMP) ## Build the documentation site into docs/_build/html (warnings are errors)
	$(BIN)/sphinx-build -q -W --keep-going -b html docs docs/_build/html
