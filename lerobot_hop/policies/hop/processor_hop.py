"""Pre/post-processing pipelines of the HOP policy (LeRobot's standard steps, HOP's key selection)."""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines
from lerobot.utils.constants import OBS_STATE

from .configuration_hop import HOPConfig


def make_hop_pre_post_processors(
    config: HOPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> batch -> device -> normalise; unnormalise -> cpu.

    Only the proprio state (and a depth image) is normalised: the point cloud is typed STATE by
    LeRobot but HOP feeds raw xyz. The key set is saved with the pipeline, so it survives
    `lerobot-train --policy.path=...`, which replaces the stats with the new dataset's.
    """
    steps = make_default_policy_processor_steps(config, dataset_stats)
    normalized_keys = {OBS_STATE}
    if not config.uses_pointcloud:
        normalized_keys.add(config.object_feature_key)
    steps.normalize.normalize_observation_keys = normalized_keys
    return make_policy_processor_pipelines(
        input_steps=[steps.rename_observations, steps.add_batch_dim, steps.to_device, steps.normalize],
        output_steps=[steps.unnormalize, steps.to_cpu],
    )
