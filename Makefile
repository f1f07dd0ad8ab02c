# Set-up and the two jobs of the README. Everything installs into .venv from the package registries.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench paper clean

$(STAMP): requirements.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

# The main job: the digital-twin node on the default configuration (Ctrl-C stops it).
run: $(STAMP)
	. ./env.sh && $(BIN)/antibacklash-twin --ros-args --params-file config/antibacklash.yaml

# The whole test suite.
test: $(STAMP)
	. ./env.sh && $(BIN)/python -m pytest test -q

paper: $(STAMP)
	. ./env.sh && $(BIN)/antibacklash paper --out out/paper

bench: $(STAMP)
	. ./env.sh && for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) out
