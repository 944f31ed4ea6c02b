"""The comparison driver: thresholds, the per-arm summary, the run plan, robustness evaluation."""

import shlex

import draccus
import pytest
from draccus.utils import DecodingError, ParsingError

from lerobot_hop.rl.compare import (
    RL_CONFIG,
    main,
    markdown_tables,
    parse,
    plot,
    steps_to_threshold,
    summarise,
)
from lerobot_hop.rl.evaluate import EvaluateConfig, split_overrides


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
            "--policy_path=P",
            f"--output_dir={tmp_path}",
            "--seeds=[0,1]",
            "--dry_run=true",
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
            "--policy_path=P",
            f"--output_dir={tmp_path}",
            "--seeds=[0]",
            "--dry_run=true",
            "--",
            "--env.type=hop_open_cabinet",
        ]
    )
    evaluations = [line for line in capsys.readouterr().out.splitlines() if "rl.evaluate" in line]
    assert len(evaluations) == 3 and all(line.endswith("--") for line in evaluations)


def test_dapg_arm_needs_and_gets_its_demonstrations(tmp_path, capsys):
    with pytest.raises(ParsingError) as error:
        main(["--policy_path=P", "--arms=[dapg]", "--dry_run=true"])
    assert "dapg_root" in str(error.value.__cause__)
    main(
        [
            "--policy_path=P",
            f"--output_dir={tmp_path}",
            "--arms=[dapg]",
            "--dapg_root=D",
            "--seeds=[0]",
            "--dry_run=true",
        ]
    )
    command, *evaluations = capsys.readouterr().out.splitlines()
    assert len(evaluations) == 3
    assert "--init=scratch" in command and "--dapg.dataset_root=D" in command


def test_config_path_and_the_flags_after_the_separator_are_the_runs(tmp_path, capsys):
    cfg = parse(["--policy_path=P", "--arms=[scratch_ema]", "--", "--total_env_steps=9"])
    assert cfg.rl_config == RL_CONFIG and cfg.train_overrides == ["--total_env_steps=9"]
    paper = "lerobot_hop/rl/configs/paper.yaml"
    for given in (["--config_path", paper], [f"--config_path={paper}"]):
        main([*given, "--policy_path=P", f"--output_dir={tmp_path}", "--seeds=[3]", "--dry_run=true"])
        commands = capsys.readouterr().out.splitlines()
        assert sum(f"--config_path={paper}" in c for c in commands) == 3  # the three arms' runs
        (evaluation,) = [
            c
            for c in commands
            if "rl.evaluate" in c and "scratch_ema" in c and c.endswith("-- --env.disturbance=true")
        ]
        run_dir = tmp_path / "scratch_ema" / "seed3"
        assert f"--run_dir={run_dir} --output_dir={run_dir / 'robustness' / 'disturbance'}" in evaluation
    # the evaluation's command line is one the evaluation command parses
    (run_dir / "checkpoints" / "last").mkdir(parents=True)
    own, overrides = split_overrides(shlex.split(evaluation)[3:])
    cfg = draccus.parse(EvaluateConfig, args=own)
    assert (cfg.run_dir, cfg.episodes, overrides) == (run_dir, 8, ["--env.disturbance=true"])


def test_unknown_arms_and_bad_counts_name_the_field_the_value_and_the_choices():
    with pytest.raises(
        DecodingError, match=r"(?s)arms.*'ppo' is not one of \['hop', 'scratch', 'scratch_ema', 'dapg'\]"
    ):
        parse(["--policy_path=P", "--arms=[hop,ppo]"])
    with pytest.raises(ParsingError) as error:
        parse(["--policy_path=P", "--jobs=0"])
    assert "jobs must be >= 1, got 0" in str(error.value.__cause__)


def test_evaluation_needs_a_run_with_a_last_checkpoint(tmp_path):
    from lerobot_hop.rl.evaluate import main as evaluate_main

    with pytest.raises(ParsingError) as error:
        evaluate_main([f"--run_dir={tmp_path}", f"--output_dir={tmp_path / 'out'}", "--", "--seed=1"])
    assert f"run_dir={tmp_path}: no checkpoints/last" in str(error.value.__cause__)
