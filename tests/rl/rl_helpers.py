"""Helpers for the PPO tests: a tiny reach-a-posture env with the tasks' interface, a tiny actor."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from lerobot_hop.datasets.export import create_dataset
from lerobot_hop.envs.configs import HopGraspLiftEnv
from lerobot_hop.features import (
    ACTION,
    ENV_AGENT_POS,
    ENV_ENVIRONMENT_STATE,
    ENV_POINTCLOUD,
    ENVIRONMENT_STATE,
    NUM_POINTS,
    POINTCLOUD,
    STATE,
)
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy
from lerobot_hop.policies.hop.processor_hop import make_hop_pre_post_processors
from lerobot_hop.rl.checkpoints import scratch_config
from lerobot_hop.rl.config import DAPGConfig, PPOConfig, RLConfig
from lerobot_hop.rl.train import PPOTrainer
from lerobot_hop.rl.vec_env import make_vector_env
from lerobot_hop.robot import joint_limits

REACH_ID = "gym_hop_test/Reach-v0"
REACH_STEPS = 16
GOAL = 0.4  # the goal posture, in joint-limit-normalised units, for every joint
DEMOS_ID = "local/reach_demos"


class ReachEnv(gym.Env):
    """23 joints that move halfway to their targets each step, from mid-range towards a goal posture.

    Same spaces as the tasks (joint targets in radians; agent_pos, a 100-point cloud), so the `hop`
    actor runs on it unchanged. Reward: minus the mean normalised joint distance to the goal.
    """

    def __init__(self):
        limits = joint_limits().astype(np.float32)
        self.low, self.high = limits[:, 0], limits[:, 1]
        self.mid, self.half = (self.high + self.low) / 2, (self.high - self.low) / 2
        self.goal = self.mid + GOAL * self.half
        self.action_space = gym.spaces.Box(self.low, self.high, dtype=np.float32)
        self.observation_space = gym.spaces.Dict(
            {
                ENV_AGENT_POS: gym.spaces.Box(self.low - 0.1, self.high + 0.1, dtype=np.float32),
                ENV_POINTCLOUD: gym.spaces.Box(-np.inf, np.inf, (NUM_POINTS, 3), np.float32),
                ENV_ENVIRONMENT_STATE: gym.spaces.Box(-np.inf, np.inf, (NUM_POINTS * 3,), np.float32),
            }
        )
        self.points = np.random.default_rng(0).normal(0.5, 0.05, (NUM_POINTS, 3)).astype(np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            ENV_AGENT_POS: self.q.astype(np.float32),
            ENV_POINTCLOUD: self.points,
            ENV_ENVIRONMENT_STATE: self.points.reshape(-1),
        }

    def privileged_state(self) -> np.ndarray:
        return ((self.goal - self.q) / self.half).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.q = self.mid + self.np_random.uniform(-0.05, 0.05, self.mid.shape) * self.half
        return self._obs(), {"is_success": False}

    def step(self, action):
        self.q = self.q + 0.5 * (np.clip(action, self.low, self.high) - self.q)
        distance = float(np.abs((self.q - self.goal) / self.half).mean())
        return self._obs(), -distance, False, False, {"is_success": distance < 0.05}


if REACH_ID not in gym.registry:
    gym.register(id=REACH_ID, entry_point=ReachEnv, max_episode_steps=REACH_STEPS)


TINY = dict(dim_model=32, n_layers=1, n_heads=2, n_obs_steps=4, pointnet_hidden_dims=[16])


def tiny_actor(cfg: RLConfig) -> tuple[HOPPolicy, object, object]:
    """A small `hop` transformer with joint-limit scaling, and its processors."""
    config = scratch_config(cfg, **TINY)
    preprocessor, postprocessor = make_hop_pre_post_processors(config)
    return HOPPolicy(config), preprocessor, postprocessor


def reach_config(tmp_path, dapg: DAPGConfig | None = None, **ppo) -> RLConfig:
    ppo_defaults = dict(
        lr=3e-4, max_lr=3e-3, min_lr=1e-5, horizon=16, minibatch_size=32, epochs=4, critic_warmup_steps=0
    )
    return RLConfig(
        env=HopGraspLiftEnv(),
        init="scratch",
        num_envs=4,
        eval_envs=2,
        eval_episodes=2,
        init_std=0.2,
        output_dir=tmp_path,
        tensorboard=False,
        ppo=PPOConfig(**{**ppo_defaults, **ppo}),
        dapg=dapg or DAPGConfig(),
    )


def reach_trainer(cfg: RLConfig) -> PPOTrainer:
    """A trainer on subprocess reach envs (the caller closes `trainer.stream.envs`, `eval_stream.envs`)."""
    policy, preprocessor, postprocessor = tiny_actor(cfg)
    envs = make_vector_env(REACH_ID, {}, cfg.num_envs)
    eval_envs = make_vector_env(REACH_ID, {}, cfg.eval_envs)
    return PPOTrainer(cfg, envs, eval_envs, policy, preprocessor, postprocessor)


def write_reach_demos(root, episodes: int = 2) -> None:
    """Expert demos of the reach env (the action is the goal posture) as a hop-feature LeRobotDataset."""
    dataset = create_dataset(DEMOS_ID, root)
    env = ReachEnv()
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        for _ in range(REACH_STEPS):
            frame = {
                STATE: obs[ENV_AGENT_POS],
                POINTCLOUD: obs[ENV_POINTCLOUD],
                ENVIRONMENT_STATE: obs[ENV_ENVIRONMENT_STATE],
            }
            dataset.add_frame(frame | {ACTION: env.goal.astype(np.float32), "task": "reach"})
            obs, *_ = env.step(env.goal)
        dataset.save_episode()
    dataset.finalize()
