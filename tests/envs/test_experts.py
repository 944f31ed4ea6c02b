"""Scripted experts: a few fixed-seed episodes per task here, the success-rate bars in `slow`."""

from __future__ import annotations

import gymnasium as gym
import pytest

from lerobot_hop.envs.configs import gym_id
from lerobot_hop.envs.record import EXPERTS, run_expert_episode

# DESIGN.md / issue 6: the expert must succeed this often (measured over 50 episodes in
# the slow test and in benchmarks/envs.py).
SUCCESS_BARS = {"hop_grasp_lift": 0.8, "hop_lift_throw": 0.6, "hop_open_cabinet": 0.6}


def success_rate(env_type: str, seeds: range, **kwargs) -> float:
    env = gym.make(gym_id(env_type), **kwargs)
    expert = EXPERTS[env_type]()
    successes = [run_expert_episode(env, expert, seed).success for seed in seeds]
    env.close()
    return sum(successes) / len(successes)


@pytest.mark.parametrize("env_type", sorted(EXPERTS))
def test_expert_solves_a_few_episodes(env_type):
    assert success_rate(env_type, range(100, 103)) >= 2 / 3


def test_expert_grasps_every_training_object():
    """One episode per HOP object, so a shape-specific regression (e.g. the bowl) shows here."""
    from lerobot_hop.envs.objects import TRAIN_OBJECTS

    for obj in TRAIN_OBJECTS:
        assert success_rate("hop_grasp_lift", range(1), objects=(obj.name,)) == 1.0, obj.name


@pytest.mark.slow
@pytest.mark.parametrize("env_type", sorted(EXPERTS))
def test_expert_success_rate(env_type):
    assert success_rate(env_type, range(1000, 1050)) >= SUCCESS_BARS[env_type]
