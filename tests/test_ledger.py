"""The results ledger: fingerprints, records that make a plan skip work on any machine, checkpoints
kept in the ledger replacing the units that trained them."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.budget import MIN_STEPS, budget_from_curve, budget_over_curves, needs_more_steps
from lerobot_hop.experiment.ledger import (
    Ledger,
    Result,
    canonical_command,
    fingerprints,
    loss_curve,
    training_seconds,
)
from lerobot_hop.experiment.plan import build_plan, results_of
from lerobot_hop.experiment.report import budget_check
from lerobot_hop.experiment.units import Unit, run_units

# a "training" that writes a checkpoint folder, and an "evaluation" that reads one and writes a score
TRAIN = (
    "import json, pathlib, sys; out = pathlib.Path(sys.argv[1]); model = out / 'model';"
    " model.mkdir(parents=True); (model / 'config.json').write_text(json.dumps({'weights': sys.argv[2]}))"
)
EVAL = (
    "import json, pathlib, sys; out = pathlib.Path(sys.argv[2]); out.mkdir();"
    " model = pathlib.Path(sys.argv[1].split('=', 1)[1]);"
    " (out / 'score.json').write_text((model / 'config.json').read_text())"
)


def fingerprint_map(cfg) -> dict[str, str]:
    units, _ = build_plan(cfg)
    by_workdir = fingerprints(units, cfg.output_dir)
    return {u.name: by_workdir[u.workdir] for u in units}


def test_fingerprints_ignore_the_machine_and_follow_every_upstream_change(tmp_path):
    a = fingerprint_map(parse(["--scale=cpu", f"--output_dir={tmp_path / 'a'}"]))
    b = fingerprint_map(parse(["--scale=cpu", f"--output_dir={tmp_path / 'b'}", "--device=cuda"]))
    assert a == b  # another output dir, another device: the same results
    longer = fingerprint_map(parse(["--scale=cpu", f"--output_dir={tmp_path / 'a'}", "--bc.steps=10000"]))
    changed = {name for name in a if a[name] != longer.get(name)}
    # the hop arms' training and everything downstream of it, and nothing else
    assert "bc hop_grasp_lift hop_scratch n50 s0" in changed
    assert "eval hop_grasp_lift hop_pretrained n50 s0 nominal" in changed
    assert not any(name.startswith(("demos", "corpus", "pretrain")) for name in changed)
    assert not any(" diffusion " in name or " act " in name for name in changed)
    more_episodes = fingerprint_map(
        parse(["--scale=cpu", f"--output_dir={tmp_path / 'a'}", "--eval.n_episodes=60"])
    )
    changed = {name for name in a if a[name] != more_episodes.get(name)}
    assert changed and all(name.startswith("eval ") for name in changed)


def test_the_command_is_fingerprinted_without_paths_or_interpreter(tmp_path):
    command = [
        sys.executable,
        "-m",
        "x",
        f"--output_dir={tmp_path}/runs/a",
        "--policy.device=cuda",
        "--steps=3",
    ]
    expected = [Path(sys.executable).name, "-m", "x", "--output_dir=<out>/runs/a", "--steps=3"]
    assert canonical_command(command, tmp_path) == expected


def chain(out: Path) -> tuple[Unit, Unit, list[Result]]:
    train = Unit("train", [sys.executable, "-c", TRAIN, str(out / "train"), "w1"], out / "train")
    model = out / "train" / "model"
    command = [sys.executable, "-c", EVAL, f"--policy.path={model}", str(out / "test")]
    test = Unit("test", command, out / "test", needs=(train,))
    cell = {"task": "t", "arm": "a", "num_demos": 1, "seed": 0}
    results = [
        Result(train, "selection", cell, "selection", {}, checkpoint=model),
        Result(test, "test", cell, "test_nominal", {}),
    ]
    return train, test, results


class Recorded(Ledger):
    """A ledger whose records hold the test's score instead of lerobot-eval's outcome."""

    def describe(self, result: Result) -> dict:
        if result.kind == "test":
            return {"score": json.loads((result.unit.workdir / "score.json").read_text())}
        return {}


def record(ledger: Ledger, outcome) -> None:
    assert outcome.status == "ran", outcome.detail
    ledger.write(outcome.unit, outcome.seconds)


def run_with(ledger: Ledger, units: list[Unit]) -> list[str]:
    to_run, _ = ledger.plan(units)
    ran = []
    for outcome in run_units(to_run, on_finish=lambda o: record(ledger, o)):
        ran.append(outcome.unit.name)
    return ran


def test_a_fresh_machine_reruns_nothing_the_ledger_holds(tmp_path):
    root = tmp_path / "ledger"
    train, test, results = chain(tmp_path / "out1")
    first = Recorded(root, tmp_path / "releases", tmp_path / "out1", [train, test], results)
    assert run_with(first, [train, test]) == ["train", "test"]
    record = first.record(test)
    assert record["score"] == {"weights": "w1"} and record["environment"]["lerobot"]
    # a new machine: another, empty output dir and the same committed ledger
    train2, test2, results2 = chain(tmp_path / "out2")
    second = Recorded(root, tmp_path / "releases", tmp_path / "out2", [train2, test2], results2)
    assert run_with(second, [train2, test2]) == []
    assert second.record(test2) == record
    assert not (tmp_path / "out2").exists()


def test_a_record_holds_the_torch_threads_its_unit_ran_with(tmp_path, monkeypatch):
    """Core-seconds (the budgets' and the equal-compute table's cost) need the unit's threads, which
    `jobs` sets per unit, not the recording process's."""
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    train, test, results = chain(tmp_path / "out")
    ledger = Recorded(tmp_path / "ledger", tmp_path / "releases", tmp_path / "out", [train, test], results)
    to_run, _ = ledger.plan([train, test])
    run_units(to_run, jobs=2, on_finish=lambda o: record(ledger, o))
    assert ledger.record(test)["environment"]["threads"] == "2"  # 4 cores / 2 jobs


def test_a_kept_checkpoint_replaces_the_unit_that_trained_it(tmp_path):
    root = tmp_path / "ledger"
    train, test, results = chain(tmp_path / "out1")
    first = Recorded(root, tmp_path / "releases", tmp_path / "out1", [train, test], results)
    run_units([train], on_finish=lambda o: record(first, o))  # trained, never tested
    kept = first.kept_checkpoint(results[0])
    assert json.loads((kept / "config.json").read_text()) == {"weights": "w1"}
    shutil.rmtree(tmp_path / "out1")  # the machine is gone; the ledger stays
    to_run, covered = first.plan([train, test])
    assert [u.name for u in to_run] == ["test"] and [u.name for u in covered] == ["train"]
    assert f"--policy.path={kept}" in to_run[0].command and to_run[0].needs == ()
    assert run_with(first, [train, test]) == ["test"]
    assert first.record(test)["score"] == {"weights": "w1"}  # the kept weights were the ones tested
    # the fingerprint is the planned command's, not the rewired one's
    assert first.record(test)["fingerprint"] == fingerprints([train, test], tmp_path / "out1")[test.workdir]


def test_a_changed_configuration_never_reads_old_records(tmp_path):
    root = tmp_path / "ledger"
    train, test, results = chain(tmp_path / "out")
    first = Recorded(root, tmp_path / "releases", tmp_path / "out", [train, test], results)
    run_with(first, [train, test])
    shutil.rmtree(tmp_path / "out")
    changed = Unit("train", [*train.command[:-1], "w2"], train.workdir)
    test2 = Unit(test.name, test.command, test.workdir, needs=(changed,))
    cell = results[0].cell
    results2 = [Result(changed, "selection", cell, "selection", {}, checkpoint=train.workdir / "model"),
                Result(test2, "test", cell, "test_nominal", {})]  # fmt: skip
    second = Recorded(root, tmp_path / "releases", tmp_path / "out", [changed, test2], results2)
    assert second.record(test2) is None
    assert run_with(second, [changed, test2]) == ["train", "test"]
    assert second.record(test2)["score"] == {"weights": "w2"}
    assert first.record(test)["score"] == {"weights": "w1"}  # the old record is still there, apart


def test_every_result_of_the_grid_has_its_own_record(tmp_path):
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}"])
    units, runs = build_plan(cfg)
    results = results_of(cfg, units, runs)
    ledger = Ledger(cfg.ledger_dir, cfg.release_dir, cfg.output_dir, units, results)
    paths = [ledger.path(r) for r in results]
    assert len(set(paths)) == len(paths)
    kinds = {r.kind for r in results}
    assert kinds == {"train", "validation", "selection", "test"}
    priors = [r for r in results if "prior" in r.cell]
    assert {r.cell["prior"] for r in priors} == set(cfg.priors)
    assert all(ledger.kept_checkpoint(r) == cfg.release_dir / r.cell["prior"] for r in priors)


def test_the_budget_rule_takes_the_first_checkpoint_near_the_best_smoothed_success():
    steps = list(range(1000, 7000, 1000))
    # smoothed: 0.15, 0.33, 0.63, 0.8, 0.83, 0.75: best 0.83, first within 0.1 of it at step 4000
    assert budget_from_curve(steps, [0.1, 0.2, 0.7, 1.0, 0.7, 0.8]) == (4000, False)
    # a lucky early checkpoint alone does not set the budget: the smoothed curve discounts it
    assert budget_from_curve([*steps, 7000], [0.0, 0.9, 0.0, 0.6, 0.8, 0.7, 0.8]) == (5000, False)
    # never below the minimum
    assert budget_from_curve(steps, [0.9, 0.9, 0.9, 0.9, 0.9, 0.9]) == (MIN_STEPS, False)
    # still rising at the end: the whole run, flagged
    assert budget_from_curve(steps, [0.0, 0.1, 0.2, 0.3, 0.5, 0.7]) == (6000, True)


def test_a_run_was_too_short_only_if_it_was_still_climbing_past_the_rules_tolerance():
    steps = list(range(1000, 6000, 1000))
    # smoothed 0.05, 0.1, 0.2, 0.4, 0.6: only the last checkpoint is within 0.1 of the best
    assert needs_more_steps(steps, [0.0, 0.1, 0.2, 0.3, 0.9])
    # best at the end but level within the tolerance since step 3000: a plateau, not a climb
    assert not needs_more_steps(steps, [0.2, 0.8, 0.9, 0.9, 1.0])
    assert not needs_more_steps(steps, [0.9, 0.9, 0.5, 0.4, 0.3])


def test_the_budget_check_averages_a_cells_seeds_and_decides_once_all_are_in():
    def curve(seed: int, successes: list[float]) -> list[dict]:
        cell = {"task": "hop_grasp_drop", "arm": "act", "num_demos": 15, "seed": seed}
        return [{**cell, "step": 1000 * (i + 1), "success_rate": x} for i, x in enumerate(successes)]

    climbing, slower = [0.0, 0.0, 0.1, 0.2, 0.9], [0.0, 0.2, 0.2, 0.2, 0.7]
    planned = {("hop_grasp_drop", "act", 15): {0, 1}}
    # seed 0 alone climbs to its end; so does its mean with seed 1 (smoothed .05, .08, .15, .38, .5)
    [one] = budget_check(curve(0, climbing), planned)
    assert one["needs_more_steps"] and not one["complete"] and one["seeds"] == [0]
    [both] = budget_check(curve(0, climbing) + curve(1, slower), planned)
    assert both["complete"] and both["mean_success"] == pytest.approx([0.0, 0.1, 0.15, 0.2, 0.8])
    assert both["needs_more_steps"] and both["rule_step"] == 5000
    # averaged with a seed that plateaus early and high, the cell is level within the tolerance
    [level] = budget_check(curve(0, climbing) + curve(1, [0.9, 1.0, 1.0, 1.0, 1.0]), planned)
    assert not level["needs_more_steps"]


def test_an_arms_budget_covers_its_latest_plateau_over_its_tasks():
    """A baseline solved by step 1000 on grasp & lift but only from step 4000 on the anchor's task
    gets the anchor's budget, not the calibration's."""
    steps = list(range(1000, 7000, 1000))
    grasp_lift = (steps, [0.9, 1.0, 1.0, 0.9, 0.9, 1.0])
    anchor = (steps, [0.2, 0.4, 0.6, 0.9, 1.0, 0.9])  # smoothed 0.3, 0.4, 0.63, 0.83, 0.93, 0.95
    assert budget_over_curves([grasp_lift]) == (MIN_STEPS, False)
    assert budget_over_curves([grasp_lift, anchor]) == (6000, True)
    anchor_flat = (steps, [0.2, 0.4, 0.9, 0.9, 1.0, 0.8])  # smoothed 0.3, 0.5, 0.73, 0.93, 0.9, 0.9
    assert budget_over_curves([grasp_lift, anchor_flat]) == (4000, False)


def test_a_resumed_run_after_a_kill_counts_its_steps_and_seconds_once(tmp_path):
    """A killed lerobot-train leaves its progress line open; the resumed run's lines replace what the
    killed one logged past its last checkpoint."""
    log = tmp_path / "train.log"
    line = "INFO ot_train.py:887 step:{} smpl:6K loss:{} grdn:1 updt_s:0.5 step_s:{}\n"
    first = "".join(line.format(s, 0.5, 1.0) for s in (100, 200, 300))
    killed = first + "INFO ot_train.py:929 Checkpoint policy after step 200\n" + "Training:  70%| 350/500\r"
    resumed = f"$ {sys.executable} -m lerobot_hop.policies.hop.train --resume=true\n"
    resumed += "".join(line.format("1K", 0.25, 2.0) for _ in range(3))
    log.write_text(f"$ {sys.executable} -m train\n" + killed + resumed)
    assert loss_curve(log, 100) == [(100, 0.5), (200, 0.5), (300, 0.25), (400, 0.25), (500, 0.25)]
    assert training_seconds(log, 100) == 100 * (1.0 + 1.0 + 2.0 * 3)
