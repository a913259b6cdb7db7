PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: main test unit bench

# Create the virtual environment and install the project (again whenever pyproject.toml changes).
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e ".[dev]"
	touch $(STAMP)

# The main job: a small league on the embedded defaults (local Ray, SQLite, ./leagues/quick).
main: $(STAMP)
	$(VENV)/bin/arboids league start configs/league-quick.yaml

test: $(STAMP)
	$(VENV)/bin/pytest

# The unit tier: no Ray, no compiled step, no browser, no other process (tests/conftest.py).
unit: $(STAMP)
	$(VENV)/bin/pytest -m unit

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/env_throughput.py
