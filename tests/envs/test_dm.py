"""The dm_control face: dm_env's own contract tests, shared state with the task, the viewer's physics."""

from __future__ import annotations

import unittest

import numpy as np
import pytest
from dm_env import StepType, test_utils
from gl_helpers import requires_gl

from lerobot_hop.envs import dm


class TestGraspLiftDmEnvContract(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's EnvironmentTestMixin: reset/step/spec invariants under random valid actions."""

    def make_object_under_test(self):
        return dm.load("grasp_lift", seed=0, episode_length=5)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for _ in range(12):
            yield rng.uniform(spec.minimum, spec.maximum).astype(spec.dtype)


@pytest.mark.parametrize("task", sorted(dm.TASKS))
def test_episodes_truncate_at_the_episode_length_and_match_the_gym_task(task):
    env = dm.load(task, seed=3, episode_length=4)
    first = env.reset()
    assert first.step_type is StepType.FIRST
    steps = [env.step(first.observation["agent_pos"]) for _ in range(4)]
    assert [s.step_type for s in steps] == [StepType.MID] * 3 + [StepType.LAST]
    assert steps[-1].discount == 1.0  # truncated, not terminated
    np.testing.assert_allclose(steps[-1].observation["agent_pos"], env.task.joint_positions(), atol=0.11)
    assert env.step(first.observation["agent_pos"]).step_type is StepType.FIRST  # LAST -> reset


def test_physics_is_the_tasks_live_state():
    env = dm.load("grasp_lift", seed=1, episode_length=10)
    time_step = env.reset()
    env.step(time_step.observation["agent_pos"] + 0.05 * np.ones(23, np.float32))
    np.testing.assert_array_equal(env.physics.data.qpos, env.task.data.qpos)
    assert env.physics.data.time == pytest.approx(env.task.data.time) and env.task.data.time > 0


@requires_gl
def test_physics_renders_the_task_camera():
    env = dm.load("open_cabinet", seed=0)
    env.reset()
    frame = env.physics.render(48, 64, camera_id="task_view")
    assert frame.shape == (48, 64, 3) and frame.std() > 5  # a scene, not a blank frame


def test_unknown_task_names_the_choices():
    with pytest.raises(ValueError, match="grasp_lift"):
        dm.load("pour")
