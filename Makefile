# Two commands for a new machine: `make demo` runs the pipeline on the embedded synthetic clips,
# `make test` runs lint + the test suite on the current LeRobot (.venv), then the policy, env and
# experiment tests on LeRobot 0.6.1 (.venv-lerobot-0.6). Both build their venvs first when missing.
VENV := .venv
PY := $(VENV)/bin/python
VENV_06 := .venv-lerobot-0.6
TESTS_06 := tests/policies tests/envs tests/test_experiment.py
export HF_HUB_OFFLINE := 1

.PHONY: venv venv-lerobot-0.6 demo test test-lerobot-0.6 lint

venv:
	@bash scripts/bootstrap.sh

venv-lerobot-0.6:
	@VENV=$(VENV_06) LEROBOT_VERSION=0.6.1 bash scripts/bootstrap.sh

demo: venv
	$(PY) -m lerobot_hop.experiment --scale=demo

lint: venv
	$(VENV)/bin/ruff check .

test: lint
	$(PY) -m pytest
	$(MAKE) test-lerobot-0.6

test-lerobot-0.6: venv-lerobot-0.6
	$(VENV_06)/bin/python -m pytest $(TESTS_06)
