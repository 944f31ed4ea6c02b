# Two commands for a new machine: `make demo` runs the pipeline on the embedded synthetic clips,
# `make test` runs lint, then the suite on the current LeRobot (.venv) and, side by side, the policy,
# env and experiment-ci tests on LeRobot 0.6.1 (.venv-lerobot-0.6). Both build their venvs when missing.
# The current suite runs as two processes (its two end-to-end experiment runs, everything else), so
# the cores stay busy once the shorter 0.6.1 suite is done.
VENV := .venv
PY := $(VENV)/bin/python
VENV_06 := .venv-lerobot-0.6
# on 0.6.1: the policy, env and experiment tests; of the env tests only those through LeRobot
# (registration, lerobot-eval: the physics, tasks and experts never touch it); of the experiment's
# end-to-end runs, only its LeRobot-facing part (the baselines' lerobot-train / lerobot-eval
# commands); the bf16 test is ours alone. On the current LeRobot the whole `ci` chain covers that part.
E2E := tests/test_experiment.py::test_ci_scale_end_to_end_then_cached tests/test_experiment.py::test_ci_depth_scale_end_to_end
TESTS_06 := tests/policies tests/envs/test_lerobot.py tests/test_experiment.py $(addprefix --deselect ,$(E2E) \
	tests/policies/test_hop_training.py::test_bf16_training_reaches_the_fp32_loss)
TESTS_CURRENT := --deselect tests/test_experiment.py::test_baseline_commands_train_and_evaluate_on_this_lerobot \
	$(addprefix --deselect ,$(E2E))
export HF_HUB_OFFLINE := 1
# the slowest tests, printed at the end of each suite (what to look at when CI grows)
PYTEST_FLAGS := --durations=10

.PHONY: venv venv-lerobot-0.6 demo test test-lerobot-current test-lerobot-current-e2e test-lerobot-0.6 lint

venv:
	@bash scripts/bootstrap.sh

venv-lerobot-0.6:
	@VENV=$(VENV_06) LEROBOT_VERSION=0.6.1 bash scripts/bootstrap.sh

demo: venv
	$(PY) -m lerobot_hop.experiment --scale=demo

lint: venv
	$(VENV)/bin/ruff check .

# The three test processes run side by side, each torch at one thread (processes each using every
# core slow each other down many times over).
test: export OMP_NUM_THREADS := 1
test: lint
	$(MAKE) --no-print-directory -j3 --output-sync=line test-lerobot-current-e2e test-lerobot-current \
		test-lerobot-0.6

test-lerobot-current: venv
	$(PY) -m pytest $(PYTEST_FLAGS) $(TESTS_CURRENT)

test-lerobot-current-e2e: venv
	$(PY) -m pytest $(PYTEST_FLAGS) $(E2E)

test-lerobot-0.6: venv-lerobot-0.6
	$(VENV_06)/bin/python -m pytest $(PYTEST_FLAGS) $(TESTS_06)
