"""The per-step optimiser, the simulator in the loop and pruning, on clips with a known answer."""

from dataclasses import replace

import numpy as np
import pytest
from retarget_motion import motion_clip, robot_motion

from lerobot_hop.retarget.attempt import ClipRetargeter, PruneConfig, RetargetConfig, prepare_clip
from lerobot_hop.retarget.mapping import HandMapping, MappingConfig, robot_hand_weights
from lerobot_hop.retarget.optimizer import KeypointObjective, OptimizerConfig
from lerobot_hop.retarget.randomize import RandomizationConfig, attempt_seed
from lerobot_hop.retarget.sim import SimConfig
from lerobot_hop.robot import Box, home_qpos

# Known-answer clips are made at 20 Hz from robot motion that starts at the home pose: replay them at
# their own speed, from initial states around that pose (already the answer's branch, so the first
# frame is solved freely), with the mapping whose targets are then exactly the robot's keypoints
# (see retarget_motion).
ROBOT_HAND = MappingConfig(fingertips="robot_hand", weights=robot_hand_weights(), forearm_weight=0.0)
CONFIG = RetargetConfig(
    time_scale=1.0,
    mapping=ROBOT_HAND,
    randomization=RandomizationConfig(init_pose="home"),
    optimizer=OptimizerConfig(init_smoothness=0.0),
)


def run_attempts(clip, config=CONFIG, n=1, seed=0):
    retargeter = ClipRetargeter(prepare_clip(clip, config), config)
    return [retargeter.run(retargeter.setup(attempt_seed(seed, 0, a))) for a in range(n)]


def jerk(states: np.ndarray) -> float:
    return float(np.abs(np.diff(states, n=3, axis=0)).mean())


def test_gradient_matches_finite_differences():
    mapping = HandMapping()
    objective = KeypointObjective(mapping.robot_keypoints, mapping.weights)
    q = home_qpos() + np.random.default_rng(0).normal(0, 0.1, 23)
    targets = objective.positions(home_qpos()) + 0.01
    _, grad = objective.value_and_grad(q, targets)
    eye = np.eye(23) * 1e-6
    numeric = [
        (objective.value_and_grad(q + e, targets)[0] - objective.value_and_grad(q - e, targets)[0]) / 2e-6
        for e in eye
    ]
    np.testing.assert_allclose(grad, numeric, atol=1e-7)


def test_tracks_reachable_motion_within_a_centimetre():
    (result,) = run_attempts(motion_clip(robot_motion(60)))
    assert result.metrics["kept"], result.metrics
    errors = result.errors  # every fingertip at every step, simulated robot vs targets
    assert np.median(errors) < 0.01 and np.percentile(errors, 95) < 0.02, (
        np.median(errors),
        np.percentile(errors, 95),
    )


def test_smoothness_term_lowers_jerk():
    clip = motion_clip(robot_motion(60), keypoint_noise=0.001, seed=3)
    raw = replace(CONFIG, mapping=replace(ROBOT_HAND, smoothing=0.0))  # let the keypoint noise through
    jerks = {}
    for lam in (0.0, OptimizerConfig().smoothness):
        optimizer = replace(raw.optimizer, smoothness=lam)
        config = replace(raw, optimizer=optimizer, prune=PruneConfig(max_error=1.0))
        (result,) = run_attempts(clip, config)
        jerks[lam] = jerk(result.states)
    assert jerks[OptimizerConfig().smoothness] < 0.7 * jerks[0.0], jerks


def test_hand_leaving_the_workspace_is_pruned():
    (result,) = run_attempts(motion_clip(robot_motion(40), drift=(0.8, 0.0, 0.4)))
    assert result.metrics["reason"] == "tracking" and not result.metrics["kept"]
    assert result.metrics["fail_step"] > 5  # it started in reach and was tracked until it left
    assert result.states is None  # pruned attempts carry metrics only


def test_table_collision_is_detected_and_pruned():
    q = robot_motion(40)
    clip = motion_clip(q, drift=(0.0, 0.0, -0.14))  # fingertips end ~4 cm below the table top
    config = replace(
        CONFIG, table_clearance=-1.0, palm_clearance=-1.0
    )  # do not lift targets out of the table
    (result,) = run_attempts(clip, config)
    assert result.metrics["reason"].startswith("contact:") and "table" in result.metrics["reason"]
    assert result.metrics["fail_step"] > 5
    # The same motion above the table is kept: the contact, not the motion, pruned it.
    (above,) = run_attempts(motion_clip(q), config)
    assert above.metrics["kept"], above.metrics


def test_wall_contact_is_pruned():
    wall = Box(center=(0.45, 0.1, 0.25), half_size=(0.2, 0.01, 0.3))  # across the hand's path
    config = replace(CONFIG, sim=SimConfig(walls=(wall,)))
    (result,) = run_attempts(motion_clip(robot_motion(40)), config)
    assert result.metrics["reason"] == "contact:wall_0"


@pytest.mark.parametrize("early_stop", [True, False])
def test_every_attempt_records_metrics(early_stop):
    config = replace(CONFIG, prune=PruneConfig(early_stop=early_stop))
    results = run_attempts(motion_clip(robot_motion(30), offset=(0.9, 0.0, 0.3)), config, n=2)
    for r in results:
        m = r.metrics
        assert {"seed", "reason", "fail_step", "max_error", "table_x", "placement_yaw"} <= set(m)
        assert m["steps_simulated"] == (m["fail_step"] + 1 if early_stop else m["num_frames"])
    assert results[0].metrics["seed"] != results[1].metrics["seed"]


def arm_statistics(config: RetargetConfig) -> tuple[float, float]:
    """Over synthetic clips' kept attempts: the largest first-frame arm move away from the initial
    state (rad), and the share of frames with an arm joint within 0.1 rad of a limit."""
    from lerobot_hop.retarget.clips import ClipRef
    from lerobot_hop.robot import joint_limits

    lo, hi = joint_limits()[:7].T
    first_moves, frames = [], []
    for index in range(4):
        retargeter = ClipRetargeter(prepare_clip(ClipRef("synthetic", index, "0").load(), config), config)
        for attempt in range(4):
            setup = retargeter.setup(attempt_seed(0, index, attempt))
            arm = retargeter.run(setup).states
            if arm is not None:
                first_moves.append(np.abs(arm[0, :7] - setup.q_init[:7]).max())
                frames.append(((arm[:, :7] - lo < 0.1) | (hi - arm[:, :7] < 0.1)).any(axis=1))
    assert len(frames) >= 8, "most attempts on the synthetic clips are kept"
    return max(first_moves), float(np.concatenate(frames).mean())


def test_the_first_frame_stays_in_the_initial_states_branch():
    # the corpus's arm must work where the tasks' does: the free first-frame solve from `home` jumped
    # up to 6.4 rad into other inverse-kinematics branches, 12 % of its frames near a joint limit
    first_move, near_limits = arm_statistics(RetargetConfig())
    assert first_move < 3.0
    assert near_limits < 0.05
