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
.PHONY: help setup all pipeline test lint typecheck pytest bench data clean twin-otter

help: ## Show this help
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | sort | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,distributed]'
	@touch $@

setup: $(STAMP) ## Create .venv and install hp115id with its dev extra

all: $(STAMP) pipeline ## Set up, then run the whole pipeline on the bundled data

LC     := $(PROC)/limitcycle
GROWTH := growth_simulator_a12 growth_simulator_a13 growth_simulator_a14 growth_flight_a20 growth_flight_a21 growth_flight_a23
EXTRAP := $(foreach r,$(GROWTH),$(LC)/extrapolate_$(r).json)
FIGURES := $(FIG)/fig12_frequency_damping.png $(FIG)/fig10_averaging_vs_exact.png \
           $(FIG)/fig13_amplitude_theory_vs_records.png $(FIG)/fig11_envelope_simulator_a13.png \
           $(FIG)/bifurcation_diagram.png $(FIG)/table2.md $(FIG)/extrapolation_table.md \
           $(FIG)/n3_tunnel_flight_truth.md

pipeline: $(PROC)/raw-verified.txt $(PROC)/model_flight_a21.json $(FIGURES) twin-otter

REFDATA ?= $(or $(HP115ID_REFERENCE_DATA),../shared/reference-data)
# Real flight data are read from HP115ID_REFERENCE_DATA, never copied; skipped when absent.
twin-otter: $(STAMP)
	@if [ -f "$(REFDATA)/sidpac-twin-otter-lateral/totter_f1_017.csv" ]; then \
	  HP115ID_REFERENCE_DATA="$(REFDATA)" $(HP) estimate pipelines/twin_otter.toml --method ee \
	    --out data/processed/twin_otter/estimate_ee.json > /dev/null && \
	  echo "Twin Otter equation error: data/processed/twin_otter/estimate_ee.json"; \
	else echo "skipping Twin Otter: reference data not found in $(REFDATA) (set HP115ID_REFERENCE_DATA)"; fi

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

# ---- limit cycles (issue: averaging, exact orbits, continuation, sqrt(3) extrapolation)
$(LC)/sweep_flight_%.csv: $(STAMP) $(AIRCRAFT)
	$(HP) sweep --aircraft $(AIRCRAFT) --variant flight --alpha-deg-from 15 --alpha-deg-to 32 --points 35 --method $* --out $@ --quiet

$(LC)/sweep_simulator_%.csv: $(STAMP) $(AIRCRAFT)
	$(HP) sweep --aircraft $(AIRCRAFT) --variant simulator --alpha-deg-from 8 --alpha-deg-to 23.5 --points 32 --method $* --out $@ --quiet

$(LC)/branch_%.csv: $(STAMP) $(AIRCRAFT)
	$(HP) branch --aircraft $(AIRCRAFT) --variant $* --points 120 --out $@ --quiet

$(LC)/extrapolate_%.json: $(RAW)/%.csv $(STAMP)
	@mkdir -p $(LC)
	$(HP) extrapolate $< --channel beta --json > $@.tmp && mv $@.tmp $@

$(LC)/lc_simulator_a12p9_%.json: $(STAMP) $(AIRCRAFT)
	@mkdir -p $(LC)
	$(HP) limit-cycle --aircraft $(AIRCRAFT) --alpha-deg 12.9 --variant simulator --method $* --json > $@.tmp && mv $@.tmp $@

$(FIG)/fig10_averaging_vs_exact.png: $(LC)/sweep_flight_approx.csv $(LC)/sweep_flight_exact.csv $(LC)/sweep_simulator_approx.csv $(LC)/sweep_simulator_exact.csv
	$(HP) figure amplitude --out $(basename $@) --title "Averaging against exact orbits (cf. paper Fig. 10)" \
	  --sweep "flight, averaging=$(LC)/sweep_flight_approx.csv" --sweep "flight, exact=$(LC)/sweep_flight_exact.csv" \
	  --sweep "simulator, averaging=$(LC)/sweep_simulator_approx.csv" --sweep "simulator, exact=$(LC)/sweep_simulator_exact.csv"

# ---- fits of the tunnel tables (issue: constrained odd-polynomial fits), fed to the predictor
FITS := $(PROC)/fits
$(FITS)/tunnel_static_Cn.json: $(RAW)/tunnel_static.csv $(STAMP)
	$(HP) fit-static $< --coefficient Cn --degree auto --constraint "n3>=1e-4" --out $@ > /dev/null

$(FITS)/tunnel_static_%.json: $(RAW)/tunnel_static.csv $(STAMP)
	$(HP) fit-static $< --coefficient $* --degree 1 --out $@ > /dev/null

$(FITS)/predictions_flight.json: $(FITS)/tunnel_static_Cn.json $(FITS)/tunnel_static_CY.json $(FITS)/tunnel_static_Cl.json $(AIRCRAFT)
	$(HP) predict-from-fits $(filter %.json,$^) --aircraft $(AIRCRAFT) --variant flight --json > $@.tmp && mv $@.tmp $@

$(FIG)/fig13_amplitude_theory_vs_records.png: $(LC)/sweep_flight_approx.csv $(LC)/sweep_simulator_approx.csv $(EXTRAP) $(FITS)/predictions_flight.json
	$(HP) figure amplitude --out $(basename $@) --title "Theory against sqrt(3)-extrapolated growth records (cf. paper Fig. 13)" \
	  --sweep "flight, averaging=$(LC)/sweep_flight_approx.csv" --sweep "simulator, averaging=$(LC)/sweep_simulator_approx.csv" \
	  --prediction "flight, from tunnel-table fits=$(FITS)/predictions_flight.json" \
	  $(foreach e,$(EXTRAP),--extrapolation $(e))

$(FIG)/fig11_envelope_simulator_a13.png: $(RAW)/growth_simulator_a13.csv $(LC)/extrapolate_growth_simulator_a13.json
	$(HP) figure envelope --record $< --extrapolation $(LC)/extrapolate_growth_simulator_a13.json --out $(basename $@)

$(FIG)/bifurcation_diagram.png: $(LC)/branch_flight.csv $(LC)/branch_simulator.csv
	$(HP) figure branch --branch flight=$(LC)/branch_flight.csv --branch simulator=$(LC)/branch_simulator.csv --out $(basename $@)

$(FIG)/table2.md: $(LC)/lc_simulator_a12p9_approx.json $(LC)/lc_simulator_a12p9_exact.json
	$(HP) figure table2 --approx $(LC)/lc_simulator_a12p9_approx.json --exact $(LC)/lc_simulator_a12p9_exact.json --out $(basename $@)

$(FIG)/extrapolation_table.md: $(EXTRAP)
	$(HP) figure extrapolation-table $(foreach e,$(EXTRAP),--extrapolation $(e)) --out $(basename $@)

# ---- n3 from the tunnel and from flight, against the truth (issue: fits; estimation)
$(FITS)/tunnel_static_Cn_joint.json: $(RAW)/tunnel_static.csv $(STAMP)
	$(HP) fit-static $< --coefficient Cn --degree 3 --joint-alpha-degree 2 --constraint "n3>=1e-4" --out $@ > /dev/null

$(PROC)/estimate_oe.json: pipelines/hp115.toml $(RAW)/growth_flight_a21.csv $(STAMP)
	$(HP) estimate pipelines/hp115.toml --method oe --quiet --out $@ > /dev/null

$(PROC)/estimate_describing_function.json: pipelines/hp115.toml $(RAW)/growth_flight_a21.csv $(STAMP)
	$(HP) estimate pipelines/hp115.toml --method timevector --record growth_flight_a21 --out $@ > /dev/null

$(FIG)/n3_tunnel_flight_truth.md: $(FITS)/tunnel_static_Cn_joint.json $(PROC)/estimate_oe.json $(PROC)/estimate_describing_function.json
	$(HP) figure n3-comparison --joint-fit $(FITS)/tunnel_static_Cn_joint.json --alpha-deg 21 --variant flight \
	  --estimate "flight, output error=$(PROC)/estimate_oe.json" \
	  --estimate "flight, time-vector describing function=$(PROC)/estimate_describing_function.json" --out $(basename $@)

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
