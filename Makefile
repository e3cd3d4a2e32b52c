# rogctl — the study as a Makefile (DESIGN §11). Targets are artifact files, so make rebuilds only what
# is missing or stale. `make demo` runs the quick profile end to end; `make test` runs the tests.
#   make demo                 quick profile: whole study, tables and figures
#   make paper                the paper profile (hours; WORKERS=N, BACKEND=ray [ADDRESS=host:port] to spread it)
#   make tables / figures     regenerate reports/ from existing artifacts
PYTHON  ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
ROGCTL  := $(BIN)/rogctl
PROFILE ?= quick
WORKERS ?= 2
BACKEND ?= local
ADDRESS ?=
D       ?= data
PROF    := $(if $(wildcard $(PROFILE)),$(PROFILE),rogctl/profiles/$(PROFILE).toml)
RUN      = $(ROGCTL)
P        = --profile $(PROFILE)
W        = --workers $(WORKERS) --backend $(BACKEND)$(if $(ADDRESS), --address $(ADDRESS))

.PHONY: setup test demo paper bench tables figures study experts scenes clean-data
.DELETE_ON_ERROR:
# Keep every intermediate artifact (models, mixed data): they are results, not scratch files.
.SECONDARY:

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev,ray]'
	touch $@

# Byte-compile rogctl (quick when nothing changed): where PYTHONDONTWRITEBYTECODE is set, as on this
# project's machines, Python never caches it and every process — each CLI call, pool or Ray worker and
# test subprocess — would compile it again (about a fifth of the CLI's import time here).
setup: $(VENV)/.installed
	@$(BIN)/python -m compileall -q rogctl benchmarks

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
$(D)/pretrain.parquet: $(PROF) | setup
	rm -f $@ && $(RUN) collect --driver expert $(P) $(W) --out $@
$(D)/models/pretrained.pt: $(D)/pretrain.parquet
	$(RUN) finetune $< --from-scratch $(P) --out $@ --force

# 2. The PDM-Lite diagnostic (App. D.1).
$(D)/diagnose.parquet: $(D)/models/pretrained.pt $(PROF)
	rm -f $@ && $(RUN) diagnose --model $< --window 20 --window 40 $(P) $(W) --out $@

# 3. DAgger collection runs with the RoG-Expert (DESIGN §1 names); restart is on in every run.
#    Baseline and ablation runs live under $(D)/variants/<name>/ with the same file names.
$(D)/collect_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog $(P) $(W) --out $@
$(D)/variants/abl_no_expansion/collect_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog --no-expansion $(P) $(W) --out $@
$(D)/variants/abl_no_fov/collect_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert rog --no-fov-alignment $(P) $(W) --out $@
$(D)/variants/pdm_dagger/collect_%.parquet: $(D)/models/pretrained.pt
	rm -f $@ && $(RUN) collect --trigger $* --model $< --expert pdm_lite $(P) $(W) --out $@

# 4. Filter (App. D.6) → post-training data of each variant. The observability rule is part of FoV
#    alignment (paper Sec. 3.4: it makes the RoG-Expert), so the −FoV ablation and the conventional
#    PDM-Lite DAgger baseline go without it.
$(D)/post.parquet: $(D)/collect_infraction.parquet $(D)/collect_solvability.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/variants/abl_no_expansion/post.parquet: $(D)/variants/abl_no_expansion/collect_infraction.parquet $(D)/variants/abl_no_expansion/collect_solvability.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/variants/abl_no_solvability/post.parquet: $(D)/collect_infraction.parquet
	$(RUN) filter $^ --out $@ --force
$(D)/variants/abl_no_fov/post.parquet: $(D)/variants/abl_no_fov/collect_infraction.parquet $(D)/variants/abl_no_fov/collect_solvability.parquet
	$(RUN) filter $^ --no-observability-filter --out $@ --force
$(D)/variants/pdm_dagger/post.parquet: $(D)/variants/pdm_dagger/collect_infraction.parquet
	$(RUN) filter $^ --no-observability-filter --out $@ --force

# 5. Mix 3:1 with pre-training data and post-train the pre-trained student. Post-takeover only keeps
#    only the post-takeover samples of the full method's data.
$(D)/mixed.parquet: $(D)/post.parquet $(D)/pretrain.parquet
	$(RUN) mix $< --pretrain $(D)/pretrain.parquet --ratio 3:1 --seed 0 --out $@ --force
$(D)/variants/post_only/mixed.parquet: $(D)/post.parquet $(D)/pretrain.parquet
	$(RUN) mix $< --pretrain $(D)/pretrain.parquet --phase post --ratio 3:1 --seed 0 --out $@ --force
$(D)/variants/%/mixed.parquet: $(D)/variants/%/post.parquet $(D)/pretrain.parquet
	$(RUN) mix $< --pretrain $(D)/pretrain.parquet --ratio 3:1 --seed 0 --out $@ --force
$(D)/models/rog_dagger.pt: $(D)/mixed.parquet $(D)/models/pretrained.pt
	$(RUN) finetune $< --init $(D)/models/pretrained.pt $(P) --seed 0 --out $@ --force
$(D)/models/%.pt: $(D)/variants/%/mixed.parquet $(D)/models/pretrained.pt
	$(RUN) finetune $< --init $(D)/models/pretrained.pt $(P) --seed 0 --out $@ --force

# 6. Closed-loop evaluation of every driver on every benchmark.
$(D)/eval/pdm_lite_%.parquet: $(PROF) | setup
	rm -f $@ && $(RUN) evaluate --driver pdm_lite --benchmark $* $(P) $(W) --out $@
$(D)/eval/rog_%.parquet: $(PROF) | setup
	rm -f $@ && $(RUN) evaluate --driver rog --benchmark $* $(P) $(W) --out $@
define EVAL_STUDENT
$(D)/eval/$(1)_%.parquet: $(D)/models/$(1).pt $$(PROF)
	rm -f $$@ && $$(RUN) evaluate --driver $$< --benchmark $$* $$(P) $$(W) --out $$@
endef
$(foreach s,$(STUDENTS),$(eval $(call EVAL_STUDENT,$(s))))

clean-data:
	rm -rf $(D)/*.parquet $(D)/*.parts $(D)/*.parts.removing $(D)/eval $(D)/models $(D)/variants
