"""Pre/post-processing pipelines of the HOP policy (LeRobot's standard steps, HOP's key selection)."""

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, ProcessorStep, ProcessorStepRegistry
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines
from lerobot.utils.constants import OBS_STATE

from .configuration_hop import HOPConfig


@ProcessorStepRegistry.register("hop_joint_limits_processor")
@dataclass
class JointLimitsProcessorStep(ProcessorStep):
    """Scales state and action from [low, high] (radians) to [-1, 1], or actions back (`inverse`).

    The limits live in the step's saved config, so a checkpoint keeps its scaling when
    lerobot-train finetunes it on a dataset with other statistics.
    """

    low: list[float]
    high: list[float]
    inverse: bool = False

    def _affine(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        low = torch.as_tensor(self.low, dtype=like.dtype, device=like.device)
        high = torch.as_tensor(self.high, dtype=like.dtype, device=like.device)
        return (high + low) / 2, (high - low) / 2

    def _scale(self, value: torch.Tensor) -> torch.Tensor:
        mid, half = self._affine(value)
        return mid + value * half if self.inverse else (value - mid) / half

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        new = transition.copy()
        observation = new.get(TransitionKey.OBSERVATION)
        if not self.inverse and observation and OBS_STATE in observation:
            new[TransitionKey.OBSERVATION] = {**observation, OBS_STATE: self._scale(observation[OBS_STATE])}
        action = new.get(TransitionKey.ACTION)
        if isinstance(action, torch.Tensor):
            new[TransitionKey.ACTION] = self._scale(action)
        return new

    def get_config(self) -> dict[str, Any]:
        return {"low": list(self.low), "high": list(self.high), "inverse": self.inverse}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def robot_joint_limits() -> tuple[list[float], list[float]]:
    """The project robot's limits, read from its MJCF (imported lazily: it loads MuJoCo)."""
    from lerobot_hop.robot import joint_limits

    limits = joint_limits()
    return limits[:, 0].tolist(), limits[:, 1].tolist()


def make_hop_pre_post_processors(
    config: HOPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> batch -> device [-> joint limits] -> normalise; unnormalise [-> joint limits] -> cpu.

    Only the proprio state goes through LeRobot's normaliser: the point cloud is typed STATE by
    LeRobot but HOP feeds raw xyz, and a depth image stays the tasks' encoding in [0, 1] (level/255,
    as lerobot-eval delivers `pixels`): lerobot-train would give it ImageNet's RGB statistics
    (`--dataset.use_imagenet_stats`, on by default), which fit neither depth nor one channel. The
    key set is saved with the pipeline, so it survives `lerobot-train --policy.path=...`, which
    replaces the stats with the new dataset's.
    """
    steps = make_default_policy_processor_steps(config, dataset_stats)
    steps.normalize.normalize_observation_keys = {OBS_STATE}
    input_steps = [steps.rename_observations, steps.add_batch_dim, steps.to_device]
    output_steps: list[ProcessorStep] = [steps.unnormalize]
    if config.normalize_by == "joint_limits":
        low, high = robot_joint_limits()
        input_steps.append(JointLimitsProcessorStep(low, high))
        output_steps.append(JointLimitsProcessorStep(low, high, inverse=True))
    return make_policy_processor_pipelines(
        input_steps=[*input_steps, steps.normalize],
        output_steps=[*output_steps, steps.to_cpu],
    )
