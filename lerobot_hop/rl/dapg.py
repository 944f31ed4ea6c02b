"""DAPG's demonstrations (Rajeswaran et al., 2018): the policy's 16-step training windows of a
LeRobotDataset, gathered in memory for the behaviour-cloning term of the PPO loss.
"""

from __future__ import annotations

from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps

from lerobot_hop.policies.hop.fast_reader import WindowedDataset
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy
from lerobot_hop.rl.config import RLConfig


def demo_windows(cfg: RLConfig, policy: HOPPolicy) -> WindowedDataset:
    """The DAPG demonstrations as the policy's 16-step training windows, gathered in memory."""
    meta = LeRobotDatasetMetadata(cfg.dapg.repo_id, root=cfg.dapg.dataset_root)
    delta_timestamps = resolve_delta_timestamps(policy.config, meta)
    return WindowedDataset(
        LeRobotDataset(cfg.dapg.repo_id, root=cfg.dapg.dataset_root, delta_timestamps=delta_timestamps)
    )
