PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: main test bench

# Create the virtual environment and install the project (again whenever pyproject.toml changes).
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e ".[dev]"
	touch $(STAMP)

# The main job: the baseline evaluation (Boids vs APF) on the embedded defaults.
main: $(STAMP)
	$(VENV)/bin/arboids evaluate --defender boids --attacker apf --agility 1.5,2.0,2.5,3.0 --defenders 3 --episodes 1000 --seed 0 --plot success_vs_agility.png

test: $(STAMP)
	$(VENV)/bin/pytest

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/env_throughput.py
