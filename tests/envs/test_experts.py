"""Scripted experts: a few fixed-seed episodes per task here, the success-rate bars in `slow`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from lerobot_hop.envs.configs import gym_id
from lerobot_hop.envs.experts import OpenCabinetExpert
from lerobot_hop.envs.record import EXPERTS, make_task_env, run_expert_episode

# DESIGN.md / issue 6: the expert must succeed this often (measured over 50 episodes in
# the slow test and in benchmarks/envs.py).
SUCCESS_BARS = {
    "hop_grasp_lift": 0.8,
    "hop_lift_throw": 0.6,
    "hop_grasp_drop": 0.95,
    "hop_grasp_pour": 0.95,
    "hop_open_cabinet": 0.6,
}


def success_rate(env_type: str, seeds: range, **kwargs) -> float:
    env = gym.make(gym_id(env_type), **kwargs)
    expert = EXPERTS[env_type]()
    successes = [run_expert_episode(env, expert, seed).success for seed in seeds]
    env.close()
    return sum(successes) / len(successes)


@pytest.mark.parametrize("env_type", sorted(EXPERTS))
def test_expert_solves_a_few_episodes_through_every_milestone(env_type):
    """The milestones lerobot-eval records (`info["metrics"]`) are stages on the way: an episode the
    expert solves has reached every one of them."""
    env = gym.make(gym_id(env_type))
    expert = EXPERTS[env_type]()
    solved = []
    for seed in range(100, 103):
        episode = run_expert_episode(env, expert, seed)
        if episode.success:
            reached = env.unwrapped.reached
            assert reached and all(reached.values()), (seed, reached)
        solved.append(episode.success)
    env.close()
    assert sum(solved) >= 2


def test_expert_grasps_every_training_object():
    """One episode per HOP object, so a shape-specific regression (e.g. the bowl) shows here."""
    from lerobot_hop.envs.objects import TRAIN_OBJECTS

    for obj in TRAIN_OBJECTS:
        assert success_rate("hop_grasp_lift", range(1), objects=(obj.name,)) == 1.0, obj.name


@pytest.mark.slow
@pytest.mark.parametrize("env_type", sorted(EXPERTS))
def test_expert_success_rate(env_type):
    assert success_rate(env_type, range(1000, 1050)) >= SUCCESS_BARS[env_type]


def test_ready_pose_faces_the_palm_down():
    """Tasks start palm down, so a top grasp needs no wrist flip (one arm branch for every demo)."""
    from lerobot_hop.envs.ik import ArmIK
    from lerobot_hop.robot import ready_qpos

    pose = ArmIK().pose(ready_qpos())
    assert pose[:3, 0] @ [0.0, 0.0, -1.0] > 0.999  # palm normal (palm-frame x) points down
    assert pose[2, 3] > 0.3


def test_a_solution_a_turn_away_is_taken_at_the_nearest_turn():
    """The roll joints span two turns: a pose's solution with one of them a whole turn (2 pi) away from
    the arm's joints is the same pose, and taken the near way the wrist does not spin on the way."""
    from lerobot_hop.envs.ik import NUM_ARM, ArmIK
    from lerobot_hop.robot import ready_qpos

    ik, q = ArmIK(), ready_qpos()
    far = q.copy()
    far[[0, 6]] += np.where(q[[0, 6]] > 0, -2 * np.pi, 2 * np.pi)  # base and wrist roll: a turn away
    np.testing.assert_allclose(ik.pose(far), ik.pose(q), atol=1e-9)
    near = ik.nearest_turn(far, q)
    np.testing.assert_allclose(near[:NUM_ARM], q[:NUM_ARM], atol=1e-9)
    at_limit, other = q.copy(), q.copy()
    at_limit[6], other[6] = 6.0, 0.5  # the near way from 6.0 (0.5 + 2 pi) is past the 6.28 limit
    assert ik.nearest_turn(other, at_limit)[6] == 0.5
    solved = ik.reach(q, ik.pose(far))
    assert np.abs(solved - q)[:NUM_ARM].max() < 0.05


def test_expert_commands_move_smoothly():
    """No command jumps: each arm joint target moves < 0.25 rad per 50 ms step, from the first step.

    A jump (e.g. a wrist turned at once to the grasp orientation) is an action no policy can infer
    from the observation before it, and it splits the demos between IK branches.
    """
    env = gym.make(gym_id("hop_grasp_lift"))
    expert = EXPERTS["hop_grasp_lift"]()
    for seed in range(3):
        episode = run_expert_episode(env, expert, seed)
        actions = np.stack([frame["action"] for frame in episode.frames])
        states = np.stack([frame["observation.state"] for frame in episode.frames])
        assert np.abs(actions[0, :7] - states[0, :7]).max() < 0.25
        assert np.abs(np.diff(actions[:, :7], axis=0)).max() < 0.25
    env.close()


def test_round_footprints_are_told_from_boxes():
    from lerobot_hop.envs.experts import footprint_is_round
    from lerobot_hop.envs.objects import object_geometry

    assert footprint_is_round(object_geometry("005_tomato_soup_can").hull_vertices)
    assert footprint_is_round(object_geometry("024_bowl").hull_vertices)
    assert not footprint_is_round(object_geometry("036_wood_block").hull_vertices)  # square: corners
    assert not footprint_is_round(object_geometry("010_potted_meat_can").hull_vertices)


def test_cabinet_hook_tolerates_arm_noise():
    """A policy is never exactly on the expert's path: with 10 mrad of arm-joint noise per step the
    hook must still catch the bar (a hook 1 mm under the bar failed most such episodes)."""
    env = make_task_env("hop_open_cabinet")
    outcomes = [run_expert_episode(env, OpenCabinetExpert(), s, action_noise=0.01).success for s in range(4)]
    env.close()
    assert all(outcomes), outcomes
