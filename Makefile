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
# extra). uv (a PyPI package) installs the packages: it resolves and links from its cache in
# seconds where pip takes most of a minute.
UV      := $(BIN)/uv
UVPIP   := $(UV) pip install --quiet --python $(BIN)/python
# Modules are byte-compiled when first imported (about 5 s of the pipeline's imports, against
# 12 s for compiling every installed file up front); where PYTHONDONTWRITEBYTECODE is set,
# nothing would be kept and every process would compile its imports again.
unexport PYTHONDONTWRITEBYTECODE

# The venv is made without pip (ensurepip takes seconds). uv itself is the one on PATH if
# there is one; else it is installed once per machine into UV_TOOL, beside uv's own package
# cache (~/.cache, which every fresh clone relies on already), and linked into the venv:
# pip took 3-4 s to install it into every fresh clone's venv. Where UV_TOOL cannot be
# written, the system's pip puts uv into the venv as before, and where there is no system
# pip, the venv's own is bootstrapped.
UV_TOOL ?= $(or $(XDG_CACHE_HOME),$(HOME)/.cache)/hp115id/uv-tool

$(UV):
	@test -x $(BIN)/python || $(PYTHON) -m venv --without-pip $(VENV)
	@found=$$(command -v uv 2> /dev/null || true); \
	if [ -z "$$found" ] && [ ! -x "$(UV_TOOL)/bin/uv" ]; then \
	  mkdir -p "$$(dirname "$(UV_TOOL)")" 2> /dev/null; \
	  tmp=$$(mktemp -d "$(UV_TOOL).XXXXXX" 2> /dev/null) \
	  && $(PYTHON) -m pip install --quiet --disable-pip-version-check --target "$$tmp" uv \
	    > /dev/null 2>&1 && test -x "$$tmp/bin/uv" \
	  && { mv -T "$$tmp" "$(UV_TOOL)" 2> /dev/null || rm -rf "$$tmp"; }; \
	fi; \
	if [ -z "$$found" ] && [ -x "$(UV_TOOL)/bin/uv" ]; then found="$(UV_TOOL)/bin/uv"; fi; \
	if [ -n "$$found" ]; then ln -sf "$$found" $(UV); \
	else $(PYTHON) -m pip --python $(BIN)/python install --quiet --disable-pip-version-check \
	  uv 2> /dev/null || { $(BIN)/python -m ensurepip --default-pip > /dev/null \
	  && $(BIN)/python -m pip install --quiet --disable-pip-version-check uv; }; fi

$(STAMP): pyproject.toml | $(UV)
	$(UVPIP) -e .
	@touch $@

$(DEVSTAMP): $(STAMP)
	$(UVPIP) -e '.[dev,distributed]'
	@touch $@

setup: $(DEVSTAMP) ## Create .venv and install hp115id with its dev and distributed extras

all: $(STAMP) pipeline ## Set up, then run the whole pipeline on the bundled data and write the reports

# The pipeline files are run by one `hp115id run FILE... --jobs 2`: one process imports numpy,
# scipy, pandas, matplotlib, cvxpy and numba once and forks two workers (and a third process
# that compiles the numba kernels from the start), which run every stage of every file as soon
# as the stages it reads from have finished. A stage runs only when the sha256 of what it
# depends on (the files it reads, the package modules its result depends on, its command)
# differs from its last run (data/processed/*/stages/NAME.json). Twin Otter, ATTAS and the
# FVSysID turbulence case read HP115ID_REFERENCE_DATA (never copied); their stages say so and
# do nothing when it is absent. `make pipeline-NAME` runs one file; `hp115id run FILE
# --makefile` still prints the stages as Make rules, one process per stage.
PIPES  := hp115 twin_otter

pipeline: $(STAMP)
	@$(HP) run $(foreach p,$(PIPES),pipelines/$(p).toml) --jobs 2

pipeline-%: pipelines/%.toml $(STAMP)
	@$(HP) run $< --jobs 2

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
	@echo "== bench_make_all: make all on a fresh clone of HEAD, and again with nothing changed"
	@benchmarks/bench_make_all.sh

data: $(STAMP) ## Regenerate the bundled synthetic records in data/raw/hp115
	$(HP) bundle-data --aircraft $(AIRCRAFT) --out $(RAW)

clean: ## Remove generated outputs (never data/raw)
	rm -rf data/processed reports/figures reports/*.html reports/*.pdf reports/*_headline.md \
	  .build .pytest_cache .mypy_cache .ruff_cache .hypothesis

docs: $(DEVSTAMP) ## Build the documentation site into docs/_build/html (warnings are errors)
	$(BIN)/sphinx-build -q -W --keep-going -b html docs docs/_build/html
