"""The released prior (results/priors/hop): what every grid run on any machine finetunes. It must be
small, match the ledger's fingerprint of the prior the grid would train, and finetune with plain
`lerobot-train --policy.path=` from a fresh clone."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.config import PRIOR_OF_ARM
from lerobot_hop.experiment.plan import BIN, ENV, build_plan, demos_unit, ledger_of

ROOT = Path(__file__).resolve().parents[1]
RELEASE = ROOT / "results" / "priors" / "hop"


@pytest.mark.parametrize("release", sorted(RELEASE.parent.iterdir()), ids=lambda p: p.name)
def test_each_release_is_small_and_documented(release):
    """Every released prior: weights without optimizer state, a few MB, and a card that says how to
    finetune it, which ledger record it is and which encoder its object observation goes through."""
    files = [p for p in release.rglob("*") if p.is_file()]
    assert {"config.json", "model.safetensors", "README.md", "ledger.json"} <= {p.name for p in files}
    assert sum(p.stat().st_size for p in files) < 5e6
    assert not (release / "training_state").exists()
    card = (release / "README.md").read_text()
    assert f"lerobot-train --policy.path=results/priors/{release.name}" in card
    assert json.loads((release / "ledger.json").read_text())["fingerprint"] in card
    config = json.loads((release / "config.json").read_text())
    if config.get("object_observation") == "depth":
        assert f"depth CNN {config['depth_channels']}" in card and "PointNet" not in card
    else:
        assert f"PointNet {config['pointnet_hidden_dims']}" in card


def test_the_releases_arm_worked_where_the_tasks_start():
    """Its corpus's arm joints centre within 1 rad of the tasks' ready keyframe and spread less than
    2 rad (the first corpus's wrist worked around -0.9 rad, the tasks' around π, and its arm spread
    over ±2π), and its card shows where the arm worked."""
    from safetensors.numpy import load_file

    from lerobot_hop.robot import ARM_JOINTS, ready_qpos

    assert "## Where its arm worked" in (RELEASE / "README.md").read_text()
    (stats,) = RELEASE.glob("policy_preprocessor_step_*_normalizer_processor.safetensors")
    stats = load_file(stats)
    arm = slice(0, len(ARM_JOINTS))
    mean, std = stats["observation.state.mean"][arm], stats["observation.state.std"][arm]
    assert (np.abs(mean - ready_qpos()[arm]) < 1.0).all(), mean
    assert (std < 2.0).all(), std


@pytest.mark.parametrize("scale", ["calibration", "cpu"])
def test_a_fresh_clone_finetunes_the_releases_instead_of_pretraining(scale, tmp_path, monkeypatch):
    """With an empty output dir, the plan trains no prior and builds no corpus: every pretrained arm
    reads its prior's release."""
    monkeypatch.chdir(ROOT)
    cfg = parse([f"--scale={scale}", f"--output_dir={tmp_path}"])
    for task_runs in cfg.tasks:  # a seed no session ran: its BC runs are planned, whatever the ledger holds
        task_runs.seeds = [99]
    units, runs = build_plan(cfg)
    ledger = ledger_of(cfg, units, runs)
    priors = [u for u in units if u.name.startswith("pretrain ")]
    assert cfg.release_dir == Path("results/priors") and len(priors) == len(cfg.priors)
    unreleased = [u.name for u in priors if not ledger.has(u)]
    assert not unreleased, f"the grid would train these priors again: {unreleased}"
    to_run, _ = ledger.plan(units)
    assert not [u.name for u in to_run if u.name.startswith(("pretrain ", "corpus"))]
    finetunes = {
        u.name: f"--policy.path=results/priors/{PRIOR_OF_ARM[u.name.split()[2]]}" in u.command
        for u in to_run
        if u.name.startswith("bc ") and u.name.split()[2] in PRIOR_OF_ARM
    }
    assert finetunes and all(finetunes.values()), finetunes


def test_lerobot_train_finetunes_the_release(tmp_path):
    cfg = parse(["--scale=ci", f"--output_dir={tmp_path}"])
    demos = demos_unit(cfg, "hop_grasp_lift", 2, 0)
    env = {**os.environ, **ENV, "HF_HOME": str(tmp_path / "hf"), "OMP_NUM_THREADS": "1"}
    subprocess.run(demos.command, env=env, check=True, capture_output=True, timeout=600)
    out = tmp_path / "finetune"
    command = [
        str(BIN / "lerobot-train"), f"--policy.path={RELEASE.relative_to(ROOT)}",
        "--dataset.repo_id=local/hop_grasp_lift_n2_s0", f"--dataset.root={demos.workdir}",
        "--policy.device=cpu", "--policy.push_to_hub=false", "--steps=2", "--batch_size=4", "--save_freq=2",
        "--num_workers=0", f"--output_dir={out}",
    ]  # fmt: skip
    done = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    tuned = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    released = json.loads((RELEASE / "config.json").read_text())
    assert (tuned["type"], tuned["dim_model"], tuned["n_layers"]) == (
        "hop",
        released["dim_model"],
        released["n_layers"],
    )
