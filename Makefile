# Two commands for a new machine: `make demo` runs the pipeline on the embedded synthetic clips,
# `make test` runs lint, then the suite on the current LeRobot (.venv) and, side by side, the policy,
# env and experiment-ci tests on LeRobot 0.6.1 (.venv-lerobot-0.6). Both build their venvs when missing.
VENV := .venv
PY := $(VENV)/bin/python
VENV_06 := .venv-lerobot-0.6
# on 0.6.1: the policy, env and experiment tests, less the depth-scale run (its env contract is
# checked on both LeRobots by tests/envs)
TESTS_06 := tests/policies tests/envs tests/test_experiment.py --deselect tests/test_experiment.py::test_ci_depth_scale_end_to_end
export HF_HUB_OFFLINE := 1

.PHONY: venv venv-lerobot-0.6 demo test test-lerobot-current test-lerobot-0.6 lint

venv:
	@bash scripts/bootstrap.sh

venv-lerobot-0.6:
	@VENV=$(VENV_06) LEROBOT_VERSION=0.6.1 bash scripts/bootstrap.sh

demo: venv
	$(PY) -m lerobot_hop.experiment --scale=demo

lint: venv
	$(VENV)/bin/ruff check .

# The two suites mostly wait on single-threaded subprocesses, so they share the two cores well.
test: lint
	$(MAKE) --no-print-directory -j2 --output-sync=line test-lerobot-current test-lerobot-0.6

test-lerobot-current: venv
	$(PY) -m pytest

test-lerobot-0.6: venv-lerobot-0.6
	$(VENV_06)/bin/python -m pytest $(TESTS_06)
