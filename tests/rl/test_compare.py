"""The comparison driver: thresholds, the per-arm summary, the run plan, robustness evaluation."""

import pytest

from lerobot_hop.rl.compare import main, markdown_tables, plot, steps_to_threshold, summarise


def test_steps_to_threshold_is_the_first_evaluation_reaching_it():
    steps, success = [10, 20, 30], [0.0, 0.3, 0.1]
    assert steps_to_threshold(steps, success, 0.2) == 20
    assert steps_to_threshold(steps, success, 0.3) == 20
    assert steps_to_threshold(steps, success, 0.5) is None


def _run(success: list[float], steps_to: int | None, robust: float) -> dict:
    curve = {"env_steps": [10, 20, 30], "success": success, "return": [-3.0, -2.0, -1.0]}
    robustness = {
        name: {"eval_success": robust, "eval_return": -robust}
        for name in ("nominal", "disturbance", "held_out")
    }
    return {
        "curve": curve,
        "steps_to": {"success ≥ 0.5": steps_to, "return ≥ 9": None},
        "robustness": robustness,
    }


def test_summary_averages_seeds_and_relates_steps_to_hops(tmp_path):
    runs = {
        "hop": {"seed0": _run([0.0, 0.5, 1.0], 20, 0.5), "seed1": _run([0.5, 0.5, 0.5], 10, 0.25)},
        "scratch": {"seed0": _run([0.0, 0.0, 0.5], 30, 0.0), "seed1": _run([0.0, 0.0, 0.0], None, 0.0)},
    }
    hop, scratch = summarise(runs)
    assert hop["final_success"] == (0.75, 0.25) and hop["initial_success"] == (0.25, 0.25)
    assert hop["steps_to"]["success ≥ 0.5"] == {"mean": 15, "reached": 2, "ratio_to_hop": 1.0}
    assert scratch["steps_to"]["success ≥ 0.5"] == {"mean": 30, "reached": 1, "ratio_to_hop": 2.0}
    assert scratch["steps_to"]["return ≥ 9"] == {"mean": None, "reached": 0, "ratio_to_hop": None}
    assert hop["robustness"]["disturbance"] == {"success": 0.375, "return": -0.375}
    tables = markdown_tables([hop, scratch])
    assert "| hop | 2 | 0.25 ± 0.25 | 0.75 ± 0.25 |" in tables
    assert "| scratch | 30 (1/2, 2× HOP's) | not reached (0/2) |" in tables
    assert "| hop | 0.38 / -0 | 0.38 / -0 | 0.38 / -0 |" in tables
    plot(runs, tmp_path / "rl.png")
    assert (tmp_path / "rl.png").stat().st_size > 0


def test_plan_trains_each_arm_and_seed_resumes_and_skips(tmp_path, capsys):
    (tmp_path / "scratch" / "seed1" / "checkpoints" / "last").mkdir(parents=True)
    (tmp_path / "scratch_ema" / "seed0").mkdir(parents=True)
    (tmp_path / "scratch_ema" / "seed0" / "unit_done.json").write_text("{}")
    main(
        [
            "--policy-path=P",
            f"--out={tmp_path}",
            "--seeds",
            "0",
            "1",
            "--dry-run",
            "--",
            "--total_env_steps=9",
        ]
    )
    lines = capsys.readouterr().out.splitlines()
    commands = [line for line in lines if " -m lerobot_hop.rl " in line]
    assert len(commands) == 5  # 3 arms x 2 seeds, one already done
    assert all("--total_env_steps=9" in c for c in commands)  # the extra flags reach every run
    assert sum("--init=prior" in c for c in commands) == 2
    assert all("--policy_path=P" in c for c in commands)  # scratch arms: the prior's config and scaling
    resumed = [c for c in commands if "--resume=true" in c]
    assert len(resumed) == 1 and "scratch/seed1" in resumed[0]
    assert sum("--action_space=ema" in c for c in commands) == 1
    # then every run's last checkpoint in each condition, the finished run's too (it has none yet)
    evaluations = [line for line in lines if " -m lerobot_hop.rl.evaluate " in line]
    assert len(evaluations) == 3 * 6 and len(lines) == 5 + 18
    assert sum(line.endswith("-- --env.disturbance=true") for line in evaluations) == 6
    assert sum(line.endswith("-- --env.object_set=heldout") for line in evaluations) == 6


def test_the_cabinet_is_evaluated_nominally_only(tmp_path, capsys):
    main(
        [
            "--policy-path=P",
            f"--out={tmp_path}",
            "--seeds",
            "0",
            "--dry-run",
            "--",
            "--env.type=hop_open_cabinet",
        ]
    )
    evaluations = [line for line in capsys.readouterr().out.splitlines() if "rl.evaluate" in line]
    assert len(evaluations) == 3 and all(line.endswith("--") for line in evaluations)


def test_dapg_arm_needs_and_gets_its_demonstrations(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--policy-path=P", "--arms", "dapg", "--dry-run"])
    main(
        [
            "--policy-path=P",
            f"--out={tmp_path}",
            "--arms",
            "dapg",
            "--dapg-root=D",
            "--seeds",
            "0",
            "--dry-run",
        ]
    )
    command, *evaluations = capsys.readouterr().out.splitlines()
    assert len(evaluations) == 3
    assert "--init=scratch" in command and "--dapg.dataset_root=D" in command
