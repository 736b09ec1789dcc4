# `make demo` and `make test` each build .venv from the pinned requirements when it is missing.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench bench-rearrange bench-standard models heldout heldout-e clean

$(STAMP): requirements.txt pyproject.toml
	@test -x $(BIN)/python || $$(command -v $(PY) || command -v python3) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q --no-deps -e .
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/treetamp skeletons --builtin pick -k 5
	$(BIN)/treetamp solve open-demo --seed 0

test: $(STAMP)
	$(BIN)/python -m pytest tests

# The paper's protocol: four families x 80 scenes x 5 repeats x both policies (3200 trials).
# --resume: a killed `make bench` continues where it stopped.
bench: $(STAMP)
	$(BIN)/treetamp bench --scenes open blocked unreachable cluttered --count 80 --repeats 5 \
		--policies random,learned --workers 2 --resume --report --out bench/full

# Rearrangement (issue 12): place, rearrange and packing, 40 scenes x 5 repeats x both
# policies; random packing often runs to the budget, so this takes hours on 2 cores.
bench-rearrange: $(STAMP)
	$(BIN)/treetamp bench --scenes place rearrange packing --count 40 --repeats 5 \
		--policies random,learned --workers 2 --resume --report --out bench/rearrange

# The field's standard problem types (issue 22) at their largest sizes, the protocol of
# Khodeir et al. 2023: 100 instances per type, 90 s each, both policies, 1 run per instance
# (1200 trials: many hours on 2 cores). The scenes are written once into
# bench/standard/scenes/TYPESIZE/ (seed 0); a rerun or --resume reuses those files.
STANDARD := stacking:7 sorting:20 clutter:18 distractors:50 nonmonotonic:4 kitchen:4
bench-standard: $(STAMP)
	for fs in $(STANDARD); do f=$${fs%%:*}; n=$${fs##*:}; d=bench/standard/scenes/$$f$$n; \
		test -d $$d || $(BIN)/treetamp generate $$f --size $$n --count 100 --seed 0 --out $$d || exit 1; done
	$(BIN)/treetamp bench --scenes $(foreach fs,$(STANDARD),bench/standard/scenes/$(subst :,,$(fs))) \
		--repeats 1 --policies random,learned --time-limit 90 --workers 2 --resume --report --out bench/standard

# The every-family networks (MODEL_CARD.md's version 15) from nothing (issue 22, item 5; the
# card says what each step gives and how long it took): 200 scenes of each generated family
# and of `stacked` at seed 1000, labelled by the simulator with the cheap sweep; a first
# model trained on them; the zeros it doubts given the full sweep and IK from its best
# ring-grid poses; then 400 scenes halfway through a plan (`placed`), a second model, its
# doubted zeros, a third model, its doubted zeros, a fourth model (version 12), every zero
# given IK from the bases its base network ranks best (--guide-zeros), a fifth model
# (version 14); then packing's scenes 200-399 (seed 1000, guided by the fourth, as version
# 14's recipe would have), 600 more packing scenes (seed 1600, a second folder) whose zeros
# the fifth rechecks and guides, and the final model on both folders. Writes
# data/train/ and data/train_more/ (labels, resumable: a stopped `make models` goes on where
# it stopped) and data/models/; the shipped src/treetamp/data/models/heuristics.npz is left alone.
TRAIN := data/train
GENERATED := open blocked unreachable cluttered place rearrange packing kitchen sorting clutter \
	distractors nonmonotonic occupied stacking stacked
LABEL := --seed 1000 --workers 2 --dense-bases 192 --dense-ik-tries 1 --out $(TRAIN)
RECHECK_AT := --recheck-threshold 0.3 --workers 2
RECHECK := $(RECHECK_AT) --out $(TRAIN)
MORE := data/train_more
MORE_LABEL := --seed 1600 --workers 2 --dense-bases 192 --dense-ik-tries 1 --out $(MORE)
models: $(STAMP)
	mkdir -p $(TRAIN)
	$(BIN)/treetamp datagen --families $(GENERATED) --scenes 200 $(LABEL)
	test -f $(TRAIN)/first/heuristics.npz || $(BIN)/treetamp train $(TRAIN) --out $(TRAIN)/first
	$(BIN)/treetamp datagen --recheck-zeros $(TRAIN)/first $(RECHECK)
	$(BIN)/treetamp datagen --families placed --scenes 400 $(LABEL)
	test -f $(TRAIN)/second/heuristics.npz || $(BIN)/treetamp train $(TRAIN) --out $(TRAIN)/second
	$(BIN)/treetamp datagen --recheck-zeros $(TRAIN)/second $(RECHECK)
	test -f $(TRAIN)/third/heuristics.npz || $(BIN)/treetamp train $(TRAIN) --out $(TRAIN)/third
	$(BIN)/treetamp datagen --recheck-zeros $(TRAIN)/third $(RECHECK)
	test -f $(TRAIN)/fourth/heuristics.npz || $(BIN)/treetamp train $(TRAIN) --out $(TRAIN)/fourth
	$(BIN)/treetamp datagen --guide-zeros $(TRAIN)/fourth --workers 2 --out $(TRAIN)
	test -f $(TRAIN)/fifth/heuristics.npz || $(BIN)/treetamp train $(TRAIN) --out $(TRAIN)/fifth
	$(BIN)/treetamp datagen --families packing --scenes 400 $(LABEL)
	$(BIN)/treetamp datagen --guide-zeros $(TRAIN)/fourth --workers 2 --out $(TRAIN)
	$(BIN)/treetamp datagen --families packing --scenes 600 $(MORE_LABEL)
	$(BIN)/treetamp datagen --recheck-zeros $(TRAIN)/fifth $(RECHECK_AT) --out $(MORE)
	$(BIN)/treetamp datagen --guide-zeros $(TRAIN)/fifth --workers 2 --out $(MORE)
	$(BIN)/treetamp train $(TRAIN) $(MORE) --out data/models

# The held-out sets the MODEL_CARD scores the networks on: C (seed 4000) and D (seed 5000),
# each 10 scenes of every generated family and of `stacked`, 30 of `placed`, the full sweep;
# then the zeros the shipped networks doubt rechecked, every zero searched with 3 000 ring
# bases whatever a model thinks of it, and both sets scored as one (~20 min on 2 cores, then
# ~2 h 10 min for the search of all 1 133 zeros). The card's sets had their zeros
# rechecked by versions 3, 7, 8, 12 (C) and 8, 9, 3, 12 (D) in turn, so a label or two may differ
# from this run's, which uses the shipped version.
HELDOUT := data/heldout
heldout: $(STAMP)
	for s in C:4000 D:5000; do d=$(HELDOUT)_$${s%%:*}; seed=$${s##*:}; \
		$(BIN)/treetamp datagen --families $(GENERATED) --scenes 10 --seed $$seed --workers 2 --out $$d && \
		$(BIN)/treetamp datagen --families placed --scenes 30 --seed $$seed --workers 2 --out $$d && \
		$(BIN)/treetamp datagen --recheck-zeros src/treetamp/data/models --recheck-threshold 0.3 --workers 2 \
			--out $$d && \
		$(BIN)/treetamp datagen --search-zeros 3000 --workers 2 --out $$d || exit 1; done
	$(BIN)/treetamp eval-model --scenes $(HELDOUT)_C $(HELDOUT)_D
	$(MAKE) heldout-e

# A third held-out set, E (seed 6000), for the two families closest to 0.97 on C + D: 40 packing
# and 20 open scenes, labelled, every zero searched as above, no model asked (~4 min, then
# ~35 min packing's search and ~20 min open's), scored alone and with C + D.
heldout-e: $(STAMP)
	$(BIN)/treetamp datagen --families packing --scenes 40 --seed 6000 --workers 2 --out $(HELDOUT)_E
	$(BIN)/treetamp datagen --families open --scenes 20 --seed 6000 --workers 2 --out $(HELDOUT)_E
	$(BIN)/treetamp datagen --search-zeros 3000 --workers 2 --out $(HELDOUT)_E
	$(BIN)/treetamp eval-model --scenes $(HELDOUT)_E
	$(BIN)/treetamp eval-model --scenes $(HELDOUT)_C $(HELDOUT)_D $(HELDOUT)_E

clean:
	rm -rf $(VENV) build dist src/*.egg-info
