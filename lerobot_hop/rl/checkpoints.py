"""A PPO run's files and its actor: where a run keeps its checkpoints, and how the actor and its
processors are built (from a prior, a run's checkpoint, or HOP's network from scratch).
"""

from __future__ import annotations

from typing import Any

from lerobot.configs import PreTrainedConfig
from lerobot.envs.utils import env_to_policy_features
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_hop.features import POINTCLOUD
from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy
from lerobot_hop.policies.hop.processor_hop import make_hop_pre_post_processors
from lerobot_hop.rl.config import RLConfig

LAST = "last"
RL_STATE = "rl_state.pt"
RL_CONFIG = "rl_config.json"  # the run's full config, for evaluating its checkpoints later


def scratch_config(cfg: RLConfig, **overrides) -> HOPConfig:
    """HOP's network with joint-limit scaling (needs no dataset statistics), on the env's features."""
    config = HOPConfig(**{"normalize_by": "joint_limits", "device": cfg.device, **overrides})
    features = env_to_policy_features(cfg.env)
    config.input_features = {k: features[k] for k in (OBS_STATE, POINTCLOUD)}
    config.output_features = {ACTION: features[ACTION]}
    return config


def load_policy(cfg: RLConfig, path: str | None) -> tuple[HOPPolicy, Any, Any]:
    """The actor and its processors: a checkpoint's weights (init=prior, or resuming), its config and
    normalisation on fresh weights (init=scratch with a path), or HOP's joint-limit scaling (scratch)."""
    if path is None:
        config = scratch_config(cfg)
        preprocessor, postprocessor = make_hop_pre_post_processors(config)
        return HOPPolicy(config), preprocessor, postprocessor
    config = PreTrainedConfig.from_pretrained(path)
    config.device = cfg.device
    policy = HOPPolicy.from_pretrained(path, config=config) if cfg.init == "prior" or cfg.resume else None
    preprocessor, postprocessor = make_pre_post_processors(
        config, pretrained_path=path, preprocessor_overrides={"device_processor": {"device": cfg.device}}
    )
    return policy or HOPPolicy(config), preprocessor, postprocessor
