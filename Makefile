# rogctl — the study as a Makefile (DESIGN §11). Targets are artifact files, so make rebuilds only what
# is missing or stale. `make demo` runs the quick profile end to end; `make test` runs the tests.
#   make demo                 quick profile: whole study, tables and figures
#   make paper                the paper profile (hours; WORKERS=N or BACKEND=ray to spread it)
#   make tables / figures     regenerate reports/ from existing artifacts
PYTHON  ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
ROGCTL  := $(BIN)/rogctl
PROFILE ?= quick
WORKERS ?= 2
D       ?= data
RUN      = $(ROGCTL)
P        = --profile $(PROFILE)
W        = --workers $(WORKERS)

.PHONY: setup test demo paper bench tables figures study experts scenes clean-data
.DELETE_ON_ERROR:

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

# ---------------------------------------------------------------------------------------------- study
SCENE_TYPES := highway_dense hard_brake cut_in merge_slow_traffic junction_turn signalized_junction obstacle_in_lane crossing_object roundabout
BENCHES     := id long ood
STUDENTS    := pretrained rog_dagger pdm_dagger abl_no_expansion abl_no_solvability abl_no_fov post_only
DRIVERS     := pdm_lite rog $(STUDENTS)
EVALS       := $(foreach d,$(DRIVERS),$(foreach b,$(BENCHES),$(D)/eval/$(d)_$(b).parquet))

demo: setup scenes
	$(MAKE) study PROFILE=quick
	$(MAKE) tables figures

paper: setup
	$(MAKE) study tables figures PROFILE=paper D=data/paper

study: $(EVALS) $(D)/diagnose.parquet

scenes: setup
	$(ROGCTL) scenarios $(P)
	$(ROGCTL) scenarios --benchmark id $(P)
	@mkdir -p reports/figures/scenes
	@for t in $(SCENE_TYPES); do $(ROGCTL) render --scenario $$t --seed 0 --frames 20 --out reports/figures/scenes/$$t.png --force || exit 1; done

tables: setup
	$(ROGCTL) report --tables --data $(D)

figures: setup
	$(ROGCTL) report --figures --data $(D)

# Long stages (collect, diagnose, evaluate) write per-route shards under FILE.parts/ and resume: a
# stale target is removed first (make decided to rebuild it) and an interrupted run picks up where it
# stopped. Short stages overwrite with --force.

# 1. Pre-training: the expert drives the train routes; the student learns from scratch.
$(D)/pretrain.parquet: | setup
	rm -f $@ && $(RUN) collect --driver expert $(P) $(W) --out $@
$(D)/models/pretrained.pt: $(D)/pretrain.parquet
	$(RUN) finetune $< --from-scratch $(P) --out $@ --force

# 2. The PDM-Lite diagnostic (App. D.1).
$(D)/diagnose.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) diagnose --model $< --window 20 --window 40 $(P) $(W) --out $@

# 3. DAgger collection runs: (variant, trigger) → samples. Restart is on in every run.
$(D)/collect/full_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog $(P) $(W) --out $@
$(D)/collect/noexp_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog --no-expansion $(P) $(W) --out $@
$(D)/collect/nofov_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog --no-fov-alignment $(P) $(W) --out $@
$(D)/collect/pdm_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert pdm_lite $(P) $(W) --out $@

# 4. Filter (App. D.6) → post-training data per variant.
$(D)/post/rog_dagger.parquet: $(D)/collect/full_infraction.parquet $(D)/collect/full_solvability.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/post/abl_no_expansion.parquet: $(D)/collect/noexp_infraction.parquet $(D)/collect/noexp_solvability.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/post/abl_no_solvability.parquet: $(D)/collect/full_infraction.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/post/abl_no_fov.parquet: $(D)/collect/nofov_infraction.parquet $(D)/collect/nofov_solvability.parquet
	$(RUN) filter $^ --no-observability-filter --out $@ --force
$(D)/post/pdm_dagger.parquet: $(D)/collect/pdm_infraction.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/post/post_only.parquet: $(D)/post/rog_dagger.parquet
	cp $< $@

# 5. Mix 3:1 with pre-training data (post-only keeps only post-takeover samples), finetune.
$(D)/mixed/post_only.parquet: $(D)/post/post_only.parquet $(D)/pretrain.parquet
	$(RUN) mix $< --pretrain $(D)/pretrain.parquet --phase post --ratio 3:1 --seed 0 --out $@ --force
$(D)/mixed/%.parquet: $(D)/post/%.parquet $(D)/pretrain.parquet
	$(RUN) mix $< --pretrain $(D)/pretrain.parquet --ratio 3:1 --seed 0 --out $@ --force
$(D)/models/%.pt: $(D)/mixed/%.parquet $(D)/models/pretrained.pt
	$(RUN) finetune $< --init $(D)/models/pretrained.pt $(P) --seed 0 --out $@ --force

# 6. Closed-loop evaluation of every driver on every benchmark.
$(D)/eval/pdm_lite_%.parquet: | setup
	rm -f $@ && $(RUN) evaluate --driver pdm_lite --benchmark $* $(P) $(W) --out $@
$(D)/eval/rog_%.parquet: | setup
	rm -f $@ && $(RUN) evaluate --driver rog --benchmark $* $(P) $(W) --out $@
define EVAL_STUDENT
$(D)/eval/$(1)_%.parquet: $(D)/models/$(1).pt
	rm -f $$@ && $$(RUN) evaluate --driver $$< --benchmark $$* $$(P) $$(W) --out $$@
endef
$(foreach s,$(STUDENTS),$(eval $(call EVAL_STUDENT,$(s))))

clean-data:
	rm -rf $(D)/*.parquet $(D)/*.parts $(D)/eval $(D)/models $(D)/collect $(D)/post $(D)/mixed
