"""LeRobot env types `hop_grasp_lift`, `hop_lift_throw`, `hop_open_cabinet`, and their gym ids.

Importing this module (which `import lerobot_hop` does) registers both, so
`lerobot-eval --env.type=hop_grasp_lift --policy.path=...` finds the env without a `gym_*`
package: the gym id `gym_<type>/<task>` that LeRobot derives is registered here, pointing at the
env classes by string so that this import does not build any scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from lerobot_hop.features import (
    ACTION,
    DEPTH_IMAGE,
    ENV_AGENT_POS,
    ENV_ENVIRONMENT_STATE,
    ENV_POINTCLOUD,
    ENVIRONMENT_STATE,
    FPS,
    NUM_POINTS,
    POINTCLOUD,
    STATE,
)
from lerobot_hop.robot.model import NUM_JOINTS

EPISODE_LENGTH = 600  # 30 s at 20 Hz, as HOP's tasks
PIXELS = "pixels"

GYM_TASKS = {  # env type -> (gym task name, entry point)
    "hop_grasp_lift": ("GraspLift-v0", "lerobot_hop.envs.grasp_lift:GraspLiftEnv"),
    "hop_lift_throw": ("LiftThrow-v0", "lerobot_hop.envs.lift_throw:LiftThrowEnv"),
    "hop_open_cabinet": ("OpenCabinet-v0", "lerobot_hop.envs.open_cabinet:OpenCabinetEnv"),
}


def gym_id(env_type: str) -> str:
    """The id LeRobot's EnvConfig.gym_id derives: gym_<type>/<task>."""
    return f"gym_{env_type}/{GYM_TASKS[env_type][0]}"


def _register_gym_ids() -> None:
    for env_type, (_, entry_point) in GYM_TASKS.items():
        if gym_id(env_type) not in gym.registry:
            gym.register(id=gym_id(env_type), entry_point=entry_point, max_episode_steps=EPISODE_LENGTH)


@dataclass
class HopEnvConfig(EnvConfig):
    """Shared fields; observation features mirror `lerobot_hop.features.dataset_features()`."""

    fps: int = FPS
    episode_length: int = EPISODE_LENGTH
    obs_type: str = "pointcloud"  # or "pointcloud_pixels" (adds a depth image)
    render_size: int = 256
    depth_size: int = 128
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(NUM_JOINTS,)),
            ENV_AGENT_POS: PolicyFeature(type=FeatureType.STATE, shape=(NUM_JOINTS,)),
            ENV_POINTCLOUD: PolicyFeature(type=FeatureType.STATE, shape=(NUM_POINTS, 3)),
            ENV_ENVIRONMENT_STATE: PolicyFeature(type=FeatureType.ENV, shape=(NUM_POINTS * 3,)),
        }
        self.features_map = {
            ACTION: ACTION,
            ENV_AGENT_POS: STATE,
            ENV_POINTCLOUD: POINTCLOUD,
            ENV_ENVIRONMENT_STATE: ENVIRONMENT_STATE,
        }
        if self.obs_type == "pointcloud_pixels":
            self.features[PIXELS] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.depth_size, self.depth_size, 1)
            )
            self.features_map[PIXELS] = DEPTH_IMAGE

    def _task_kwargs(self) -> dict:
        return {}

    @property
    def gym_kwargs(self) -> dict:
        return {
            "max_episode_steps": self.episode_length,
            "obs_type": self.obs_type,
            "render_size": (self.render_size, self.render_size),
            "depth_size": self.depth_size,
            **self._task_kwargs(),
        }


@dataclass
class _ObjectTaskFields:
    object_set: str = "train"  # "train" (HOP's six YCB objects) or "heldout"
    objects: list[str] = field(default_factory=list)  # explicit YCB names, override object_set
    disturbance: bool = False  # push the held object with a force equal to its weight

    def _task_kwargs(self) -> dict:
        return {
            "object_set": self.object_set,
            "objects": tuple(self.objects),
            "disturbance": self.disturbance,
        }


@EnvConfig.register_subclass("hop_grasp_lift")
@dataclass
class HopGraspLiftEnv(_ObjectTaskFields, HopEnvConfig):
    task: str | None = GYM_TASKS["hop_grasp_lift"][0]


@EnvConfig.register_subclass("hop_lift_throw")
@dataclass
class HopLiftThrowEnv(_ObjectTaskFields, HopEnvConfig):
    task: str | None = GYM_TASKS["hop_lift_throw"][0]


@EnvConfig.register_subclass("hop_open_cabinet")
@dataclass
class HopOpenCabinetEnv(HopEnvConfig):
    task: str | None = GYM_TASKS["hop_open_cabinet"][0]


_register_gym_ids()
