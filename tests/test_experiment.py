"""The experiment command: cached units, the plan's fairness rules, and the `ci` scale end to end."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, replace
from importlib.metadata import version
from pathlib import Path

import draccus
import numpy as np
import pandas as pd
import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies import ACTConfig, DiffusionConfig  # noqa: F401  (registers their config types)
from lerobot.processor import PolicyProcessorPipeline
from packaging.version import Version

from lerobot_hop.envs.configs import CONDITION_FLAGS, GYM_TASKS
from lerobot_hop.envs.record import make_task_env
from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.config import (
    ARMS,
    BASELINE_ARMS,
    DEPTH_ARMS,
    TASK_CONDITIONS,
    EvalConfig,
    ExperimentConfig,
    HopNetworkConfig,
    TaskRuns,
    TrainingConfig,
)
from lerobot_hop.experiment.ledger import episodes, loss_curve
from lerobot_hop.experiment.plan import build_plan, checkpoint, ledger_of, needed_by
from lerobot_hop.experiment.report import (
    PAPER_TABLE_BLOCK,
    benchmarked_step_costs,
    equal_compute,
    markdown,
    mcnemar,
    milestones,
    paired_tests,
    paper_table,
    paper_table_block,
    results_of,
    wilson,
    write_paper_table,
)
from lerobot_hop.experiment.select import SelectConfig, select
from lerobot_hop.experiment.units import Unit, claim, run_unit, run_units, start_unit
from lerobot_hop.features import STATE
from lerobot_hop.policies.hop.configuration_hop import HOPConfig

# like lerobot-train: refuses an existing output directory, then writes its output
WRITE = "import pathlib, sys; out = pathlib.Path(sys.argv[1]); out.mkdir(); (out / 'out').write_text('ok')"


def writer(tmp_path: Path, name: str = "train", resumes: bool = False, needs: tuple[Unit, ...] = ()) -> Unit:
    out = tmp_path / name
    return Unit(name, [sys.executable, "-c", WRITE, str(out)], out, needs=needs, resumes=resumes)


def test_an_interrupted_unit_is_cleared_and_rerun(tmp_path):
    unit = writer(tmp_path)
    unit.workdir.mkdir()  # what a killed run left
    (unit.workdir / "partial").write_text("")
    assert run_unit(unit).status == "ran"
    assert (unit.workdir / "out").read_text() == "ok"
    assert not (unit.workdir / "partial").exists()
    assert json.loads(unit.done.read_text())["exit_code"] == 0
    assert unit.log.read_text().startswith("$ ")


def test_a_finished_unit_is_skipped(tmp_path):
    unit = writer(tmp_path)
    assert run_unit(unit).status == "ran"
    (unit.workdir / "out").write_text("earlier")
    assert run_unit(unit).status == "done"
    assert (unit.workdir / "out").read_text() == "earlier"


def test_a_failed_unit_blocks_only_its_dependants(tmp_path):
    broken = writer(tmp_path, "broken", resumes=True)  # resumes: the leftover dir stays, mkdir fails
    broken.workdir.mkdir()
    dependant = writer(tmp_path, "eval", needs=(broken,))
    independent = writer(tmp_path, "other")
    assert run_unit(broken).status == "failed"
    assert not broken.done.exists()
    assert run_unit(dependant).status == "blocked"
    assert not dependant.workdir.exists()
    assert run_unit(independent).status == "ran"


# like a training run: writes its start and end times (after a second) and its thread setting
TIMED = (
    "import os, pathlib, sys, time; out = pathlib.Path(sys.argv[1]); out.mkdir(); start = time.time();"
    " time.sleep(1.0); (out / 'times').write_text(f'{start} {time.time()}');"
    " (out / 'threads').write_text(os.environ.get('OMP_NUM_THREADS', ''))"
)


def timed(tmp_path: Path, name: str, needs: tuple[Unit, ...] = ()) -> Unit:
    out = tmp_path / name
    return Unit(name, [sys.executable, "-c", TIMED, str(out)], out, needs=needs)


def interval(unit: Unit) -> tuple[float, float]:
    start, end = map(float, (unit.workdir / "times").read_text().split())
    return start, end


def test_jobs_run_independent_units_side_by_side_and_each_after_its_inputs(tmp_path, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    first, second = timed(tmp_path, "first"), timed(tmp_path, "second")
    after_first = timed(tmp_path, "after_first", needs=(first,))
    outcomes = run_units([first, after_first, second], jobs=2)
    assert [o.status for o in outcomes] == ["ran", "ran", "ran"]
    (a0, a1), (b0, b1), (c0, _) = interval(first), interval(second), interval(after_first)
    assert a0 < b1 and b0 < a1  # first and second overlapped
    assert c0 >= a1  # after_first waited for its input
    assert (first.workdir / "threads").read_text() == "2"  # 4 cores / 2 jobs


def test_an_exclusive_unit_runs_alone_on_every_core(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # as the grid is started: one thread a unit
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    before = timed(tmp_path, "before")
    alone = replace(timed(tmp_path, "alone"), exclusive=True)
    after = timed(tmp_path, "after")
    outcomes = run_units([before, alone, after], jobs=2)
    assert [o.status for o in outcomes] == ["ran", "ran", "ran"]
    (_, a1), (b0, b1), (c0, _) = interval(before), interval(alone), interval(after)
    assert b0 >= a1  # waited for the unit running before it
    assert c0 >= b1  # the unit after it was held back, though a job slot was free
    assert (alone.workdir / "threads").read_text() == "4"
    assert (after.workdir / "threads").read_text() == "1"


def test_a_unit_another_process_runs_is_waited_for_never_cleared(tmp_path):
    unit = timed(tmp_path, "prior")
    dependant = timed(tmp_path, "bc", needs=(unit,))
    elsewhere = claim(unit)  # another process's lock (flock: separate open files conflict)
    unit.workdir.mkdir()
    (unit.workdir / "partial").write_text("")  # what the other process has written so far
    assert start_unit(unit).status == "busy"
    assert (unit.workdir / "partial").exists()

    def other_process_finishes():
        time.sleep(1.5)
        unit.done.write_text("{}")
        elsewhere.close()

    thread = threading.Thread(target=other_process_finishes)
    thread.start()
    outcomes = run_units([unit, dependant])
    thread.join()
    assert [o.status for o in outcomes] == ["done", "ran"]
    assert (unit.workdir / "partial").exists() and not (unit.workdir / "times").exists()


def test_a_unit_whose_other_process_died_is_taken_over(tmp_path):
    unit = timed(tmp_path, "prior")
    elsewhere = claim(unit)
    unit.workdir.mkdir()
    elsewhere.close()  # that process was killed: its lock is gone, its leftovers stay
    assert run_unit(unit).status == "ran"
    assert (unit.workdir / "times").exists()


# a runner of one long unit, as `python -m lerobot_hop.experiment` runs the grid
RUNNER = """
import sys, pathlib
from lerobot_hop.experiment.units import Unit, run_units
out = pathlib.Path(sys.argv[1])
child = "import os, pathlib, sys, time; pathlib.Path(sys.argv[1]).write_text(str(os.getpid()));"
child += " time.sleep(600)"
run_units([Unit("train", [sys.executable, "-c", child, str(out.parent / "pid")], out)])
"""


def test_a_terminated_runner_stops_its_units_and_leaves_them_unfinished(tmp_path):
    unit_dir = tmp_path / "train"
    runner = subprocess.Popen([sys.executable, "-c", RUNNER, str(unit_dir)])
    pid_file = tmp_path / "pid"
    deadline = time.monotonic() + 180
    while not pid_file.exists() or not pid_file.read_text():
        assert runner.poll() is None and time.monotonic() < deadline, "the unit never started"
        time.sleep(0.1)
    runner.send_signal(signal.SIGTERM)  # what `kill <runner>` or a session's end sends
    assert runner.wait(60) != 0
    with pytest.raises(ProcessLookupError):  # the unit did not outlive its runner, orphaned
        os.kill(int(pid_file.read_text()), 0)
    assert not (unit_dir / "unit_done.json").exists()


def flag(command: list[str], name: str) -> str:
    """The value of `--name=value` in a command."""
    return next(a.split("=", 1)[1] for a in command if a.startswith(f"--{name}="))


def test_arms_share_demos_budget_and_eval_seeds(tmp_path):
    cfg = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    assert len({u.workdir for u in units}) == len(units)  # every unit has its own folder
    by_cell: dict[tuple, list] = {}
    for run in runs:
        by_cell.setdefault((run.task, run.num_demos, run.seed), []).append(run)
    for cell_runs in by_cell.values():
        assert len({r.arm for r in cell_runs}) == len(cfg.tasks[0].arms)
        for name in ("dataset.root", "batch_size"):
            assert len({flag(r.train.command, name) for r in cell_runs}) == 1, name
        for family in (BASELINE_ARMS, set(ARMS) - set(BASELINE_ARMS)):  # each its own budget
            assert len({flag(r.train.command, "steps") for r in cell_runs if r.arm in family}) == 1
        eval_seeds = {flag(u.command, "seed") for r in cell_runs for u in r.evals.values()}
        assert eval_seeds == {str(cfg.eval.seed)}
        validation_seeds = {flag(u.command, "seed") for r in cell_runs for u in r.validations.values()}
        assert validation_seeds == {str(cfg.eval.validation_seed)}


@pytest.mark.parametrize("scale", ["cpu", "paper"])
def test_every_checkpoint_is_validated_and_the_selected_one_tested(tmp_path, scale):
    cfg = parse([f"--scale={scale}", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    order = {u.workdir: i for i, u in enumerate(units)}
    for run in runs:
        steps = cfg.training(run.arm).checkpoint_steps()
        assert sorted(run.validations) == steps and steps[-1] == int(flag(run.train.command, "steps"))
        for step, unit in run.validations.items():
            assert flag(unit.command, "policy.path") == str(checkpoint(run.train, step))
            assert flag(unit.command, "eval.n_episodes") == str(cfg.eval.validation_episodes)
            assert flag(unit.command, "env.camera_episodes") == "0"  # validation films nothing
        assert [u.workdir for u in run.select.needs] == [u.workdir for u in run.validations.values()]
        for unit in run.evals.values():
            assert unit.needs == (run.select,)
            assert flag(unit.command, "policy.path") == str(run.select.workdir / "pretrained_model")
            assert flag(unit.command, "eval.n_episodes") == str(cfg.eval.n_episodes)
        if cfg.eval.equal_budget_step is None:
            assert run.equal_budget is None
        else:
            equal_step = cfg.eval.equal_budget_step
            assert flag(run.equal_budget.command, "policy.path") == str(checkpoint(run.train, equal_step))
    # each run whole (train, validations, select, every test) before the next run trains, in config
    # order: a session that trains a run also tests it, so its checkpoints are never needed again
    trains = [order[r.train.workdir] for r in runs]
    assert trains == sorted(trains)
    for run, next_train in zip(runs, [*trains[1:], len(units)], strict=True):
        positions = [order[u.workdir] for u in run.units]
        assert positions == sorted(positions) and positions[-1] < next_train
        members = {u.workdir for u in run.units}
        tests = [*run.evals.values(), *([run.equal_budget] if run.equal_budget else [])]
        assert members >= {u.workdir for u in (*tests, run.select)}


def test_pretrained_arms_finetune_their_own_prior(tmp_path):
    """hop_pretrained starts from the full prior; hand_only_pretrained from the prior trained without
    the object, and finetunes with it (its PointNet starts untrained)."""
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    priors = {u.workdir.name: u for u in units if u.name.startswith("pretrain")}
    assert flag(priors["hand_only"].command, "policy.mask_object_observation") == "true"
    assert "--policy.mask_object_observation=true" not in priors["hop"].command
    for run in runs:
        if run.arm in ("hop_pretrained", "hand_only_pretrained"):
            prior = priors["hop" if run.arm == "hop_pretrained" else "hand_only"]
            assert prior in run.train.needs
            assert flag(run.train.command, "policy.path") == str(checkpoint(prior))
            unmask = ["--policy.mask_object_observation=false"] if run.arm == "hand_only_pretrained" else []
            assert [a for a in run.train.command if a.startswith("--policy.mask_object")] == unmask


def test_every_hop_network_from_initialisation_has_the_experiment_size(tmp_path):
    """The priors and the scratch arms are built at `hop`'s size (the policy's own by default); a
    pretrained arm takes its prior's size, so the pair compared differs only in its initialisation."""
    assert asdict(ExperimentConfig().hop) == {k: getattr(HOPConfig(), k) for k in asdict(HopNetworkConfig())}
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}", "--hop.dim_model=96", "--hop.n_layers=3",
                 "--hop.depth_channels=[8,16]"])  # fmt: skip
    units, runs = build_plan(cfg)
    fresh = [u for u in units if "--policy.type=hop" in u.command]
    assert {u.workdir.name for u in fresh if u.name.startswith("pretrain")} == set(cfg.priors)
    assert {r.arm for r in runs if r.train in fresh} == {"hop_scratch", "hop_depth_scratch"}
    size_flags = ("--policy.dim_model", "--policy.n_layers", "--policy.n_heads", "--policy.pointnet")
    for unit in fresh:
        assert (flag(unit.command, "policy.dim_model"), flag(unit.command, "policy.n_layers")) == ("96", "3")
    for run in runs:
        if run.arm.endswith("_pretrained"):
            assert not [a for a in run.train.command if a.startswith(size_flags)]
    prior = next(u for u in fresh if u.workdir.name == "hop")
    size = [a.replace("--policy.", "--") for a in prior.command if a.startswith(size_flags)]
    built = draccus.parse(HOPConfig, args=size)  # the flags as lerobot-train's parser reads them
    assert (built.dim_model, built.n_layers) == (96, 3)
    assert built.pointnet_hidden_dims == cfg.hop.pointnet_hidden_dims
    for unit in fresh:  # the depth networks' CNN is sized too; the point-cloud ones carry no CNN flag
        depth = "--policy.object_observation=depth" in unit.command
        assert any(a.startswith("--policy.depth_channels=") for a in unit.command) == depth, unit.name
    depth_prior = next(u for u in fresh if u.workdir.name == "hop_depth")
    flags = [a.replace("--policy.", "--") for a in depth_prior.command if a.startswith("--policy.depth_")]
    assert draccus.parse(HOPConfig, args=flags).depth_channels == [8, 16]


def test_validation_seeds_must_not_overlap_test_seeds():
    with pytest.raises(ValueError, match="overlap the test seeds"):
        EvalConfig(n_episodes=50, seed=1000, validation_seed=1040)
    with pytest.raises(ValueError, match="not a checkpoint step"):
        ExperimentConfig(
            bc=TrainingConfig(steps=9000, save_freq=1000), eval=EvalConfig(equal_budget_step=9500)
        )


def _validation(tmp_path: Path, scores: dict[int, tuple[float, float]]) -> tuple[Path, Path]:
    """Fake lerobot-eval validation outputs and lerobot-train checkpoints for `select`."""
    checkpoints = tmp_path / "train" / "checkpoints"
    for step, (success, reward) in scores.items():
        info = {"overall": {"pc_success": 100 * success, "avg_max_reward": reward, "n_episodes": 10}}
        (tmp_path / "val" / f"{step:06d}").mkdir(parents=True)
        (tmp_path / "val" / f"{step:06d}" / "eval_info.json").write_text(json.dumps(info))
        for part in ("pretrained_model", "training_state"):
            (checkpoints / f"{step:06d}" / part).mkdir(parents=True)
    (checkpoints / "last").symlink_to(f"{max(scores):06d}")
    return tmp_path / "val", checkpoints


def test_select_takes_the_best_validation_score_and_prunes_the_rest(tmp_path):
    val, checkpoints = _validation(
        tmp_path, {1000: (0.3, 1.0), 2000: (0.6, 1.0), 3000: (0.6, 2.0), 4000: (0.2, 3.0)}
    )
    out = tmp_path / "selected"
    chosen = select(SelectConfig(val, checkpoints, out, keep_steps=[1000]))
    assert chosen.step == 3000  # ties on success go to the higher reward
    assert (out / "pretrained_model").resolve() == (checkpoints / "003000" / "pretrained_model").resolve()
    assert json.loads((out / "selection.json").read_text())["selected_step"] == 3000
    assert sorted(p.name for p in checkpoints.iterdir() if p.name.isdigit()) == ["001000", "003000", "004000"]
    assert not list(checkpoints.glob("*/training_state"))
    assert (checkpoints / "last" / "pretrained_model").is_dir()


def test_select_breaks_full_ties_toward_the_earlier_checkpoint(tmp_path):
    val, checkpoints = _validation(tmp_path, {1000: (0.5, 1.0), 2000: (0.5, 1.0)})
    assert select(SelectConfig(val, checkpoints, tmp_path / "selected", prune=False)).step == 1000
    assert (checkpoints / "002000" / "training_state").is_dir()


def logged_costs(runs: list, per_step: dict[str, float]):
    """A ledger's two answers equal_compute reads: each arm's logged cost per step, and validation
    records in which a checkpoint at step s won s // 10 of its 2 episodes."""

    class Records:
        def core_seconds_per_step(self, train):
            return next(per_step[r.arm] for r in runs if r.train is train)

        def record(self, unit):
            step = next(s for r in runs for s, u in r.validations.items() if u is unit)
            wins = step // 10
            return {"success_rate": wins / 2, "successes": [True] * wins + [False] * (2 - wins)}

    return Records()


def test_equal_compute_takes_each_arms_checkpoint_nearest_the_cheapest_arms_budget(tmp_path):
    _, runs = build_plan(parse(["--scale=ci", f"--output_dir={tmp_path}"]))
    per_step = {"hop_pretrained": 1.0, "hop_scratch": 1.0, "diffusion": 0.5, "act": 3.0}
    entries = {e["arm"]: e for e in equal_compute(logged_costs(runs, per_step), runs)}
    # diffusion's whole 20 steps cost 10 core-seconds, the least: every arm is read there
    assert {e["core_hours"] for e in entries.values()} == {10 / 3600}
    assert {arm: e["checkpoint_step"] for arm, e in entries.items()} == {
        "hop_pretrained": 10, "hop_scratch": 10, "diffusion": 20, "act": 10,
    }  # fmt: skip
    assert entries["diffusion"]["success_rate"] == 1.0 and entries["act"]["successes"] == [True, False]


def test_equal_compute_prices_steps_by_the_one_machine_benchmark_over_the_logs(tmp_path):
    """Logged seconds come from whichever machine ran a run; a benchmark of every arm in one command
    prices them alike, and its bf16 rows (not how the grid trains) are ignored."""
    _, runs = build_plan(parse(["--scale=ci", f"--output_dir={tmp_path}"]))
    logged = {"hop_pretrained": 1.0, "hop_scratch": 1.0, "diffusion": 0.5, "act": 3.0}
    bench = tmp_path / "step_costs.json"
    rows = [("act", False, 0.125), ("act", True, 0.01), ("diffusion", False, 1.0)]
    bench.write_text(
        json.dumps({"threads": 2, "rows": [{"arm": a, "bf16": b, "s_per_step": s} for a, b, s in rows]})
    )
    step_costs = benchmarked_step_costs(bench)
    assert step_costs == {"act": 0.25, "diffusion": 2.0}  # core-seconds: s/step x its 2 threads
    entries = {e["arm"]: e for e in equal_compute(logged_costs(runs, logged), runs, step_costs)}
    # act's whole 20 steps now cost 5 core-seconds, the least: read there, the others nearest 5
    assert {e["core_hours"] for e in entries.values()} == {5 / 3600}
    assert {arm: e["checkpoint_step"] for arm, e in entries.items()} == {
        "hop_pretrained": 10, "hop_scratch": 10, "diffusion": 10, "act": 20,
    }  # fmt: skip
    assert {arm: e["priced_by"] for arm, e in entries.items()} == {
        "hop_pretrained": "training logs", "hop_scratch": "training logs",
        "diffusion": "benchmark", "act": "benchmark",
    }  # fmt: skip


def test_intervals_and_paired_test_match_known_values():
    low, high = wilson(0, 50)
    assert low == 0.0 and high == pytest.approx(0.0713, abs=1e-3)  # the "rule of three" neighbourhood
    low, high = wilson(25, 50)
    assert low == pytest.approx(0.366, abs=1e-3) and high == pytest.approx(0.634, abs=1e-3)
    assert mcnemar(10, 0) == pytest.approx(2 * 0.5**10)
    assert mcnemar(5, 5) == 1.0 and mcnemar(0, 0) == 1.0


def report_entry(arm: str, seed: int, successes: list[bool], task: str = "t", num_demos: int = 50) -> dict:
    """A test record's entry in a report, as `report.collect` makes it."""
    return {"task": task, "num_demos": num_demos, "condition": "nominal", "arm": arm, "seed": seed,
            "successes": successes, "success_rate": float(np.mean(successes))}  # fmt: skip


def test_paired_tests_pair_the_same_seed_and_episode():
    entry = report_entry
    entries = [entry("hop_pretrained", 0, [True, True, False]), entry("hop_scratch", 0, [False, True, True]),
               entry("hop_pretrained", 1, [True, False]), entry("hop_scratch", 1, [False, False]),
               entry("diffusion", 0, [False, False, False])]  # fmt: skip
    tests = {t["arm"]: t for t in paired_tests(entries)}
    assert (tests["hop_scratch"]["pairs"], tests["hop_scratch"]["reference_only"]) == (5, 2)
    assert tests["hop_scratch"]["arm_only"] == 1
    assert (tests["diffusion"]["pairs"], tests["diffusion"]["seeds"]) == (3, [0])


def test_milestones_pool_the_seeds_that_recorded_them_most_reached_first():
    def entry(seed: int, successes: list[bool], reached: dict | None) -> dict:
        return {**report_entry("act", seed, successes), **({"milestones": reached} if reached else {})}

    first = {"in_bucket": [False, True], "lifted": [True, True], "touched": [True, True]}
    second = {"in_bucket": [False, False], "lifted": [False, True], "touched": [True, True]}
    # seed 2: a LeRobot 0.6 record, without milestones, left out of the pool
    entries = [entry(0, [False, True], first), entry(1, [False, False], second), entry(2, [True, True], None)]
    [cell] = milestones(entries)
    assert (cell["seeds"], cell["episodes"]) == ([0, 1], 4)
    assert cell["reached"] == {"touched": 1.0, "lifted": 0.75, "in_bucket": 0.25, "success": 0.25}
    assert list(cell["reached"]) == ["touched", "lifted", "in_bucket", "success"]


def test_each_arm_is_paired_with_the_hop_arm_that_observes_the_same():
    entries = [report_entry("hop_pretrained", 0, [True, True, False, False]),
               report_entry("diffusion", 0, [True, False, False, False]),
               report_entry("hop_depth_pretrained", 0, [False, False, True, True]),
               report_entry("diffusion_depth", 0, [True, True, True, False])]  # fmt: skip
    tests = {t["arm"]: t for t in paired_tests(entries)}
    assert set(tests) == {"diffusion", "diffusion_depth"}
    assert tests["diffusion"]["reference"] == "hop_pretrained"
    assert (tests["diffusion"]["reference_only"], tests["diffusion"]["arm_only"]) == (1, 0)
    assert tests["diffusion_depth"]["reference"] == "hop_depth_pretrained"
    assert (tests["diffusion_depth"]["reference_only"], tests["diffusion_depth"]["arm_only"]) == (1, 2)


def test_the_papers_table_sets_each_hop_vs_diffusion_difference_against_the_papers(tmp_path):
    """Grasp & pour: HOP far ahead in the paper (1.0 vs 0.20), far behind here; grasp & lift: ahead on
    the point cloud, a point-level tie on depth; a seed only one arm has run counts for neither."""
    good, bad, fair = [True] * 18 + [False] * 2, [True] * 2 + [False] * 18, [True] * 17 + [False] * 3
    entries = [report_entry("hop_depth_pretrained", 0, bad, "hop_grasp_pour", 15),
               report_entry("diffusion_depth", 0, good, "hop_grasp_pour", 15),
               report_entry("hop_pretrained", 0, good, "hop_grasp_lift", 50),
               report_entry("diffusion", 0, bad, "hop_grasp_lift", 50),
               report_entry("hop_depth_pretrained", 0, fair, "hop_grasp_lift", 50),
               report_entry("diffusion_depth", 0, good, "hop_grasp_lift", 50),
               report_entry("hop_pretrained", 1, bad, "hop_grasp_lift", 50)]  # fmt: skip
    for e in entries:
        e.update(checkpoint_step=1000, n_episodes=len(e["successes"]))
    results = {"runs": entries, "paired": paired_tests(entries), "equal_budget": [], "validation": []}
    report = markdown(parse(["--scale=cpu", f"--output_dir={tmp_path}"]), results)
    rows = {line.split(" | ")[0]: line.split(" | ") for line in report.splitlines()}
    pour, lift = rows["| hop_grasp_pour (15)"], rows["| hop_grasp_lift (50)"]
    assert pour[3].startswith("10%") and pour[4].startswith("90%")
    assert pour[-3:] == ["+80 pts", f"-80 pts (p = {mcnemar(0, 16):.2g}): against the paper", "– |"]
    assert lift[-2] == "-5 pts (p = 1): level (its sign against the paper's)"
    assert lift[5].startswith("50% ± 40%")  # hop_pretrained's cell has both its seeds
    assert lift[-1] == f"+80 pts (p = {mcnemar(16, 0):.2g}): as the paper |"  # seed 0: both arms ran it
    drop = rows["| hop_grasp_drop (15)"]  # nothing measured: every simulated cell and difference empty
    assert drop[3:9] == ["–"] * 6 and drop[-2:] == ["–", "– |"]


def test_publishing_rewrites_only_the_paper_table_block_of_a_page(tmp_path):
    entries = [report_entry("hop_pretrained", 0, [True] * 3 + [False], "hop_grasp_lift", 50)]
    entries[0].update(checkpoint_step=1000, n_episodes=4)
    table = paper_table({"runs": entries, "paired": []})
    page = tmp_path / "README.md"
    begin, end = PAPER_TABLE_BLOCK
    page.write_text(f"# Results\n\nbefore\n{begin}\n| a stale | table |\n{end}\n\nafter\n")
    write_paper_table(page, table)
    write_paper_table(page, table)  # again: the same page
    assert page.read_text() == "\n".join(["# Results", "", "before", begin, *table, end, "", "after", ""])
    lift = next(row for row in paper_table_block(page)[1] if row.startswith("| hop_grasp_lift"))
    assert "75% [" in lift and "(1×4)" in lift  # one seed: no spread shown


def test_a_page_without_the_paper_table_block_is_refused_before_anything_runs(tmp_path):
    from lerobot_hop.experiment.__main__ import main

    page = tmp_path / "README.md"
    page.write_text(f"# Results\n{PAPER_TABLE_BLOCK[1]}\n{PAPER_TABLE_BLOCK[0]}\n")  # in the wrong order
    with pytest.raises(SystemExit, match=str(page)):
        main(["--scale=ci", f"--output_dir={tmp_path / 'out'}", f"--paper_table_pages=[{page}]"])
    assert not (tmp_path / "out").exists()


def test_the_pages_show_the_paper_table_of_the_committed_ledger(tmp_path, monkeypatch):
    """README and docs/results.md hold the table exactly as the committed records give it: a record
    committed without republishing them fails here."""
    monkeypatch.chdir(Path(__file__).parents[1])
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    table = paper_table(results_of(cfg, ledger_of(cfg, units, runs), runs))
    drop = next(row for row in table if row.startswith("| hop_grasp_drop"))
    assert "(3×50)" in drop  # the ledger's drop cells were read
    assert {str(page) for page in cfg.paper_table_pages} == {"README.md", "docs/results.md"}
    for page in cfg.paper_table_pages:
        assert paper_table_block(page)[1] == table, page


def resumable_writer(tmp_path: Path, marker: str) -> Unit:
    """Like a training unit: `writer`'s command, resumed (it marks 'resumed') once `marker` exists."""
    out = tmp_path / "train"
    resume = [
        sys.executable,
        "-c",
        "import pathlib, sys; (pathlib.Path(sys.argv[1]) / 'resumed').touch()",
        str(out),
    ]
    return replace(writer(tmp_path), resume_command=resume, resume_marker=out / marker)


def test_an_interrupted_training_run_resumes_from_its_checkpoint(tmp_path):
    unit = resumable_writer(tmp_path, "checkpoint")
    out, marker = unit.workdir, unit.resume_marker
    out.mkdir()
    marker.touch()  # what a killed lerobot-train leaves: its last checkpoint
    assert run_unit(unit).status == "ran"
    assert (out / "resumed").exists() and marker.exists()


def test_a_run_whose_inputs_changed_is_rerun_not_resumed_nor_taken_as_done(tmp_path):
    """The same command on new inputs (a prior retrained into the same folder) has a new fingerprint:
    neither an earlier finished run nor an interrupted one's checkpoint may stand for it."""
    unit = resumable_writer(tmp_path, "ckpt")
    out = unit.workdir
    assert run_units([unit], fingerprints={out: "old"})[0].status == "ran"
    assert run_units([unit], fingerprints={out: "old"})[0].status == "done"
    (out / "out").write_text("old inputs")
    assert run_units([unit], fingerprints={out: "new"})[0].status == "ran"
    assert (out / "out").read_text() == "ok"
    assert json.loads(unit.done.read_text())["fingerprint"] == "new"

    shutil.rmtree(out)
    out.mkdir()
    (out / "ckpt").touch()  # a killed run of the "new" inputs: resumed
    assert run_units([unit], fingerprints={out: "new"})[0].status == "ran" and (out / "resumed").exists()
    shutil.rmtree(out)
    out.mkdir()
    (out / "ckpt").touch()  # a killed run, then the inputs changed: cleared and rerun from the start
    assert run_units([unit], fingerprints={out: "newer"})[0].status == "ran"
    assert not (out / "resumed").exists() and (out / "out").read_text() == "ok"


def test_a_unit_waits_for_its_input_to_rerun_on_new_inputs(tmp_path, monkeypatch):
    """An input done on earlier inputs is not done: what reads it (the validation of a BC run whose
    prior was retrained) waits for its rerun instead of reading the earlier run's output, also while
    that input itself still waits for its own."""
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    prior = timed(tmp_path, "prior")
    bc = timed(tmp_path, "bc", needs=(prior,))
    validate = timed(tmp_path, "validate", needs=(bc,))
    units = [prior, bc, validate]
    for inputs in ("old", "new"):
        outcomes = run_units(units, jobs=2, fingerprints={u.workdir: inputs for u in units})
        assert [o.status for o in outcomes] == ["ran", "ran", "ran"]
        assert interval(prior)[1] <= interval(bc)[0] and interval(bc)[1] <= interval(validate)[0]


def test_demo_seeds_never_overlap_evaluation_seeds(tmp_path):
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}"])
    units, _ = build_plan(cfg)
    evaluated = set(range(cfg.eval.seed, cfg.eval.seed + cfg.eval.n_episodes))
    validated = set(range(cfg.eval.validation_seed, cfg.eval.validation_seed + cfg.eval.validation_episodes))
    for unit in units:
        if unit.name.startswith("demos"):
            start, demos = int(flag(unit.command, "seed")), int(flag(unit.command, "num_demos"))
            recorded = range(start, start + 3 * demos)  # record's default attempt budget
            assert not set(recorded) & evaluated, unit.name
            assert not set(recorded) & validated, unit.name


def test_adding_a_seed_only_adds_units(tmp_path):
    base = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    more = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    more.tasks[0].seeds = [*more.tasks[0].seeds, 7]
    before = {u.workdir: u.command for u in build_plan(base)[0]}
    after = {u.workdir: u.command for u in build_plan(more)[0]}
    assert all(after[w] == c for w, c in before.items())
    assert len(after) > len(before)


def test_only_runs_the_named_units_and_what_they_need(tmp_path):
    units, _ = build_plan(parse(["--scale=cpu", f"--output_dir={tmp_path}"]))
    assert [u.name for u in needed_by(units, ["pretrain hand_only"])] == ["corpus", "pretrain hand_only"]
    one_run = {u.name for u in needed_by(units, ["* hop_grasp_lift hop_pretrained n50 s1*"])}
    run = "hop_grasp_lift hop_pretrained n50 s1"
    assert {"corpus", "pretrain hop", "demos hop_grasp_lift n50 s1", f"bc {run}", f"select {run}"} <= one_run
    assert not any("s0" in name or "scratch" in name or "hand_only" in name for name in one_run)
    with pytest.raises(SystemExit, match="no unit"):
        needed_by(units, ["pretrain nothing"])


def test_only_the_exclusive_arms_training_runs_alone(tmp_path):
    units, _ = build_plan(parse(["--scale=cpu", f"--output_dir={tmp_path}"]))
    alone = {u.name for u in units if u.exclusive}
    trained = {u.name for u in units if u.name.startswith("bc ") and u.name.split()[2] in DEPTH_ARMS}
    assert trained and alone == trained  # their evaluations and every point-cloud arm share the cores
    with pytest.raises(ValueError, match="exclusive_arms: unknown arms"):
        ExperimentConfig(exclusive_arms=["difusion_depth"])


def test_report_only_runs_nothing_and_reports_what_finished(tmp_path):
    from lerobot_hop.experiment.__main__ import main

    assert main(["--scale=ci", f"--output_dir={tmp_path}", "--report_only=true"]) == 0
    units, _ = build_plan(parse(["--scale=ci", f"--output_dir={tmp_path}"]))
    assert not any(u.workdir.exists() or u.log.exists() for u in units)
    assert json.loads((tmp_path / "results.json").read_text())["runs"] == []


def test_dry_run_calls_a_unit_done_only_on_these_inputs(tmp_path, capsys):
    """The plan printed must match what the runner will do: a result of earlier inputs is rerun."""
    from lerobot_hop.experiment.__main__ import main

    ledger = tmp_path / "ledger"
    given = ["--scale=ci", f"--output_dir={tmp_path}", f"--ledger_dir={ledger}", "--dry_run=true"]
    cfg = parse(given)
    units, runs = build_plan(cfg)
    fingerprint = ledger_of(cfg, units, runs).fingerprint
    current, earlier = units[0], units[1]
    for unit, stamp in ((current, fingerprint[current.workdir]), (earlier, "earlier inputs")):
        unit.workdir.mkdir(parents=True)
        unit.done.write_text(json.dumps({"command": unit.command, "fingerprint": stamp}))
    assert main(given) == 0
    printed = capsys.readouterr().out
    assert f"[done] {current.name}\n" in printed
    assert f"[stale: rerun] {earlier.name}\n" in printed
    assert f"[todo] {units[2].name}\n" in printed


def test_unknown_arm_or_condition_is_refused():
    with pytest.raises(ValueError, match="unknown arms"):
        ExperimentConfig(tasks=[TaskRuns(arms=["hop_scratch", "resnet"])])
    with pytest.raises(ValueError, match="do not apply"):
        ExperimentConfig(tasks=[TaskRuns(task="hop_open_cabinet", conditions=["held_out"])])
    with pytest.raises(ValueError, match="do not apply"):  # one object: no held-out set
        ExperimentConfig(tasks=[TaskRuns(task="hop_grasp_drop", conditions=["held_out"])])
    with pytest.raises(ValueError, match="unknown task"):
        ExperimentConfig(tasks=[TaskRuns(task="hop_grasp_juggle")])


def test_every_env_type_has_its_evaluation_conditions():
    assert set(TASK_CONDITIONS) == set(GYM_TASKS)
    assert all(set(c) <= set(CONDITION_FLAGS) and "nominal" in c for c in TASK_CONDITIONS.values())


def test_loss_curve_reads_lerobot_train_logs(tmp_path):
    log = tmp_path / "train.log"
    log.write_text(
        "INFO ot_train.py:641 step:500 smpl:32K ep:146 epch:2.92 loss:0.035 grdn:1.1 lr:2.9e-04\n"
        "Training: 50%|#####| 999/2000\rINFO ot_train.py:641 step:1K smpl:64K loss:0.021 grdn:0.9\n"
    )
    assert loss_curve(log, log_freq=500) == [(500, 0.035), (1000, 0.021)]


def test_loss_curve_of_a_resumed_run_goes_on_from_its_checkpoint(tmp_path):
    """Killed after logging step 300 past its step-200 checkpoint, resumed from 200: the resumed
    losses are steps 300 and 400, and replace the interrupted run's step 300."""
    line = "INFO ot_train.py:641 step:{} smpl:1K loss:{} grdn:0.9\n"
    log = tmp_path / "train.log"
    log.write_text(
        "$ lerobot-train --steps=400 --save_freq=200\n"
        + line.format(100, 0.5) + line.format(200, 0.4)
        + "INFO ot_train.py:929 Checkpoint policy after step 200\n"
        + line.format(300, 0.3)
        + "$ lerobot-train --config_path=.../train_config.json --resume=true\n"
        + line.format(300, 0.25) + line.format(400, 0.2)
    )  # fmt: skip
    assert loss_curve(log, log_freq=100) == [(100, 0.5), (200, 0.4), (300, 0.25), (400, 0.2)]


def test_depth_arms_train_and_evaluate_on_depth_units_of_their_own(tmp_path):
    cfg = parse(["--scale=paper", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    by_name = {u.name: u for u in units}
    corpus, prior = by_name["corpus depth"], by_name["pretrain hop_depth"]
    assert (
        "--retarget.depth=true" in corpus.command and "--retarget.depth=true" not in by_name["corpus"].command
    )
    assert prior.needs == (corpus,) and "--policy.object_observation=depth" in prior.command
    assert flag(prior.command, "dataset.root") == str(corpus.workdir / "dataset")
    depth_runs = [r for r in runs if r.arm in DEPTH_ARMS]
    assert {r.arm for r in depth_runs} == set(DEPTH_ARMS)
    for run in runs:
        depth = run.arm in DEPTH_ARMS
        assert run.observation == ("depth" if depth else "pointcloud")
        demos = next(u for u in run.train.needs if u.name.startswith("demos"))
        assert demos.workdir.name.startswith("depth_") == depth
        assert ("--env.obs_type=pointcloud_pixels" in demos.command) == depth
        for unit in run.evals.values():
            assert ("--env.obs_type=pointcloud_pixels" in unit.command) == depth
    # depth and point-cloud demos of a cell record the same episodes
    cells = {(r.task, r.num_demos, r.seed) for r in depth_runs}
    for task, n, seed in cells:
        pair = [by_name[f"demos {task}{kind} n{n} s{seed}"] for kind in ("", " depth")]
        assert flag(pair[0].command, "seed") == flag(pair[1].command, "seed")
    hop_depth = {r.arm: r.train.command for r in depth_runs}
    assert "--policy.object_observation=depth" in hop_depth["hop_depth_scratch"]
    assert flag(hop_depth["hop_depth_pretrained"], "policy.path").startswith(str(prior.workdir))
    features = json.loads(flag(hop_depth["diffusion_depth"], "policy.input_features"))
    assert set(features) == {"observation.state", "observation.image"}  # not the point cloud
    # the image recipe's optimiser, not the low-dim one at which the ResNet's features collapse
    d = cfg.diffusion
    assert d.image_lr < d.lr
    point_cloud = next(r.train.command for r in runs if r.arm == "diffusion")
    for command, lr, warmup in ((hop_depth["diffusion_depth"], d.image_lr, d.image_warmup_steps),
                                (point_cloud, d.lr, d.warmup_steps)):  # fmt: skip
        assert float(flag(command, "policy.optimizer_lr")) == lr
        assert int(flag(command, "policy.scheduler_warmup_steps")) == warmup


def test_adding_the_depth_setting_only_adds_units(tmp_path):
    full = parse(["--scale=paper", f"--output_dir={tmp_path}"])
    without = parse(["--scale=paper", f"--output_dir={tmp_path}"])
    without.tasks = [t for t in without.tasks if not set(t.arms) & set(DEPTH_ARMS)]
    assert len(without.tasks) < len(full.tasks)
    before = {u.workdir: (u.name, u.command) for u in build_plan(without)[0]}
    after = {u.workdir: (u.name, u.command) for u in build_plan(full)[0]}
    assert all(after[w] == c for w, c in before.items())


@pytest.mark.slow
def test_ci_depth_scale_end_to_end(tmp_path):
    """The depth setting through the real commands at toy size: depth corpus, depth prior, depth
    demos, the three depth arms and lerobot-eval on the env's depth image."""
    command = [sys.executable, "-m", "lerobot_hop.experiment", "--scale=ci_depth", f"--output_dir={tmp_path}"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert {(r["arm"], r["observation"]) for r in results["runs"]} == {(a, "depth") for a in DEPTH_ARMS}
    for entry in results["runs"]:
        assert 0.0 <= entry["success_rate"] <= 1.0 and entry["final_train_loss"] is not None
    assert "| hop_grasp_lift | diffusion_depth | depth |" in (tmp_path / "results.md").read_text()
    cfg = parse(["--scale=ci_depth", f"--output_dir={tmp_path}"])
    _, runs = build_plan(cfg)
    for run in runs:
        config = json.loads((checkpoint(run.train) / "config.json").read_text())
        if run.arm == "diffusion_depth":
            assert set(config["input_features"]) == {"observation.state", "observation.image"}
            assert config["optimizer_lr"] == cfg.diffusion.image_lr
        else:  # HOP's depth CNN, though the demos also hold the point cloud
            assert config["object_observation"] == "depth"
        demos = next(u for u in run.train.needs if u.name.startswith("demos"))
        assert_inputs_normalised(checkpoint(run.train), demos.workdir)


def dataset_frames(root: Path, keys: list[str]) -> dict[str, torch.Tensor]:
    """Every frame of a LeRobot dataset's `keys`, stacked, from its parquet files."""
    table = pd.concat([pd.read_parquet(f) for f in sorted((root / "data").glob("*/*.parquet"))])
    return {key: torch.tensor(np.stack(table[key].to_numpy()), dtype=torch.float32) for key in keys}


def assert_inputs_normalised(checkpoint_dir: Path, dataset_root: Path) -> None:
    """Every vector input (state, environment_state) of a trained policy leaves its own preprocessor
    rescaled to unit size: never raw. Point sets (N, 3) enter HOP's point encoder in metres, by design."""
    config = PreTrainedConfig.from_pretrained(checkpoint_dir)
    features = {key: list(f.shape) for key, f in config.input_features.items()}
    if config.type == "hop":  # its config lists every dataset feature; the model reads these two
        features = {key: features[key] for key in (STATE, config.object_feature_key)}
    vectors = [key for key, shape in features.items() if len(shape) == 1]
    assert vectors, features
    raw = dataset_frames(dataset_root, vectors)
    preprocessor = PolicyProcessorPipeline.from_pretrained(checkpoint_dir, "policy_preprocessor.json")
    normalised = preprocessor(dict(raw))
    for key in vectors:
        assert not torch.allclose(normalised[key], raw[key]), f"{checkpoint_dir}: {key} enters unnormalised"
        assert normalised[key].abs().max() <= 5.0, f"{checkpoint_dir}: {key} not at unit scale"
    for key in set(features) - set(vectors):
        if len(features[key]) == 2:  # a point set: metres within the workspace
            assert dataset_frames(dataset_root, [key])[key].abs().max() < 2.0


def test_baseline_commands_train_and_evaluate_on_this_lerobot(tmp_path):
    """The plan's diffusion and ACT commands (their flags: input features, normalisation mapping,
    sizes) through this LeRobot's lerobot-train and lerobot-eval: the `ci` chain's LeRobot-facing part
    for a second LeRobot release, at a sixth of its units."""
    cfg = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    _, runs = build_plan(cfg)
    baselines = [run for run in runs if run.arm in ("diffusion", "act")]
    demos = next(u for u in baselines[0].train.needs if u.name.startswith("demos"))
    first_checkpoint = min(baselines[0].validations)
    units = [demos] + [u for run in baselines for u in (run.train, run.validations[first_checkpoint])]
    outcomes = run_units(units)
    assert [o.status for o in outcomes] == ["ran"] * len(units), [(o.unit.name, o.detail) for o in outcomes]
    for run in baselines:
        assert_inputs_normalised(checkpoint(run.train), demos.workdir)
        if run.arm == "diffusion":  # the objective and optimiser the anchor was solved with reach LeRobot
            trained = json.loads((checkpoint(run.train) / "config.json").read_text())
            d = cfg.diffusion
            assert (trained["prediction_type"], trained["optimizer_lr"]) == (d.prediction_type, d.lr)
            assert trained["scheduler_warmup_steps"] == d.warmup_steps
        info = run.validations[first_checkpoint].workdir / "eval_info.json"
        assert len(episodes(info)["successes"]) == cfg.eval.validation_episodes


@pytest.mark.slow
def test_ci_scale_end_to_end_then_cached(tmp_path):
    """The real chain at toy size, by the selection protocol; every arm's inputs reach its network
    normalised; a second invocation finds every unit done and reruns nothing; on a fresh machine (an
    empty output dir, the same ledger) nothing the ledger holds is rerun and the report is the same."""
    published, ledger = tmp_path / "published", tmp_path / "ledger"
    command = [
        sys.executable, "-m", "lerobot_hop.experiment", "--scale=ci", f"--output_dir={tmp_path}",
        f"--publish_dir={published}", f"--ledger_dir={ledger}", f"--release_dir={tmp_path / 'releases'}",
    ]  # fmt: skip
    first = subprocess.run(command, capture_output=True, text=True, timeout=2400)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    cfg = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    expected = {(arm, c) for runs in cfg.tasks for arm in runs.arms for c in runs.conditions}
    assert {(r["arm"], r["condition"]) for r in results["runs"]} == expected
    for entry in results["runs"]:
        assert 0.0 <= entry["success_rate"] <= 1.0 and len(entry["successes"]) == cfg.eval.n_episodes
        assert entry["n_episodes"] == cfg.eval.n_episodes and entry["checkpoint_step"] in (10, 20)
        assert entry["final_train_loss"] is not None
        low, high = entry["ci95"]
        assert low <= entry["success_rate"] <= high
    arms = {arm for runs in cfg.tasks for arm in runs.arms}
    assert {(v["arm"], v["step"]) for v in results["validation"]} == {(a, s) for a in arms for s in (10, 20)}
    assert {e["arm"] for e in results["equal_budget"]} == arms
    assert {t["arm"] for t in results["paired"]} == arms - {"hop_pretrained"}
    assert {(e["arm"], e["checkpoint_step"] in (10, 20)) for e in results["equal_compute"]} == {
        (a, True) for a in arms
    }
    _, runs = build_plan(cfg)
    for run in runs:
        demos = next(u for u in run.train.needs if u.name.startswith("demos"))
        assert_inputs_normalised(run.select.workdir / "pretrained_model", demos.workdir)
    report = (tmp_path / "results.md").read_text().splitlines()
    for run in runs:  # one row per run: its validation curve and its tested checkpoint's step
        key = {"task": run.task, "arm": run.arm, "seed": run.seed, "num_demos": run.num_demos}
        mine = [r for r in results["validation"] + results["runs"] if key.items() <= r.items()]
        curve = "/".join(
            f"{v['success_rate']:.0%}" for v in sorted(mine, key=lambda v: v.get("step", 0)) if "step" in v
        )
        tested = next(r["checkpoint_step"] for r in mine if "condition" in r)
        row = f"| {run.task} | {run.arm} | {run.num_demos} | {run.seed} | {curve} | {tested} | "
        assert sum(line.startswith(row) for line in report) == 1, (row, report)
    for name in ("success_vs_steps.png", "success_vs_demos.png", "conditions.png", "loss_curves.png",
                 "results.md"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 0
        assert (published / name).read_bytes() == (tmp_path / name).read_bytes()
    for run in runs:  # only the filmed episodes leave a video
        for unit in run.evals.values():
            videos = sorted((unit.workdir / "videos").rglob("*.mp4"))
            assert len(videos) == cfg.eval.filmed_episodes and all(v.stat().st_size > 0 for v in videos)
        assert not (run.validations[10].workdir / "videos").exists()
    if Version(version("lerobot")) >= Version("0.7"):  # lerobot-eval keeps the env's milestones
        for entry in results["runs"]:
            env = make_task_env(entry["task"])
            env.reset(seed=0)
            assert set(entry["milestones"]) == set(env.unwrapped.reached), entry["arm"]
            env.close()
        assert {(c["arm"], c["condition"]) for c in results["milestones"]} == expected
    units, _ = build_plan(cfg)
    stamps = {u.done: u.done.stat().st_mtime_ns for u in units}
    second = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stdout[-3000:]
    assert {u.done: u.done.stat().st_mtime_ns for u in units} == stamps

    fresh = tmp_path / "fresh_clone"
    fresh_command = [*command[:3], "--scale=ci", f"--output_dir={fresh}", *command[5:]]
    third = subprocess.run(fresh_command, capture_output=True, text=True, timeout=600)
    assert third.returncode == 0, third.stdout[-3000:]
    # the report, and nothing else
    assert sorted(p.name for p in fresh.iterdir()) == sorted(p.name for p in published.iterdir())
    again = json.loads((fresh / "results.json").read_text())
    assert again == results and (fresh / "results.md").read_text() == (tmp_path / "results.md").read_text()
