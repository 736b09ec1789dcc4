# `make demo` and `make test` each build .venv from the pinned requirements when it is missing.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench bench-rearrange clean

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

clean:
	rm -rf $(VENV) build dist src/*.egg-info
