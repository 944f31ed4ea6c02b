"""What the HOP tasks share: robot servo stepping, observations, rendering, success counting.

A task (in dm_control's split) is a scene builder plus per-episode logic. Subclasses provide
`_build_scene(spec, variant)` (add their bodies to the robot scene), `_variants()` (the distinct
compiled models, e.g. one per YCB object), `_on_activate()` (cache ids; set `points_body`, the
body carrying the tracked point cloud), `_initialize_episode(rng)`, `_local_points()` and
`_evaluate()` (dense reward, whether the success condition holds this step, and the task's milestones
holding now). The base counts consecutive success steps, so "hold for N steps" criteria need no
per-task code, and reports which milestones an episode has reached so far as `info["metrics"]`:
LeRobot >= 0.7's lerobot-eval keeps each episode's last metrics in its eval_info.json, so a test
says where its failed episodes stopped (touched, lifted, ...), not only that they failed.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from lerobot_hop.constants import CONTROL_FPS, ROBOT_FINGERTIPS
from lerobot_hop.envs.configs import TaskConfig
from lerobot_hop.features import ENV_AGENT_POS, ENV_ENVIRONMENT_STATE, ENV_POINTCLOUD, NUM_POINTS
from lerobot_hop.robot import (
    NUM_JOINTS,
    PALM_BODY,
    SceneConfig,
    actuator_indices,
    control_substeps,
    joint_dof_indices,
    joint_limits,
    joint_qpos_indices,
    ready_qpos,
    robot_geom_ids,
    scene_spec,
    site_name,
)

OBS_TYPES = ("pointcloud", "pointcloud_pixels")
# How images reach the observation. "depth": `pixels` is the (d, d, 1) depth image alone, with
# pointcloud_pixels (LeRobot 0.6's lerobot-eval, this project's recorder and RL). "sim": LeRobot >= 0.7's
# simulation contract, where images are HWC uint8 with three channels and eval videos are read from
# the observation: `pixels` is the depth image as grey RGB with pointcloud_pixels (the policy's input,
# filmed as it is), else the RGB camera frame (filmed only).
PIXELS_LAYOUTS = ("depth", "sim")
RENDER_CAMERA = "task_view"  # oblique view from the robot's front right; sees over the cabinet
RENDER_CAMERA_POS = np.array([1.55, -1.0, 1.0])
RENDER_CAMERA_TARGET = np.array([0.5, -0.05, 0.2])
DEPTH_RANGE = (0.3, 2.5)  # metres mapped onto the uint8 depth image
START_DRAWS = 20  # joint-noise draws at most per reset, until the robot starts clear of the scene


@dataclass
class StepResult:
    reward: float
    success_now: bool
    terms: dict[str, float]
    # the task's stages on the way to success that hold now, in task order (e.g. touched, lifted)
    milestones: dict[str, bool] = field(default_factory=dict)


class HopTaskEnv(gym.Env, abc.ABC):
    """xArm7 + Allegro in a table scene, controlled at 20 Hz by absolute joint position targets."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_FPS}  # noqa: RUF012 (gymnasium API)
    task_description = ""

    def __init__(self, config: TaskConfig, render_mode: str | None = "rgb_array"):
        if config.obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {config.obs_type!r}")
        if config.pixels_layout not in PIXELS_LAYOUTS:
            raise ValueError(f"pixels_layout must be one of {PIXELS_LAYOUTS}, got {config.pixels_layout!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.task = type(self).__name__
        limits = joint_limits().astype(np.float32)
        self.action_space = gym.spaces.Box(limits[:, 0], limits[:, 1], dtype=np.float32)
        spaces = {
            ENV_AGENT_POS: gym.spaces.Box(limits[:, 0] - 0.1, limits[:, 1] + 0.1, dtype=np.float32),
            ENV_POINTCLOUD: gym.spaces.Box(-np.inf, np.inf, (NUM_POINTS, 3), np.float32),
            ENV_ENVIRONMENT_STATE: gym.spaces.Box(-np.inf, np.inf, (NUM_POINTS * 3,), np.float32),
        }
        depth = config.obs_type == "pointcloud_pixels"
        if depth or config.pixels_layout == "sim":
            size = config.depth_size if depth else config.render_size
            channels = 3 if config.pixels_layout == "sim" else 1
            spaces["pixels"] = gym.spaces.Box(0, 255, (size, size, channels), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self.episodes_started = 0
        self._compiled: dict[str, mujoco.MjModel] = {}
        self._renderers: dict[tuple[str, str], mujoco.Renderer] = {}
        self._activate(self._variants()[0])

    # --- subclass interface -------------------------------------------------------------------

    def _variants(self) -> tuple[str, ...]:
        """Names of the distinct scenes this task switches between (one compiled model each)."""
        return ("default",)

    def _select_variant(self, rng: np.random.Generator) -> str:
        return self._variants()[0]

    @abc.abstractmethod
    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        """Add the task's bodies to the robot scene spec."""

    @abc.abstractmethod
    def _initialize_episode(self, rng: np.random.Generator) -> None:
        """Randomise the task state in self.data (the robot is already at its initial pose)."""

    @abc.abstractmethod
    def _local_points(self) -> np.ndarray:
        """(NUM_POINTS, 3) tracked surface points in the frame of body `self.points_body`."""

    @abc.abstractmethod
    def _evaluate(self) -> StepResult:
        """Dense reward of the current state and whether the success condition holds now."""

    def _before_physics(self) -> None:
        """Hook run before each control step's physics (e.g. external disturbances)."""

    # --- model management ---------------------------------------------------------------------

    def _activate(self, variant: str) -> None:
        if variant not in self._compiled:
            spec = scene_spec(SceneConfig())
            # Elliptic friction cones with a high impratio stop held objects creeping out of the
            # torque-limited Allegro grasp (pyramidal cones let them slip slowly).
            spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
            spec.option.impratio = 10.0
            self._build_scene(spec, variant)
            spec.worldbody.add_camera(
                name=RENDER_CAMERA,
                pos=RENDER_CAMERA_POS,
                xyaxes=look_at(RENDER_CAMERA_POS, RENDER_CAMERA_TARGET),
            )
            self._compiled[variant] = spec.compile()
        model = self._compiled[variant]
        if getattr(self, "variant", None) == variant:
            return
        self.variant = variant
        self.model = model
        self.data = mujoco.MjData(model)
        self._qpos_idx = joint_qpos_indices(model)
        self._dof_idx = joint_dof_indices(model)
        self._act_idx = actuator_indices(model)
        self._substeps = control_substeps(model)
        self._robot_geoms = robot_geom_ids(model)
        self._tip_sites = np.array([model.site(site_name(t)).id for t in ROBOT_FINGERTIPS])
        self._palm_body = model.body(PALM_BODY).id
        self._on_activate()

    @abc.abstractmethod
    def _on_activate(self) -> None:
        """Cache ids of task bodies in the freshly activated model; set `self.points_body`."""

    # --- gymnasium API ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self._activate(self._select_variant(rng))
        for _ in range(START_DRAWS):  # a start with the robot touching the scene is drawn again
            mujoco.mj_resetData(self.model, self.data)
            noise = self.config.init_joint_noise
            q0 = ready_qpos() + rng.uniform(-noise, noise, NUM_JOINTS)
            limits = joint_limits()
            q0 = np.clip(q0, limits[:, 0], limits[:, 1])
            self.data.qpos[self._qpos_idx] = q0
            self.data.ctrl[self._act_idx] = q0
            self._initialize_episode(rng)
            mujoco.mj_forward(self.model, self.data)
            if not self.robot_touches_scene():
                break
        mujoco.mj_step(self.model, self.data, self.config.settle_steps)
        self.data.time = 0.0
        self.success_streak = 0
        self.succeeded = False
        self.episodes_started += 1
        result = self._evaluate()
        self.reached = dict.fromkeys(result.milestones, False)
        return self._observation(), self._info(result)

    def step(self, action: np.ndarray):
        action = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        if action.shape != (NUM_JOINTS,):
            raise ValueError(f"action must have shape ({NUM_JOINTS},), got {action.shape}")
        self.data.ctrl[self._act_idx] = action
        self._before_physics()
        mujoco.mj_step(self.model, self.data, self._substeps)
        result = self._evaluate()
        self.success_streak = self.success_streak + 1 if result.success_now else 0
        self.succeeded = self.success_streak >= self.config.success_hold_steps
        for name, now in result.milestones.items():
            self.reached[name] = self.reached.get(name, False) or now
        return self._observation(), result.reward, self.succeeded, False, self._info(result)

    def render(self) -> np.ndarray:
        size = self.config.render_size
        renderer = self._renderer("rgb", size, size)
        renderer.update_scene(self.data, camera=RENDER_CAMERA)
        return renderer.render()

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    # --- observations -------------------------------------------------------------------------

    def point_cloud(self) -> np.ndarray:
        """(NUM_POINTS, 3) tracked points in the robot base (= world) frame."""
        body = self.points_body
        rotation = self.data.xmat[body].reshape(3, 3)
        return self._local_points() @ rotation.T + self.data.xpos[body]

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qpos_idx].copy()

    def palm_position(self) -> np.ndarray:
        """World position of the palm body origin (the IK frame of the experts)."""
        return self.data.xpos[self._palm_body].copy()

    def palm_rotation(self) -> np.ndarray:
        """World rotation of the palm body (its x axis: the palm normal)."""
        return self.data.xmat[self._palm_body].reshape(3, 3).copy()

    def fingertip_positions(self) -> np.ndarray:
        return self.data.site_xpos[self._tip_sites].copy()

    def privileged_state(self) -> np.ndarray:
        """Simulator state an RL critic may see (never a policy input): joint positions and
        velocities, palm and fingertip positions, then the task's own state (`_task_state`)."""
        robot = [self.joint_positions(), self.data.qvel[self._dof_idx], self.palm_position()]
        state = np.concatenate([*robot, self.fingertip_positions().ravel(), self._task_state()])
        return state.astype(np.float32)

    def _task_state(self) -> np.ndarray:
        """The task's part of `privileged_state` (object or drawer pose and velocity, goal offsets)."""
        return np.zeros(0)

    def _observation(self) -> dict[str, np.ndarray]:
        space = self.observation_space[ENV_AGENT_POS]
        points = self.point_cloud().astype(np.float32)
        obs = {
            ENV_AGENT_POS: np.clip(self.joint_positions(), space.low, space.high).astype(np.float32),
            ENV_POINTCLOUD: points,
            ENV_ENVIRONMENT_STATE: points.reshape(-1),
        }
        sim = self.config.pixels_layout == "sim"
        if self.config.obs_type == "pointcloud_pixels":
            depth = self._depth_image()
            obs["pixels"] = np.repeat(depth, 3, axis=-1) if sim else depth
        elif sim:
            obs["pixels"] = self._camera_frame()
        return obs

    def _camera_frame(self) -> np.ndarray:
        """render(), for the first `camera_episodes` episodes of this env; a black frame after."""
        if self.episodes_started <= self.config.camera_episodes:
            return self.render()
        return np.zeros((self.config.render_size, self.config.render_size, 3), np.uint8)

    def _depth_image(self) -> np.ndarray:
        size = self.config.depth_size
        renderer = self._renderer("depth", size, size)
        renderer.update_scene(self.data, camera=RENDER_CAMERA)
        return encode_depth(renderer.render())[..., None]

    def _renderer(self, kind: str, height: int, width: int) -> mujoco.Renderer:
        key = (self.variant, kind)
        if key not in self._renderers:
            renderer = mujoco.Renderer(self.model, height, width)
            if kind == "depth":
                renderer.enable_depth_rendering()
            self._renderers[key] = renderer
        return self._renderers[key]

    def _info(self, result: StepResult) -> dict[str, Any]:
        """The step's reward terms, and under "metrics" each milestone as 1.0 once the episode reached it."""
        metrics = {f"reached_{name}": float(done) for name, done in self.reached.items()}
        info = {"is_success": bool(self.succeeded), "variant": self.variant, **result.terms}
        return {**info, "metrics": metrics}

    # --- helpers shared by the tasks ----------------------------------------------------------

    def _contact_pairs(self) -> np.ndarray:
        contacts = self.data.contact
        return np.stack([contacts.geom1, contacts.geom2], axis=1)[: self.data.ncon]

    def robot_contacts(self, geoms: np.ndarray) -> np.ndarray:
        """Robot geom ids touching any of `geoms` in the current state."""
        pairs = self._contact_pairs()
        hits = pairs[np.isin(pairs, geoms).any(axis=1)]
        others = hits[~np.isin(hits, geoms)]
        return others[np.isin(others, self._robot_geoms)]

    def robot_touches_scene(self) -> bool:
        """Whether a robot geom touches a geom that is not the robot's (the object, the table...)."""
        robot = np.isin(self._contact_pairs(), self._robot_geoms)
        return bool(np.any(robot[:, 0] != robot[:, 1]))

    def geoms_touch(self, geoms_a: np.ndarray, geoms_b: np.ndarray) -> bool:
        pairs = self._contact_pairs()
        a, b = np.isin(pairs, geoms_a), np.isin(pairs, geoms_b)
        return bool(np.any((a[:, 0] & b[:, 1]) | (a[:, 1] & b[:, 0])))

    def joint_velocity_penalty(self) -> float:
        qvel = self.data.qvel[self._dof_idx]
        return float(np.sum(qvel**2))


def encode_depth(depth: np.ndarray) -> np.ndarray:
    """Metric depth (m) -> the uint8 levels of the `pixels` observation: DEPTH_RANGE mapped linearly
    onto 0..255, truncated (8.6 mm per level); shared with the retargeting export's depth images."""
    near, far = DEPTH_RANGE
    scaled = np.clip((depth - near) / (far - near), 0.0, 1.0)
    return (scaled * 255).astype(np.uint8)


def look_at(position: np.ndarray, target: np.ndarray) -> list[float]:
    """MJCF `xyaxes` of a camera at `position` looking at `target`, with z up in the image."""
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return [*right, *np.cross(right, forward)]
