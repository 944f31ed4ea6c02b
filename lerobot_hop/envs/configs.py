"""Every task option, and the LeRobot env types `hop_grasp_lift`, `hop_lift_throw`, `hop_open_cabinet`
and their gym ids built from them.

Each task's options are one dataclass (`GraspLiftConfig`, ...): the env reads it, and its LeRobot env
type inherits it, so every option is also a `--env.<option>` flag and reaches the env through
`gym_kwargs` (adding an option is one edit). This module imports no scene code.

Importing this module (which `import lerobot_hop` does) registers both, so
`lerobot-eval --env.type=hop_grasp_lift --policy.path=...` finds the env. The gym ids are
`lerobot_hop/<task>` (e.g. `lerobot_hop/GraspLift-v0`): LeRobot imports a gym id's namespace when the
id is not registered yet, as in a fresh env worker process, and importing `lerobot_hop` registers
them here, pointing at the env classes by string so that this import does not build any scene.

LeRobot 0.6 builds the env from `gym_kwargs` and films it with `render()`. LeRobot >= 0.7 builds it
from `sim_settings()` (its simulation contract: images HWC uint8 RGB, videos read from the
observation), so there the env runs with `pixels_layout="sim"`: its one image is the depth image as
grey RGB (pointcloud_pixels) or the camera frame, and `get_env_processors()` hands the policies the
one-channel `observation.image` they were trained on (or drops the camera frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import gymnasium as gym
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import ObservationProcessorStep, PolicyProcessorPipeline, ProcessorStepRegistry

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.features import (
    ACTION,
    DEPTH_IMAGE,
    ENV_AGENT_POS,
    ENV_ENVIRONMENT_STATE,
    ENV_POINTCLOUD,
    ENVIRONMENT_STATE,
    NUM_POINTS,
    POINTCLOUD,
    STATE,
)
from lerobot_hop.robot.model import JOINT_NAMES, NUM_JOINTS, ROBOT_TYPE

EPISODE_LENGTH = 600  # 30 s at 20 Hz, as HOP's tasks
PIXELS = "pixels"

GYM_TASKS = {  # env type -> (gym task name, entry point)
    "hop_grasp_lift": ("GraspLift-v0", "lerobot_hop.envs.grasp_lift:GraspLiftEnv"),
    "hop_lift_throw": ("LiftThrow-v0", "lerobot_hop.envs.lift_throw:LiftThrowEnv"),
    "hop_grasp_drop": ("GraspDrop-v0", "lerobot_hop.envs.grasp_drop:GraspDropEnv"),
    "hop_grasp_pour": ("GraspPour-v0", "lerobot_hop.envs.grasp_pour:GraspPourEnv"),
    "hop_open_cabinet": ("OpenCabinet-v0", "lerobot_hop.envs.open_cabinet:OpenCabinetEnv"),
}


# Evaluation conditions (paper §5.2) -> the env flags that make them: the training distribution, a
# weight-equal force on the held object, eight unseen YCB objects (the last two: object tasks only).
CONDITION_FLAGS = {
    "nominal": [],
    "disturbance": ["--env.disturbance=true"],
    "held_out": ["--env.object_set=heldout"],
}
CONDITIONS = tuple(CONDITION_FLAGS)

GYM_NAMESPACE = "lerobot_hop"  # the package that registers the ids: LeRobot imports it where needed


def gym_id(env_type: str) -> str:
    """The id LeRobot's EnvConfig.gym_id derives: <package_name>/<task>."""
    return f"{GYM_NAMESPACE}/{GYM_TASKS[env_type][0]}"


def _register_gym_ids() -> None:
    for env_type, (_, entry_point) in GYM_TASKS.items():
        if gym_id(env_type) not in gym.registry:
            gym.register(id=gym_id(env_type), entry_point=entry_point, max_episode_steps=EPISODE_LENGTH)


@dataclass
class TaskConfig:
    """Options every task accepts."""

    obs_type: str = "pointcloud"  # "pointcloud_pixels" adds a uint8 depth image under "pixels"
    render_size: int = 256  # side of the square render() RGB frames (and the filmed camera frames)
    depth_size: int = 128
    pixels_layout: str = "depth"  # see envs.base.PIXELS_LAYOUTS
    # "sim" layout: episodes (from this env's first reset) whose observations carry a rendered camera
    # frame; later ones carry a black frame of the same shape, so unfilmed episodes don't pay for
    # software-GL frames (lerobot-eval films its first 10 episodes).
    camera_episodes: int = 10
    success_hold_steps: int = 1
    init_joint_noise: float = 0.02  # rad, uniform, added to the ready pose (palm down) at reset
    settle_steps: int = 40  # physics steps with the robot holding still, so objects rest at reset


@dataclass
class GraspLiftConfig(TaskConfig):
    """Grasp & lift (and the lifting part of lift & throw)."""

    object_set: str = "train"  # "train" (HOP's six) or "heldout"
    objects: tuple[str, ...] = ()  # explicit YCB names; overrides object_set when given
    xy_noise: float = 0.1
    goal_offset: tuple[float, float, float] = (0.0, 0.0, 0.45)  # relative to the table centre
    success_radius: float = 0.1125
    success_hold_steps: int = 50
    disturbance: bool = False
    lift_cap: float = 0.10
    # reward weights
    reach_weight: float = 1.0
    lift_weight: float = 10.0
    lift_bonus: float = 1.0
    goal_weight: float = 2.0
    goal_bonus: float = 2.0
    velocity_weight: float = 1e-3


@dataclass
class LiftThrowConfig(GraspLiftConfig):
    """Lift & throw: grasp & lift, then into the bucket."""

    bucket_offset: tuple[float, float] = (0.0, -0.37)  # bucket centre relative to the table centre
    bucket_radius: float = 0.12  # inner radius
    bucket_height: float = 0.15
    wall_thickness: float = 0.01
    rest_speed: float = 0.05  # m/s: "resting"
    success_hold_steps: int = 10
    bucket_weight: float = 2.0
    bucket_bonus: float = 5.0


@dataclass
class GraspDropConfig(LiftThrowConfig):
    """Grasp & drop (the paper's real-robot task): a foam brick stacked on a block, into a bowl. The
    bowl is lift & throw's container, low and near; resting inside it is the success."""

    objects: tuple[str, ...] = ("061_foam_brick",)
    xy_noise: float = 0.015  # the brick's place on the block (the block itself is fixed)
    init_joint_noise: float = 0.3  # the paper's: uniform, every joint
    base_size: tuple[float, float, float] = (0.09, 0.09, 0.06)  # the block under the brick
    # the brick's contact: MuJoCo solref (time constant, damping ratio) and solimp, softer than the
    # default (0.02, 1) / (0.9, 0.95, 0.001, 0.5, 2): foam gives a few millimetres under the fingers
    object_solref: tuple[float, float] = (0.04, 1.0)
    object_solimp: tuple[float, float, float, float, float] = (0.7, 0.95, 0.005, 0.5, 2.0)
    bucket_offset: tuple[float, float] = (0.0, -0.27)  # the bowl, to the robot's right
    bucket_radius: float = 0.09
    bucket_height: float = 0.06  # a brick standing tilted against the wall still has its centre below


@dataclass
class GraspPourConfig(LiftThrowConfig):
    """Grasp & pour (the paper's real-robot task): pick a bottle up and turn its cap into a bowl. Two
    bottles of one shape, light and heavy (the paper's 3D-printed and water-filled ones)."""

    objects: tuple[str, ...] = ("006_mustard_bottle",)
    bottle_masses: tuple[float, ...] = (0.10, 0.35)  # kg, one drawn per episode
    object_friction: float = 1.0  # the bottle's sliding friction (a printed, rubber-coated bottle)
    object_torsional_friction: float = 0.03  # resists the bottle pivoting between the fingertips
    xy_noise: float = 0.02
    init_joint_noise: float = 0.3  # the paper's: uniform, every joint
    bucket_offset: tuple[float, float] = (0.0, -0.27)  # the bowl, to the robot's right
    bucket_radius: float = 0.11
    bucket_height: float = 0.06
    # success: the bottle tipped past the horizontal, the cap above the rim and over the bowl (within
    # its radius), its axis within pour_angle of the line to the centre of the bowl's opening, for
    # success_hold_steps
    pour_angle: float = 0.6  # rad (~34 degrees)
    success_hold_steps: int = 10
    pour_weight: float = 1.0
    pour_bonus: float = 5.0


@dataclass
class OpenCabinetConfig(TaskConfig):
    """Open cabinet: the drawer, its handle, its slide."""

    front_xy: tuple[float, float] = (0.78, 0.0)  # centre of the closed drawer's front face
    xy_noise: float = 0.03
    travel: float = 0.4
    open_fraction: float = 0.8
    success_hold_steps: int = 10
    drawer_size: tuple[float, float, float] = (0.42, 0.36, 0.16)  # depth (x), width (y), height (z)
    drawer_bottom: float = 0.06  # height of the drawer's underside above the table
    handle_length: float = 0.16
    handle_radius: float = 0.01
    handle_standoff: float = 0.065  # handle axis to drawer front
    slide_damping: float = 10.0
    slide_friction: float = 2.0  # N
    # reward weights
    reach_weight: float = 1.0
    open_weight: float = 5.0
    open_bonus: float = 2.0
    velocity_weight: float = 1e-3


@dataclass
class HopEnvConfig(EnvConfig):
    """What the LeRobot env types add to their task's options (each type inherits both);
    observation features mirror `lerobot_hop.features.dataset_features()`."""

    # the task's options: this env type's fields too, handed to the env as its gym kwargs
    task_options: ClassVar[type[TaskConfig]] = TaskConfig
    fps: int = CONTROL_FPS
    episode_length: int = EPISODE_LENGTH
    # Channels of the depth image (observation.image) the policy gets: 1, or 3 (the grey image repeated)
    # for RGB image backbones such as diffusion's ResNet.
    depth_channels: int = 1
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

    @property
    def package_name(self) -> str:
        return GYM_NAMESPACE

    @property
    def gym_kwargs(self) -> dict:
        options = {option.name: getattr(self, option.name) for option in fields(self.task_options)}
        return {"max_episode_steps": self.episode_length, **options}

    def sim_settings(self) -> dict[str, Any]:
        """LeRobot >= 0.7: a Gymnasium env of absolute joint targets, images in the "sim" layout."""
        return {
            "type": "gym",
            "task": self.task,
            "fps": self.fps,
            "control_mode": "position",
            "semantics": f"{self.type}-position-v1",
            "state_names": JOINT_NAMES,
            "action_names": JOINT_NAMES,
            "robot_type": ROBOT_TYPE,
            "kwargs": {
                "gym_id": self.gym_id,
                "gym_kwargs": self.gym_kwargs | {"pixels_layout": "sim"},
                "disable_env_checker": self.disable_env_checker,
            },
        }

    def get_env_processors(self):
        steps = [EnvImageToPolicyStep(self.obs_type == "pointcloud_pixels", self.depth_channels)]
        return PolicyProcessorPipeline(steps=steps), PolicyProcessorPipeline(steps=[])


@ProcessorStepRegistry.register("hop_env_image_to_policy")
@dataclass
class EnvImageToPolicyStep(ObservationProcessorStep):
    """The env's image as the policies take it. With `depth` (obs_type pointcloud_pixels) it is the
    depth image (LeRobot 0.7: grey RGB; 0.6: one channel), handed on as `observation.image` with
    `depth_channels` channels (its first one, repeated); otherwise it is the camera frame LeRobot 0.7
    films, which no policy observes, and is dropped."""

    depth: bool = False
    depth_channels: int = 1

    def observation(self, observation: dict) -> dict:
        image = observation.pop(DEPTH_IMAGE, None)
        if image is not None and self.depth:
            grey = image[..., :1, :, :]
            observation[DEPTH_IMAGE] = grey.expand(*grey.shape[:-3], self.depth_channels, *grey.shape[-2:])
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation = dict(features[PipelineFeatureType.OBSERVATION])
        image = observation.pop(DEPTH_IMAGE, None)
        if image is not None and self.depth:
            shape = (self.depth_channels, *image.shape[1:])
            observation[DEPTH_IMAGE] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)
        return {**features, PipelineFeatureType.OBSERVATION: observation}


@EnvConfig.register_subclass("hop_grasp_lift")
@dataclass
class HopGraspLiftEnv(HopEnvConfig, GraspLiftConfig):
    task_options: ClassVar[type[TaskConfig]] = GraspLiftConfig
    task: str | None = GYM_TASKS["hop_grasp_lift"][0]


@EnvConfig.register_subclass("hop_lift_throw")
@dataclass
class HopLiftThrowEnv(HopEnvConfig, LiftThrowConfig):
    task_options: ClassVar[type[TaskConfig]] = LiftThrowConfig
    task: str | None = GYM_TASKS["hop_lift_throw"][0]


@EnvConfig.register_subclass("hop_grasp_drop")
@dataclass
class HopGraspDropEnv(HopEnvConfig, GraspDropConfig):
    task_options: ClassVar[type[TaskConfig]] = GraspDropConfig
    task: str | None = GYM_TASKS["hop_grasp_drop"][0]


@EnvConfig.register_subclass("hop_grasp_pour")
@dataclass
class HopGraspPourEnv(HopEnvConfig, GraspPourConfig):
    task_options: ClassVar[type[TaskConfig]] = GraspPourConfig
    task: str | None = GYM_TASKS["hop_grasp_pour"][0]


@EnvConfig.register_subclass("hop_open_cabinet")
@dataclass
class HopOpenCabinetEnv(HopEnvConfig, OpenCabinetConfig):
    task_options: ClassVar[type[TaskConfig]] = OpenCabinetConfig
    task: str | None = GYM_TASKS["hop_open_cabinet"][0]


_register_gym_ids()
