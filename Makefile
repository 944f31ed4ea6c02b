# Two commands for a new machine: `make demo` runs the pipeline on the embedded synthetic clips,
# `make test` runs lint + the test suite. Both build .venv first when it is missing.
VENV := .venv
PY := $(VENV)/bin/python
export HF_HUB_OFFLINE := 1

.PHONY: venv demo test lint

venv:
	@bash scripts/bootstrap.sh

demo: venv
	$(PY) -m lerobot_hop.experiment --scale=demo

lint: venv
	$(VENV)/bin/ruff check .

test: lint
	$(VENV)/bin/python -m pytest
