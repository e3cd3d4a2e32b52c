# rogctl — the study as a Makefile. `make demo` runs the quick profile end to end; `make test` runs the tests.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
ROGCTL := $(BIN)/rogctl
PROFILE ?= quick
WORKERS ?= 2

.PHONY: setup test demo bench clean-data

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(BIN)/python -m pytest -q -n 2

bench: setup
	@mkdir -p reports
	$(BIN)/python benchmarks/run_all.py reports/bench.json

SCENE_TYPES := highway_dense hard_brake cut_in merge_slow_traffic junction_turn signalized_junction obstacle_in_lane crossing_object roundabout

demo: setup
	$(ROGCTL) scenarios
	$(ROGCTL) scenarios --benchmark id --profile $(PROFILE)
	@mkdir -p reports/figures/scenes
	@for t in $(SCENE_TYPES); do $(ROGCTL) render --scenario $$t --seed 0 --frames 20 --out reports/figures/scenes/$$t.png || exit 1; done
	$(MAKE) data/eval/pdm_lite_id.parquet data/eval/rog_id.parquet

data/eval/%_id.parquet: | setup
	$(ROGCTL) evaluate --driver $* --benchmark id --profile $(PROFILE) --workers $(WORKERS) --out $@

clean-data:
	rm -rf data/*.parquet data/*.parts data/eval data/models
