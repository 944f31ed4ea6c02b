"""Training-level tests on a tiny LeRobotDataset: overfitting, save/load, lerobot-train, BC finetuning."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hop_helpers import run_lerobot_train
from hop_tiny_dataset import write_tiny_dataset
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.envs import EnvConfig
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.processor import NormalizerProcessorStep
from safetensors.torch import load_file

from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy

OBS_KEYS = ("observation.state", "observation.pointcloud")


def windowed(root, config: HOPConfig, repo_id: str = "local/hop_tiny") -> LeRobotDataset:
    meta = LeRobotDataset(repo_id, root=root).meta
    return LeRobotDataset(meta.repo_id, root=root, delta_timestamps=resolve_delta_timestamps(config, meta))


def collate(dataset: LeRobotDataset, indices) -> dict:
    return torch.utils.data.default_collate([dataset[i] for i in indices])


def l1_eval(policy: HOPPolicy, batch: dict) -> float:
    was_training = policy.training
    policy.eval()
    with torch.no_grad():
        loss = policy(batch)[0].item()
    policy.train(was_training)
    return loss


def rollout(policy, preprocessor, postprocessor, dataset: LeRobotDataset, n_steps: int) -> torch.Tensor:
    """Feed raw single frames (no history) through pre -> select_action -> post, as lerobot-eval does."""
    policy.reset()
    actions = []
    for i in range(n_steps):
        frame = dataset.hf_dataset[i]
        observation = preprocessor({key: frame[key] for key in OBS_KEYS})
        actions.append(postprocessor(policy.select_action(observation)))
    return torch.cat(actions)


def fit(policy: HOPPolicy, batch: dict, steps: int) -> None:
    """AdamW on one fixed batch; lr 1e-3 instead of the 1e-4 preset keeps tests short (clip and decay
    as in the preset)."""
    config = policy.config
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3, weight_decay=config.optimizer_weight_decay)
    policy.train()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small matmuls: one thread is as fast and immune to a busy machine
    try:
        for _ in range(steps):
            loss, _ = policy(batch)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), config.optimizer_grad_clip_norm)
            optimizer.step()
    finally:
        torch.set_num_threads(threads)
    policy.eval()


@pytest.fixture(scope="module")
def overfit_run(tiny_dataset_root):
    """A policy trained in-process on 27 fixed windows (every 3rd of two episodes) for 60 steps."""
    torch.manual_seed(0)
    config = HOPConfig(device="cpu")
    dataset = windowed(tiny_dataset_root, config)
    policy = make_policy(config, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    batch = preprocessor(collate(dataset, range(0, 80, 3)))
    initial = l1_eval(policy, batch)
    fit(policy, batch, 60)
    return policy, preprocessor, postprocessor, dataset, batch, initial


def test_preprocessor_normalises_state_and_action_but_not_points(overfit_run):
    _, _, _, dataset, batch, _ = overfit_run
    raw = collate(dataset, range(0, 80, 3))
    for key in ("observation.state", "action"):
        assert batch[key].min() >= -1 - 1e-5 and batch[key].max() <= 1 + 1e-5
        assert batch[key].min() < -0.9 and batch[key].max() > 0.9, key
    torch.testing.assert_close(batch["observation.pointcloud"], raw["observation.pointcloud"])


def test_overfits_small_dataset(overfit_run):
    policy, _, _, _, batch, initial = overfit_run
    final = l1_eval(policy, batch)
    assert final * 10 <= initial, f"L1 {initial:.4f} -> {final:.4f}"


def test_bf16_training_reaches_the_fp32_loss(tiny_dataset_root):
    """bf16 autocast (train_precision="auto" on a CPU with bf16 units) ends where fp32 does, within the
    spread of two fp32 seeds. A narrow model and one bf16 run: bf16 is emulated (~6x slower) on CPUs
    without those units, and the claim is the same at any width."""
    size = {"dim_model": 64, "n_layers": 2, "n_heads": 2}
    config = HOPConfig(device="cpu", **size)
    dataset = windowed(tiny_dataset_root, config)
    make_policy(config, ds_meta=dataset.meta)  # fills the features from the dataset
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    batch = preprocessor(collate(dataset, range(0, 240, 15)))
    final: dict[str, list[float]] = {"fp32": [], "bf16": []}
    for precision, seed in (("fp32", 0), ("fp32", 1), ("bf16", 0)):
        torch.manual_seed(seed)
        policy = make_policy(HOPConfig(device="cpu", train_precision=precision, **size), ds_meta=dataset.meta)
        initial = l1_eval(policy, batch)
        fit(policy, batch, 80)
        final[precision].append(l1_eval(policy, batch))
        assert final[precision][-1] * 5 <= initial, (precision, initial, final)
    fp32, bf16 = sum(final["fp32"]) / 2, final["bf16"][0]
    seed_noise = abs(final["fp32"][0] - final["fp32"][1])
    assert abs(bf16 - fp32) <= seed_noise + 0.15 * fp32, final


def test_save_load_gives_identical_actions(overfit_run, tmp_path):
    policy, preprocessor, postprocessor, dataset, _, _ = overfit_run
    policy.save_pretrained(tmp_path)
    preprocessor.save_pretrained(tmp_path)
    postprocessor.save_pretrained(tmp_path)
    loaded = HOPPolicy.from_pretrained(tmp_path)
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    expected = rollout(policy, preprocessor, postprocessor, dataset, 20)
    actual = rollout(loaded, pre2, post2, dataset, 20)
    assert actual.shape == (20, 23)
    torch.testing.assert_close(actual, expected, rtol=0, atol=0)


def test_lerobot_train_checkpoint_loads_and_learned(trained_checkpoint, tiny_dataset_root):
    assert (trained_checkpoint / "model.safetensors").is_file()
    policy = HOPPolicy.from_pretrained(trained_checkpoint)
    assert policy.config.type == "hop"
    preprocessor, postprocessor = make_pre_post_processors(
        policy.config, pretrained_path=str(trained_checkpoint)
    )
    dataset = windowed(tiny_dataset_root, policy.config)
    actions = rollout(policy, preprocessor, postprocessor, dataset, 20)
    assert actions.shape == (20, 23) and torch.isfinite(actions).all()

    batch = preprocessor(collate(dataset, range(0, len(dataset), 8)))
    torch.manual_seed(0)
    fresh = HOPPolicy(policy.config)
    assert l1_eval(policy, batch) < 0.9 * l1_eval(fresh, batch)


def test_bc_finetune_from_checkpoint_on_dataset_with_other_stats(trained_checkpoint, tmp_path):
    task_root = tmp_path / "task"
    task = write_tiny_dataset(
        task_root, repo_id="local/hop_task", n_episodes=3, seed=1, scale=1.5, offset=0.3
    )
    run_lerobot_train(
        [
            f"--policy.path={trained_checkpoint}",
            "--dataset.repo_id=local/hop_task",
            f"--dataset.root={task_root}",
            "--batch_size=8",
            "--steps=5",
            "--save_freq=5",
        ],
        tmp_path / "finetune",
    )
    finetuned_dir = tmp_path / "finetune" / "checkpoints" / "last" / "pretrained_model"
    finetuned = HOPPolicy.from_pretrained(finetuned_dir)
    preprocessor, postprocessor = make_pre_post_processors(
        finetuned.config, pretrained_path=str(finetuned_dir)
    )

    # Normalisation follows the task dataset, not the pretraining one.
    normalizer = next(s for s in preprocessor.steps if isinstance(s, NormalizerProcessorStep))
    task_stats = task.meta.stats
    pretrain_min = load_file(
        trained_checkpoint / "policy_preprocessor_step_3_normalizer_processor.safetensors"
    )
    for key in ("observation.state", "action"):
        torch.testing.assert_close(
            normalizer._tensor_stats[key]["min"], torch.as_tensor(task_stats[key]["min"]).float()
        )
        assert not torch.allclose(normalizer._tensor_stats[key]["min"], pretrain_min[f"{key}.min"], atol=0.1)

    # The weights started from the checkpoint: 5 AdamW steps at 1e-4 move them far less than the gap
    # to a fresh init under lerobot-train's default seed (where a run that ignored the path would start).
    pretrained = load_file(trained_checkpoint / "model.safetensors")
    torch.manual_seed(1000)
    reinit = HOPPolicy(finetuned.config).state_dict()
    for name, value in finetuned.state_dict().items():
        assert (value - pretrained[name]).abs().max() < 0.01, name
    assert max((reinit[n] - pretrained[n]).abs().max() for n in pretrained) > 0.05

    actions = rollout(
        finetuned, preprocessor, postprocessor, windowed(task_root, finetuned.config, "local/hop_task"), 5
    )
    assert torch.isfinite(actions).all()


@pytest.mark.skipif("hop_grasp_lift" not in EnvConfig.get_known_choices(), reason="hop envs not installed")
def test_lerobot_eval_runs_the_checkpoint_closed_loop(trained_checkpoint, tmp_path):
    """lerobot-eval drives select_action step by step in the MuJoCo grasp-lift task, two envs batched
    (short episodes)."""
    command = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        f"--policy.path={trained_checkpoint}",
        "--policy.device=cpu",
        "--env.type=hop_grasp_lift",
        "--env.episode_length=20",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        f"--output_dir={tmp_path}",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, timeout=240, env=env)
    assert result.returncode == 0, result.stderr[-5000:]
    overall = json.loads((tmp_path / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2 and math.isfinite(overall["avg_sum_reward"])


def test_joint_limit_scaling_survives_finetuning_with_other_stats(tiny_dataset_root, tmp_path):
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import batch_to_transition, transition_to_batch

    from lerobot_hop.robot import joint_limits

    config = HOPConfig(device="cpu", normalize_by="joint_limits")
    dataset = windowed(tiny_dataset_root, config)
    policy = make_policy(config, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    raw = collate(dataset, [0, 17, 50])
    limits = torch.as_tensor(joint_limits(), dtype=torch.float32)
    mid, half = limits.mean(dim=1), (limits[:, 1] - limits[:, 0]) / 2
    expected_state = (raw["observation.state"] - mid) / half

    batch = preprocessor(raw)
    torch.testing.assert_close(batch["observation.state"], expected_state)
    torch.testing.assert_close(postprocessor(batch["action"][:, -1]), raw["action"][:, -1])

    # What lerobot-train --policy.path does on a task dataset: override the normaliser's stats.
    preprocessor.save_pretrained(tmp_path)
    other_stats = {
        key: {name: torch.as_tensor(value) * 3 + 1 for name, value in stats.items()}
        for key, stats in dataset.meta.stats.items()
    }
    reloaded = PolicyProcessorPipeline.from_pretrained(
        tmp_path,
        config_filename="policy_preprocessor.json",
        overrides={
            "normalizer_processor": {
                "stats": other_stats,
                "features": {**policy.config.input_features, **policy.config.output_features},
                "norm_map": policy.config.normalization_mapping,
            }
        },
        to_transition=batch_to_transition,
        to_output=transition_to_batch,
    )
    torch.testing.assert_close(reloaded(raw)["observation.state"], expected_state)
