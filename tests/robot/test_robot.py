"""Would catch a wrong robot: kinematics, limits, mounting, servo gains, collision geometry."""

import importlib.metadata

import mujoco
import numpy as np
import pytest

from lerobot_hop.constants import ROBOT_FINGERTIPS
from lerobot_hop.robot import (
    FLANGE_SITE,
    JOINT_NAMES,
    ROBOT_KEYPOINTS,
    RobotKinematics,
    actuator_indices,
    control_substeps,
    home_qpos,
    joint_dof_indices,
    joint_limits,
    joint_qpos_indices,
    load_mujoco_model,
    load_scene_model,
    robot_body_ids,
    robot_geom_ids,
    scene_geom_ids,
    site_name,
)

# DESIGN.md §4 (xArm7 and Allegro V3 datasheet ranges), written out independently of the MJCF.
TWO_PI = 6.28319
REFERENCE_LIMITS = {
    "joint1": (-TWO_PI, TWO_PI), "joint2": (-2.059, 2.0944), "joint3": (-TWO_PI, TWO_PI),
    "joint4": (-0.19198, 3.927), "joint5": (-TWO_PI, TWO_PI), "joint6": (-1.69297, 3.14159),
    "joint7": (-TWO_PI, TWO_PI),
    **{f"{f}j0": (-0.47, 0.47) for f in ("ff", "mf", "rf")},
    **{f"{f}j1": (-0.196, 1.61) for f in ("ff", "mf", "rf")},
    **{f"{f}j2": (-0.174, 1.709) for f in ("ff", "mf", "rf")},
    **{f"{f}j3": (-0.227, 1.618) for f in ("ff", "mf", "rf")},
    "thj0": (0.263, 1.396), "thj1": (-0.105, 1.163), "thj2": (-0.189, 1.644), "thj3": (-0.162, 1.719),
}  # fmt: skip


def random_configurations(n: int, seed: int = 0) -> np.ndarray:
    limits = joint_limits()
    return np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], size=(n, len(JOINT_NAMES)))


def mujoco_keypoints(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> np.ndarray:
    data.qpos[joint_qpos_indices(model)] = q
    mujoco.mj_kinematics(model, data)
    return np.array([data.site(site_name(k)).xpos for k in ROBOT_KEYPOINTS])


def settle_scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = load_scene_model()
    data = mujoco.MjData(model)
    q0 = home_qpos()
    data.qpos[joint_qpos_indices(model)] = q0
    data.ctrl[actuator_indices(model)] = q0
    mujoco.mj_forward(model, data)
    return model, data


def test_distribution_and_plugin_shim_import():
    assert importlib.metadata.distribution("lerobot_policy_hop").metadata["Name"] == "lerobot_policy_hop"
    import lerobot_policy_hop  # noqa: F401


def test_joint_order_and_limits_match_reference():
    model = load_mujoco_model()
    assert model.nu == model.njnt == len(JOINT_NAMES) == 23
    assert [model.actuator(i).name for i in range(model.nu)] == list(JOINT_NAMES)
    np.testing.assert_allclose(joint_limits(), [REFERENCE_LIMITS[n] for n in JOINT_NAMES], atol=1e-5)
    # Servos clamp targets to the same limits.
    np.testing.assert_allclose(model.actuator_ctrlrange[actuator_indices(model)], joint_limits(), atol=1e-5)


def test_mujoco_and_pinocchio_keypoints_agree():
    model = load_mujoco_model()
    data = mujoco.MjData(model)
    kinematics = RobotKinematics()
    for q in random_configurations(25):
        np.testing.assert_allclose(kinematics.positions(q), mujoco_keypoints(model, data, q), atol=1e-6)


def test_pinocchio_jacobian_matches_finite_differences():
    kinematics = RobotKinematics()
    eps = 1e-6
    for q in random_configurations(5, seed=1):
        _, jacobians = kinematics.positions_and_jacobians(q)
        numeric = np.zeros_like(jacobians)
        for j in range(len(q)):
            dq = np.zeros_like(q)
            dq[j] = eps
            numeric[:, :, j] = (kinematics.positions(q + dq) - kinematics.positions(q - dq)) / (2 * eps)
        np.testing.assert_allclose(jacobians, numeric, atol=1e-6)


def test_hand_is_mounted_095_m_out_along_the_flange_axis():
    kinematics = RobotKinematics()
    for q in random_configurations(3, seed=2):
        flange = kinematics.frame_pose(q, FLANGE_SITE)
        palm = kinematics.frame_pose(q, "palm")
        np.testing.assert_allclose(palm[:3, 3], flange[:3, 3] + 0.095 * flange[:3, 2], atol=1e-9)


def test_home_pose_holds_under_gravity():
    model, data = settle_scene()
    start = np.array([data.site(site_name(k)).xpos for k in ROBOT_FINGERTIPS])
    for _ in range(round(10.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    end = np.array([data.site(site_name(k)).xpos for k in ROBOT_FINGERTIPS])
    assert np.linalg.norm(end - start, axis=1).max() < 2e-3


@pytest.mark.parametrize("joint", range(len(JOINT_NAMES)), ids=JOINT_NAMES)
def test_commanded_joint_step_settles_within_one_percent_in_one_second(joint):
    model, data = settle_scene()
    qi, ai = joint_qpos_indices(model)[joint], actuator_indices(model)[joint]
    high = joint_limits()[joint, 1]
    start = data.qpos[qi]
    step = 0.3 if start + 0.3 < high else -0.3
    data.ctrl[ai] = start + step
    steps_per_control = control_substeps(model)
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    # Settled: within 1% at 1 s and still there one control step later (no oscillation through it).
    assert abs(data.qpos[qi] - (start + step)) < 0.01 * abs(step)
    for _ in range(steps_per_control):
        mujoco.mj_step(model, data)
    assert abs(data.qpos[qi] - (start + step)) < 0.01 * abs(step)
    assert abs(data.qvel[joint_dof_indices(model)[joint]]) < 0.05


def test_every_moving_link_has_collision_geometry_that_touches_the_world():
    model = load_scene_model()
    robot_geoms = set(robot_geom_ids(model).tolist())
    world_geoms = scene_geom_ids(model)
    table = world_geoms["table"]
    for body in robot_body_ids(model):
        if model.body_jntnum[body] == 0 and body != model.body("link_base").id:
            continue
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        colliding = [
            g
            for g in geoms
            if (model.geom_contype[g] & model.geom_conaffinity[table])
            or (model.geom_contype[table] & model.geom_conaffinity[g])
        ]
        assert colliding, f"body {model.body(body).name} has no geometry that collides with the table"
        assert all(g in robot_geoms for g in geoms)


def test_pressing_the_hand_into_the_table_makes_contact():
    model, data = settle_scene()
    table = scene_geom_ids(model)["table"]
    robot_geoms = set(robot_geom_ids(model).tolist())
    q = home_qpos()
    q[1], q[3] = 0.6, 1.2  # shoulder forward, elbow bent: the hand goes down into the table
    data.ctrl[actuator_indices(model)] = q
    touched = False
    for _ in range(round(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        pairs = {(c.geom1, c.geom2) for c in data.contact[: data.ncon]}
        touched |= any(
            (a == table and b in robot_geoms) or (b == table and a in robot_geoms) for a, b in pairs
        )
    assert touched
    # The table stops the hand: no fingertip sinks more than 2 cm into it.
    assert min(data.site(site_name(k)).xpos[2] for k in ROBOT_FINGERTIPS) > -0.02


def test_info_command_prints_every_joint_and_offers_the_scene_cameras(capsys):
    from lerobot_hop.robot.cli import Camera, main

    model = load_scene_model()
    assert Camera.values() == [model.camera(i).name for i in range(model.ncam)]
    main([])
    out = capsys.readouterr().out
    assert "23 actuated joints" in out and all(f"  {name} " in out for name in JOINT_NAMES)
