"""The HOP tasks as dm_control users expect them: `dm_env` environments with a `physics`.

    from lerobot_hop.envs import dm
    env = dm.load("grasp_lift", seed=0)  # or "lift_throw", "grasp_drop", "grasp_pour", "open_cabinet"
    time_step = env.reset()
    time_step = env.step(time_step.observation["agent_pos"])
    from dm_control import viewer; viewer.launch(lambda: dm.load("grasp_lift"))   # needs a display

There is one implementation of each task: this is a thin adapter over the same `HopTaskEnv` that
the Gymnasium ids and the LeRobot env types build, so scene, reward and success are shared.
`physics` wraps the task's live `MjData` (no copy): rendering or reading it shows the task's state.
"""

from __future__ import annotations

from typing import Any

import dm_env
import gymnasium as gym
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_env import specs

from lerobot_hop.envs.base import HopTaskEnv
from lerobot_hop.envs.configs import EPISODE_LENGTH
from lerobot_hop.envs.grasp_drop import GraspDropEnv
from lerobot_hop.envs.grasp_lift import GraspLiftEnv
from lerobot_hop.envs.grasp_pour import GraspPourEnv
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.envs.open_cabinet import OpenCabinetEnv

TASKS: dict[str, type[HopTaskEnv]] = {
    "grasp_lift": GraspLiftEnv,
    "lift_throw": LiftThrowEnv,
    "grasp_drop": GraspDropEnv,
    "grasp_pour": GraspPourEnv,
    "open_cabinet": OpenCabinetEnv,
}


def load(task: str, seed: int | None = None, episode_length: int = EPISODE_LENGTH, **task_kwargs) -> HopDmEnv:
    """The dm_env environment of `task` (a key of TASKS); `task_kwargs` are the task's config fields
    (e.g. `obs_type="pointcloud_pixels"`, `disturbance=True`)."""
    if task not in TASKS:
        raise ValueError(f"unknown HOP task {task!r}; choose one of {sorted(TASKS)}")
    return HopDmEnv(TASKS[task](**task_kwargs), seed=seed, episode_length=episode_length)


def _spec(space: gym.spaces.Space, name: str) -> Any:
    if isinstance(space, gym.spaces.Dict):
        return {key: _spec(sub, key) for key, sub in space.spaces.items()}
    if np.isfinite(space.low).all() and np.isfinite(space.high).all():
        return specs.BoundedArray(space.shape, space.dtype, space.low, space.high, name=name)
    return specs.Array(space.shape, space.dtype, name=name)


class HopDmEnv(dm_env.Environment):
    """A HopTaskEnv behind dm_env's TimeStep API: success ends an episode (discount 0), the episode
    length truncates it (discount 1). Each reset draws its seed from the generator seeded by `seed`."""

    def __init__(self, task: HopTaskEnv, seed: int | None = None, episode_length: int = EPISODE_LENGTH):
        self.task = task
        self.episode_length = episode_length
        self._seeds = np.random.default_rng(seed)
        self._steps = 0
        self._needs_reset = True
        self._physics: dm_mujoco.Physics | None = None

    @property
    def physics(self) -> dm_mujoco.Physics:
        """dm_control Physics over the task's current MjData (rebound when a reset switches scenes)."""
        if self._physics is None or self._physics.data.ptr is not self.task.data:
            self._physics = dm_mujoco.Physics(wrapper.MjData(self.task.data))
        return self._physics

    def reset(self) -> dm_env.TimeStep:
        observation, _ = self.task.reset(seed=int(self._seeds.integers(2**31)))
        self._steps, self._needs_reset = 0, False
        return dm_env.restart(observation)

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        observation, reward, terminated, _, _ = self.task.step(action)
        self._steps += 1
        if terminated:
            self._needs_reset = True
            return dm_env.termination(reward, observation)
        if self._steps >= self.episode_length:
            self._needs_reset = True
            return dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def observation_spec(self) -> dict[str, specs.Array]:
        return _spec(self.task.observation_space, "observation")

    def action_spec(self) -> specs.BoundedArray:
        """Absolute joint position targets (rad) within the joint limits, arm then hand."""
        return _spec(self.task.action_space, "joint_targets")

    def reward_spec(self) -> specs.Array:
        return specs.Array((), np.float64, name="reward")

    def close(self) -> None:
        self.task.close()
