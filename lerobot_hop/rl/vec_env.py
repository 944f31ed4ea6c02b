"""Vectorised task envs for PPO: one MuJoCo env per subprocess (gymnasium AsyncVectorEnv), each
wrapped so that `info["privileged"]` carries the critic's input; the observations stay exactly the
ones lerobot-eval sees."""

from __future__ import annotations

from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode

PRIVILEGED = "privileged"


class PrivilegedInfo(gym.Wrapper):
    """Adds `info["privileged"]`: the task's `privileged_state()` and the elapsed share of the episode
    (HOP's critic sees the progress too: it tells how much reward is left before the time limit)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.max_steps = env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 1
        self.elapsed = 0

    def _with_state(self, info: dict[str, Any]) -> dict[str, Any]:
        progress = np.float32(self.elapsed / self.max_steps)
        return {**info, PRIVILEGED: np.append(self.env.unwrapped.privileged_state(), progress)}

    def reset(self, **kwargs):
        self.elapsed = 0
        obs, info = self.env.reset(**kwargs)
        return obs, self._with_state(info)

    def step(self, action):
        self.elapsed += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._with_state(info)


def make_env(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    import lerobot_hop  # noqa: F401  (registers the gym ids in a worker that did not inherit them)

    return PrivilegedInfo(gym.make(env_id, disable_env_checker=True, **kwargs))


def make_vector_env(env_id: str, kwargs: dict[str, Any], num_envs: int) -> AsyncVectorEnv:
    """`num_envs` subprocess workers that reset an env in the same step it ends (SAME_STEP), so every
    transition of a rollout is a real one; the episode's last info is under `info["final_info"]`."""
    return AsyncVectorEnv(
        [partial(make_env, env_id, kwargs)] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP
    )
