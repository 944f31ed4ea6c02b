"""Interaction fidelity: the contact measure on a hand-built case with a known answer, the contact
term and contact pruning on a real clip, and the two Eq. 1 solvers against each other."""

from dataclasses import replace

import numpy as np
import pytest
from retarget_motion import motion_clip, robot_motion

from lerobot_hop.datasets.synthetic import generate_clip
from lerobot_hop.retarget.attempt import ClipRetargeter, PruneConfig, RetargetConfig, prepare_clip
from lerobot_hop.retarget.contact import (
    FINGERS,
    HUMAN_TIPS,
    ROBOT_TIPS,
    ContactConfig,
    ContactTrace,
    SurfaceDistance,
    contact_metrics,
)
from lerobot_hop.retarget.mapping import HandMapping, MappingConfig, robot_hand_weights
from lerobot_hop.retarget.optimizer import (
    Eq1Solver,
    KeypointJacobian,
    KeypointObjective,
    OptimizerConfig,
    make_optimizer,
)
from lerobot_hop.retarget.randomize import attempt_seed
from lerobot_hop.retarget.sim import RetargetScene, SimConfig
from lerobot_hop.robot import SceneConfig, home_qpos

INDEX = FINGERS.index("index")
HALF = 0.03  # the test box's half size


def box_surface(half: float = HALF, step: float = 0.002) -> np.ndarray:
    """Points on a cube's faces, `step` apart."""
    grid = np.arange(-half, half + 1e-9, step)
    u, v = (a.ravel() for a in np.meshgrid(grid, grid))
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            face = np.zeros((len(u), 3))
            face[:, axis] = sign * half
            face[:, (axis + 1) % 3], face[:, (axis + 2) % 3] = u, v
            faces.append(face)
    return np.concatenate(faces)


@pytest.fixture(scope="module")
def scene():
    corners = np.array([[x, y, z] for x in (-HALF, HALF) for y in (-HALF, HALF) for z in (-HALF, HALF)])
    scene = RetargetScene(corners, ("ff_tip",), SceneConfig(), SimConfig(), ROBOT_TIPS)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 1.0]
    scene.reset(home_qpos(), (0.65, 0.0), 0.0, far)
    return scene


def box_facing_the_index_tip(scene, gap: float) -> np.ndarray:
    """World pose of the box whose -x face is perpendicular to the index fingertip's axis, `gap`
    beyond its tip site (the capsule's end is 6 mm beyond the site)."""
    site = scene.model.site("kp_ff_tip").id
    axis = scene.data.site_xmat[site].reshape(3, 3)[:, 2]
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(axis, helper)
    y /= np.linalg.norm(y)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([axis, y, np.cross(axis, y)])
    pose[:3, 3] = scene.data.site_xpos[site] + axis * (gap + HALF)
    return pose


@pytest.mark.parametrize(
    ("case", "gap", "preserved", "depth"),
    [
        ("touches exactly", 0.006, 1.0, 0.0),
        ("hovers 2 cm off", 0.026, 0.0, 0.0),
        ("penetrates", 0.001, 1.0, 0.005),
    ],
)
def test_contact_metrics_known_answers(scene, case, gap, preserved, depth):
    pose = box_facing_the_index_tip(scene, gap)
    scene.reset(home_qpos(), (0.65, 0.0), 0.0, pose)
    frames = 5
    poses = np.repeat(pose[None], frames, 0)
    robot = np.repeat(scene.tip_positions[None], frames, 0)
    penetration = np.repeat(scene.tip_penetration()[None], frames, 0)
    axis = pose[:3, 0]
    human = robot + 1.0  # every other human finger far from the object: no contact frames
    human[:, INDEX] = robot[:, INDEX] + axis * (gap - 0.008)  # the human index 8 mm off the face
    trace = ContactTrace.measure(SurfaceDistance(box_surface()), human, robot, poses, penetration)
    m = contact_metrics(trace, ContactConfig())
    assert m["contact_frames"] == m["contact_frames_index"] == frames, case
    assert m["contact_preserved"] == m["contact_preserved_index"] == preserved, case
    assert m["contact_preserved_thumb"] is None and m["contact_frames_thumb"] == 0
    assert m["contact_distance_median_m"] == pytest.approx(gap, abs=5e-4), case
    assert m["penetration_p95_m"] == pytest.approx(depth, abs=3e-4), case
    np.testing.assert_allclose(trace.tip_error[:, INDEX], abs(gap - 0.008), atol=1e-9)
    # the stored form round-trips
    again = ContactTrace.from_arrays(trace.arrays())
    assert contact_metrics(again, ContactConfig())["contact_preserved"] == preserved


def test_contact_term_keeps_the_human_contacts_and_pruning_drops_lost_ones():
    clip = prepare_clip(generate_clip(0, 1), RetargetConfig())  # a precision grasp, ~250 contact frames
    loose = PruneConfig(max_error=1.0, max_hand_error=1.0, min_contact_preserved=0.8)
    robot_hand = RetargetConfig(
        mapping=MappingConfig(fingertips="robot_hand", weights=robot_hand_weights(), forearm_weight=0.0),
        contact=ContactConfig(target_offset=None),
        prune=loose,
    )
    results = {}
    for name, config in {"default": replace(RetargetConfig(), prune=loose), "robot_hand": robot_hand}.items():
        retargeter = ClipRetargeter(clip, config)
        results[name] = retargeter.run(retargeter.setup(attempt_seed(0, 1, 0))).metrics
    default, lost = results["default"], results["robot_hand"]
    assert default["contact_frames"] > 200
    assert default["kept"] and default["contact_preserved"] > 0.95, default
    assert default["penetration_p95_m"] < 0.002 and default["tip_error_mean_m"] < 0.01, default
    assert lost["reason"] == "contact_lost" and lost["contact_preserved"] < 0.8, lost
    # pruned at the step from which 80 % of the clip's human contact frames can no longer be kept
    assert lost["steps_simulated"] == lost["fail_step"] + 1 < lost["num_frames"]


def test_keypoint_jacobian_matches_pinocchio_and_finite_differences():
    mapping = HandMapping()
    kinematics = KeypointJacobian(mapping.robot_keypoints)
    reference = KeypointObjective(mapping.robot_keypoints, mapping.weights)
    q = home_qpos() + np.random.default_rng(1).normal(0, 0.2, 23)
    positions, jacobian = (x.copy() for x in kinematics(q))
    np.testing.assert_allclose(positions, reference.positions(q), atol=1e-12)
    numeric = np.stack(
        [(kinematics.positions(q + e) - kinematics.positions(q - e)) / 2e-6 for e in np.eye(23) * 1e-6], -1
    )
    np.testing.assert_allclose(jacobian, numeric, atol=1e-7)


def test_levenberg_marquardt_reaches_nlopts_objective_with_fewer_evaluations():
    clip = prepare_clip(
        motion_clip(robot_motion(40, noise=0.01, seed=2), keypoint_noise=0.002), RetargetConfig()
    )
    retargeter = ClipRetargeter(clip, RetargetConfig())
    keypoints, weights = retargeter.mapping.robot_keypoints, retargeter.mapping.weights
    solvers = {s: make_optimizer(keypoints, weights, OptimizerConfig(solver=s)) for s in ("lm", "nlopt")}
    assert all(isinstance(solver, Eq1Solver) for solver in solvers.values())
    objective = KeypointObjective(keypoints, weights)
    q = solvers["nlopt"].solve(retargeter.targets[0], home_qpos(), home_qpos(), smoothness=0.0, initial=True)
    totals, ratios, evals = dict.fromkeys(solvers, 0.0), [], dict.fromkeys(solvers, 0)
    for target in retargeter.targets[1:]:
        values = {}
        for name, solver in solvers.items():
            before = solver.evaluations
            a = solver.solve(target, q, q)
            evals[name] += solver.evaluations - before
            values[name] = objective.value_and_grad(a, target)[0] + 1e-3 * float((a - q) @ (a - q))
            totals[name] += values[name]
            if name == "nlopt":
                q_next = a
        ratios.append(values["lm"] / values["nlopt"])
        q = q_next
    assert totals["lm"] <= totals["nlopt"] * (1 + 1e-5) and max(ratios) < 1.01, (totals, max(ratios))
    assert evals["lm"] * 4 < evals["nlopt"], evals


def test_fingertip_mapping_puts_robot_tips_on_human_tips_and_the_hand_back():
    keypoints = generate_clip(0, 1).keypoints
    mapping = HandMapping(MappingConfig(smoothing=0.0))
    anchored = HandMapping(MappingConfig(fingertips="robot_hand", smoothing=0.0, forearm_weight=0.0))
    targets, knuckle_anchored = mapping.targets(keypoints), anchored.targets(keypoints)
    tips = mapping.tip_columns
    np.testing.assert_allclose(targets[:, tips], keypoints[:, list(HUMAN_TIPS)])
    # the rest of the hand is the knuckle-anchored robot hand, moved by one vector per frame:
    # the one that brings its fingertips' centroid onto the human's
    shift = (keypoints[:, list(HUMAN_TIPS)] - knuckle_anchored[:, tips]).mean(axis=1)
    hand = [c for c in range(len(anchored.robot_keypoints)) if c not in tips]
    np.testing.assert_allclose(targets[:, hand], knuckle_anchored[:, hand] + shift[:, None], atol=1e-12)
    assert np.linalg.norm(shift, axis=1).mean() > 0.01  # the bigger robot hand does sit back
    wrist = mapping.robot_keypoints.index("wrist")
    np.testing.assert_allclose(targets[:, -1], targets[:, wrist] + [0.0, 0.0, MappingConfig().forearm_height])
