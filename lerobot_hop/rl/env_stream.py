"""The vector env as the PPO agent sees it (normalised 16-step histories in, joint targets out, the
DexPBT EMA action space) and the deterministic evaluation of a policy through it.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch
from lerobot.envs.utils import preprocess_observation
from lerobot.utils.constants import OBS_STATE
from torch import Tensor

from lerobot_hop.features import ENV_AGENT_POS
from lerobot_hop.policies.hop.modeling_hop import HISTORY_TOKENS, HistoryWindow, HOPPolicy
from lerobot_hop.rl.vec_env import PRIVILEGED


class EmaTargets:
    """DexPBT's smoothed action space: each env's joint target moves `alpha` of the way to the action."""

    def __init__(self, alpha: float):
        self.alpha = alpha
        self.targets: np.ndarray | None = None

    def start(self, joints: np.ndarray, new_episode: np.ndarray) -> None:
        """Episodes start with the target at the robot's joints."""
        if self.targets is None:
            self.targets = joints.copy()
        self.targets[new_episode] = joints[new_episode]

    def __call__(self, action: np.ndarray) -> np.ndarray:
        self.targets = self.alpha * action + (1.0 - self.alpha) * self.targets
        return self.targets


class EnvStream:
    """A vector env as the agent sees it: normalised 16-step histories (with each step's token pair,
    see `ActorCritic.act`) and critic inputs come out, normalised actions go in (clipped to [-1, 1],
    unnormalised by the policy's postprocessor)."""

    def __init__(self, envs, preprocessor, postprocessor, policy: HOPPolicy, ema_alpha: float | None):
        self.envs = envs
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        self.policy = policy
        self.keys = (OBS_STATE, policy.config.object_feature_key)
        self.steps = policy.config.n_obs_steps
        self.ema_alpha = ema_alpha
        self.env_seconds = 0.0
        self.history: dict[str, Tensor] = {}
        self.privileged = torch.empty(0)

    def reset(self, seed: int | None = None) -> None:
        self._histories = HistoryWindow((*self.keys, HISTORY_TOKENS), self.steps)
        self._ema = EmaTargets(self.ema_alpha) if self.ema_alpha is not None else None
        obs, info = self.envs.reset(seed=seed)
        self._observe(obs, info, np.ones(self.envs.num_envs, dtype=bool))

    def step(self, action: Tensor) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        target = self.postprocessor(action.clamp(-1.0, 1.0)).numpy()
        if self._ema is not None:
            target = self._ema(target)
        start = time.perf_counter()
        obs, reward, terminated, truncated, info = self.envs.step(target)
        self.env_seconds += time.perf_counter() - start
        self._observe(obs, info, terminated | truncated)
        return reward, terminated, truncated, info

    def refresh(self) -> None:
        """Re-encode the windows' token pairs with the current weights (after an update)."""
        buffers = self._histories.buffers
        buffers[HISTORY_TOKENS] = self.policy.embed_steps(buffers)
        self.history = dict(buffers)

    def _observe(self, obs: dict[str, np.ndarray], info: dict[str, Any], new_episode: np.ndarray) -> None:
        batch = self.preprocessor(preprocess_observation(obs))
        step = {key: batch[key] for key in self.keys}
        step[HISTORY_TOKENS] = self.policy.embed_steps({key: value[:, None] for key, value in step.items()})[
            :, 0
        ]
        device = batch[OBS_STATE].device
        self.history = self._histories.push(step, torch.as_tensor(new_episode, device=device))
        privileged = info[PRIVILEGED]
        if self._ema is not None:  # the critic needs the target the actions are smoothed into
            self._ema.start(obs[ENV_AGENT_POS], new_episode)
            privileged = np.concatenate([privileged, self._ema.targets], axis=1)
        self.privileged = torch.as_tensor(privileged, dtype=torch.float32, device=device)


@torch.no_grad()
def evaluate_policy(stream: EnvStream, policy: HOPPolicy, episodes: int, seed: int) -> dict[str, float]:
    """Deterministic (mean-action) episodes, as lerobot-eval runs the saved policy; rounds of one
    episode per env, seeded `seed`, `seed + 1`, ... so every policy meets the same episodes."""
    n = stream.envs.num_envs
    returns, successes = [], []
    for round_ in range(math.ceil(episodes / n)):
        stream.reset(seed=seed + round_ * n)
        active = np.ones(n, dtype=bool)
        episode_return, success = np.zeros(n), np.zeros(n, dtype=bool)
        while active.any():
            reward, terminated, truncated, info = stream.step(policy.action_from_history(stream.history))
            episode_return[active] += reward[active]
            ended = (terminated | truncated) & active
            if ended.any():
                success[ended] = info["final_info"]["is_success"][ended]
            active &= ~ended
        returns += episode_return.tolist()
        successes += success.tolist()
    return {
        "eval_return": float(np.mean(returns)),
        "eval_success": float(np.mean(successes)),
        "eval_episodes": len(returns),
    }
