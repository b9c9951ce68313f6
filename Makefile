# Everything sets itself up: a fresh machine needs only python3.11 and make.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint demo demo-small bench clean

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH (or make PY=python3)"; exit 1; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# torch first and pinned: here 2.13.0 resolves to the local CPU build (no CUDA download).
	$(BIN)/python -m pip install -q "torch==2.13.0"
	$(BIN)/python -m pip install -q -e ".[test,lint]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

# The main job: the paper's fire-fighting case study end to end (about 10 minutes on 2 cores).
demo: $(STAMP)
	$(BIN)/stlctl check specs/firefighting.stl --robot firefighting
	$(BIN)/stlctl train specs/firefighting.stl --robot firefighting --force --run runs/demo_firefighting

# A smaller task for a first look (about 5 minutes).
demo-small: $(STAMP)
	$(BIN)/stlctl train specs/reach_avoid.stl --robot unicycle --cycles 3 --force --run runs/demo_reach_avoid_unicycle

bench: $(STAMP)
	$(BIN)/python -m pip install -q "stlcgpp==0.0.2" graphviz
	$(BIN)/python benchmarks/robustness.py

clean:
	rm -rf $(VENV) build *.egg-info
