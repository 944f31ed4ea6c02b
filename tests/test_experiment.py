"""The experiment command: cached units, the plan's fairness rules, and the `ci` scale end to end."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.config import DEPTH_ARMS, ExperimentConfig, TaskRuns
from lerobot_hop.experiment.plan import build_plan
from lerobot_hop.experiment.report import loss_curve
from lerobot_hop.experiment.units import Unit, claim, run_unit, run_units, start_unit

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
        for name in ("dataset.root", "steps", "batch_size"):
            assert len({flag(r.train.command, name) for r in cell_runs}) == 1, name
        eval_seeds = {flag(u.command, "seed") for r in cell_runs for u in r.evals.values()}
        assert eval_seeds == {str(cfg.eval.seed)}


def test_demo_seeds_never_overlap_evaluation_seeds(tmp_path):
    cfg = parse(["--scale=cpu", f"--output_dir={tmp_path}"])
    units, _ = build_plan(cfg)
    evaluated = set(range(cfg.eval.seed, cfg.eval.seed + cfg.eval.n_episodes))
    for unit in units:
        if unit.name.startswith("demos"):
            start, demos = int(flag(unit.command, "seed")), int(flag(unit.command, "num-demos"))
            recorded = range(start, start + 3 * demos)  # record's default attempt budget
            assert not set(recorded) & evaluated, unit.name


def test_adding_a_seed_only_adds_units(tmp_path):
    base = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    more = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    more.tasks[0].seeds = [*more.tasks[0].seeds, 7]
    before = {u.workdir: u.command for u in build_plan(base)[0]}
    after = {u.workdir: u.command for u in build_plan(more)[0]}
    assert all(after[w] == c for w, c in before.items())
    assert len(after) > len(before)


def test_report_only_runs_nothing_and_reports_what_finished(tmp_path):
    from lerobot_hop.experiment.__main__ import main

    assert main(["--scale=ci", f"--output_dir={tmp_path}", "--report_only=true"]) == 0
    units, _ = build_plan(parse(["--scale=ci", f"--output_dir={tmp_path}"]))
    assert not any(u.workdir.exists() or u.log.exists() for u in units)
    assert json.loads((tmp_path / "results.json").read_text())["runs"] == []


def test_unknown_arm_or_condition_is_refused():
    with pytest.raises(ValueError, match="unknown arms"):
        ExperimentConfig(tasks=[TaskRuns(arms=["hop_scratch", "resnet"])])
    with pytest.raises(ValueError, match="do not apply"):
        ExperimentConfig(tasks=[TaskRuns(task="hop_open_cabinet", conditions=["held_out"])])


def test_loss_curve_reads_lerobot_train_logs(tmp_path):
    log = tmp_path / "train.log"
    log.write_text(
        "INFO ot_train.py:641 step:500 smpl:32K ep:146 epch:2.92 loss:0.035 grdn:1.1 lr:2.9e-04\n"
        "Training: 50%|#####| 999/2000\rINFO ot_train.py:641 step:1K smpl:64K loss:0.021 grdn:0.9\n"
    )
    assert loss_curve(log, log_freq=500) == [(500, 0.035), (1000, 0.021)]


def test_depth_arms_train_and_evaluate_on_depth_units_of_their_own(tmp_path):
    cfg = parse(["--scale=cpu_full", f"--output_dir={tmp_path}"])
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
        assert ("--obs-type=pointcloud_pixels" in demos.command) == depth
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


def test_adding_the_depth_setting_only_adds_units(tmp_path):
    full = parse(["--scale=cpu_full", f"--output_dir={tmp_path}"])
    without = parse(["--scale=cpu_full", f"--output_dir={tmp_path}"])
    without.tasks = [t for t in without.tasks if not set(t.arms) & set(DEPTH_ARMS)]
    assert len(without.tasks) < len(full.tasks)
    before = {u.workdir: (u.name, u.command) for u in build_plan(without)[0]}
    after = {u.workdir: (u.name, u.command) for u in build_plan(full)[0]}
    assert all(after[w] == c for w, c in before.items())


def test_cpu_full_shares_every_unit_of_cpu():
    """The 4-hour `cpu` grid is part of `cpu_full`: the same folders with the same commands."""
    core, full = (build_plan(parse([f"--scale={scale}"]))[0] for scale in ("cpu", "cpu_full"))
    after = {u.workdir: (u.name, u.command) for u in full}
    assert len(full) > len(core)
    assert all(after.get(u.workdir) == (u.name, u.command) for u in core)


@pytest.mark.slow
def test_ci_depth_scale_end_to_end(tmp_path):
    """The depth setting through the real commands at toy size: depth corpus, depth prior, depth
    demos, the three depth arms and lerobot-eval on the env's depth image."""
    command = [sys.executable, "-m", "lerobot_hop.experiment", "--scale=ci_depth", f"--output_dir={tmp_path}"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert {(r["arm"], r["observation"]) for r in results["runs"]} == {(a, "depth") for a in DEPTH_ARMS}
    for entry in results["runs"]:
        assert 0.0 <= entry["success_rate"] <= 1.0 and entry["final_train_loss"] is not None
        config = json.loads((Path(entry["checkpoint"]) / "config.json").read_text())
        if entry["arm"] == "diffusion_depth":
            assert set(config["input_features"]) == {"observation.state", "observation.image"}
        else:  # HOP's depth CNN, though the demos also hold the point cloud
            assert config["object_observation"] == "depth"
    assert "| hop_grasp_lift | diffusion_depth | depth |" in (tmp_path / "results.md").read_text()


@pytest.mark.slow
def test_ci_scale_end_to_end_then_cached(tmp_path):
    """The real chain at toy size; a second invocation finds every unit done and reruns nothing."""
    published = tmp_path / "published"
    command = [
        sys.executable, "-m", "lerobot_hop.experiment", "--scale=ci", f"--output_dir={tmp_path}",
        f"--publish_dir={published}",
    ]  # fmt: skip
    first = subprocess.run(command, capture_output=True, text=True, timeout=1200)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    cfg = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    expected = {(arm, c) for runs in cfg.tasks for arm in runs.arms for c in runs.conditions}
    assert {(r["arm"], r["condition"]) for r in results["runs"]} == expected
    for entry in results["runs"]:
        assert 0.0 <= entry["success_rate"] <= 1.0
        assert entry["n_episodes"] == cfg.eval.n_episodes
        assert entry["final_train_loss"] is not None
    for name in ("success_vs_demos.png", "conditions.png", "loss_curves.png", "results.md"):
        assert (tmp_path / name).stat().st_size > 0
        assert (published / name).read_bytes() == (tmp_path / name).read_bytes()
    units, _ = build_plan(cfg)
    stamps = {u.done: u.done.stat().st_mtime_ns for u in units}
    second = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stdout[-3000:]
    assert {u.done: u.done.stat().st_mtime_ns for u in units} == stamps
