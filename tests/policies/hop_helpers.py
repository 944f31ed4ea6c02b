"""Helpers shared by the hop policy tests: configs, random batches, lerobot-train in a subprocess."""

import os
import subprocess
import sys
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_hop.policies.hop.configuration_hop import HOPConfig

LEROBOT_TRAIN = str(Path(sys.executable).with_name("lerobot-train"))


def hop_config(**overrides) -> HOPConfig:
    """A HOPConfig with the project's feature shapes filled in, as make_policy would."""
    config = HOPConfig(device="cpu", **overrides)
    config.input_features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (23,)),
        "observation.pointcloud": PolicyFeature(FeatureType.STATE, (100, 3)),
    }
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (23,))}
    return config


def random_batch(batch_size: int = 2, steps: int = 16, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "observation.state": torch.rand(batch_size, steps, 23, generator=g) * 2 - 1,
        "observation.pointcloud": torch.randn(batch_size, steps, 100, 3, generator=g) * 0.05 + 0.5,
        "action": torch.rand(batch_size, steps, 23, generator=g) * 2 - 1,
    }


def run_lerobot_train(
    args: list[str], output_dir: Path, timeout: int = 240, hop_train: bool = False, launcher: tuple = ()
) -> subprocess.CompletedProcess:
    """Run lerobot-train, or `python -m lerobot_hop.policies.hop.train` with `hop_train`, in a subprocess
    (it inherits the test env: HF_HOME, offline), under `launcher` (e.g. torchrun's flags) when given."""
    command = [
        *launcher,
        *([sys.executable, "-m", "lerobot_hop.policies.hop.train"] if hop_train else [LEROBOT_TRAIN]),
        *args,
        f"--output_dir={output_dir}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--num_workers=0",
        "--env_eval_freq=0",
        "--log_freq=10",
    ]
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=timeout, env={**os.environ, "OMP_NUM_THREADS": "1"}
    )
    assert result.returncode == 0, f"lerobot-train failed:\n{result.stdout[-3000:]}\n{result.stderr[-5000:]}"
    return result
