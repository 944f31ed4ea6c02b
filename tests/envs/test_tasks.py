"""The HOP tasks as gymnasium envs: API, observation contract, determinism, physics, switches."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
from gl_helpers import gl_available, requires_gl
from gymnasium.utils.env_checker import check_env
from scipy.spatial import Delaunay

from lerobot_hop.envs.configs import GYM_TASKS
from lerobot_hop.envs.experts import GraspLiftExpert
from lerobot_hop.envs.objects import HELDOUT_OBJECTS, MAX_HULL_VERTICES, TRAIN_OBJECTS, object_spec
from lerobot_hop.features import NUM_POINTS, dataset_features
from lerobot_hop.robot import NUM_JOINTS


def test_check_env(env_type, make_env):
    env = make_env(env_type, render_mode="rgb_array" if gl_available() else None)
    check_env(env, skip_render_check=not gl_available())


def test_observation_matches_dataset_features(env_type, make_env):
    obs, info = make_env(env_type).reset(seed=0)
    features = dataset_features()
    assert obs["agent_pos"].shape == features["observation.state"]["shape"] == (NUM_JOINTS,)
    assert obs["pointcloud"].shape == features["observation.pointcloud"]["shape"] == (NUM_POINTS, 3)
    assert obs["environment_state"].shape == features["observation.environment_state"]["shape"]
    assert all(v.dtype == np.float32 for v in obs.values())
    np.testing.assert_array_equal(obs["environment_state"], obs["pointcloud"].reshape(-1))
    assert info["is_success"] is False


def test_seeded_resets_are_reproducible(env_type, make_env):
    env_a, env_b = make_env(env_type), make_env(env_type)
    obs_a, _ = env_a.reset(seed=7)
    obs_b, _ = env_b.reset(seed=7)
    for key in obs_a:
        np.testing.assert_array_equal(obs_a[key], obs_b[key])
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = (obs_a["agent_pos"] + rng.normal(0, 0.05, NUM_JOINTS)).astype(np.float32)
        obs_a, reward_a, *_ = env_a.step(action)
        obs_b, reward_b, *_ = env_b.step(action)
    np.testing.assert_array_equal(obs_a["agent_pos"], obs_b["agent_pos"])
    np.testing.assert_array_equal(obs_a["pointcloud"], obs_b["pointcloud"])
    assert reward_a == reward_b
    other, _ = env_a.reset(seed=8)
    assert not np.array_equal(other["pointcloud"], env_b.reset(seed=7)[0]["pointcloud"])


@pytest.mark.parametrize("env_type", ["hop_grasp_drop", "hop_grasp_pour"])  # the paper's 0.3 rad noise
def test_a_noisy_start_never_begins_touching_the_scene(env_type, make_env):
    """The start's joint noise is drawn again while the robot touches the scene: a hand that starts
    inside the standing bottle knocks it over before the episode begins."""
    env = make_env(env_type)
    for seed in range(40):
        env.reset(seed=seed)
        assert not env.robot_touches_scene(), seed
        object_speed = np.linalg.norm(env.data.qvel[env._object_dof : env._object_dof + 6])
        assert object_speed < 0.5, seed  # at rest, not kicked by the hand


def test_point_cloud_moves_with_the_object(make_env):
    env = make_env("hop_grasp_lift")
    obs, _ = env.reset(seed=0)
    qpos = env.model.joint("object_joint").qposadr[0]
    env.data.qpos[qpos : qpos + 3] += [0.05, -0.02, 0.2]
    mujoco.mj_forward(env.model, env.data)
    moved = env.point_cloud()
    np.testing.assert_allclose(
        moved - obs["pointcloud"], np.tile([0.05, -0.02, 0.2], (NUM_POINTS, 1)), atol=1e-4
    )
    # points lie on the object: within its bounding box, spread over it
    assert np.ptp(obs["pointcloud"], axis=0).min() > 0.03


def test_cabinet_point_cloud_is_the_handle(make_env):
    env = make_env("hop_open_cabinet")
    obs, _ = env.reset(seed=0)
    distance = np.linalg.norm(obs["pointcloud"] - env.handle_position(), axis=1)
    assert distance.max() < env.config.handle_length / 2 + 0.02
    env.data.qpos[env._slide_qpos] = 0.3
    mujoco.mj_forward(env.model, env.data)
    np.testing.assert_allclose(env.point_cloud()[:, 0], obs["pointcloud"][:, 0] - 0.3, atol=1e-4)


@pytest.mark.parametrize("policy", ["zero", "hold", "random"])
def test_trivial_policies_do_not_succeed(env_type, policy, make_env):
    env = make_env(env_type)
    env.reset(seed=1)
    env.action_space.seed(1)
    hold = env.joint_positions().astype(np.float32)
    for _ in range(80):
        action = {"zero": np.zeros_like(hold), "hold": hold}.get(policy, env.action_space.sample())
        _, reward, terminated, _, info = env.step(action)
        assert np.isfinite(reward)
        assert not info["is_success"] and not terminated
    if policy == "hold":  # the hand stays up at its ready pose: it reaches nothing
        assert info["metrics"] and not any(info["metrics"].values()), info["metrics"]


def test_object_sets_and_collision_hulls(make_env):
    heldout = make_env("hop_grasp_lift", object_set="heldout")
    names = {heldout.reset(seed=s)[1]["variant"] for s in range(12)}
    assert names <= {o.name for o in HELDOUT_OBJECTS} and len(names) > 2
    assert not names & {o.name for o in TRAIN_OBJECTS}
    for name, parts in (("024_bowl", 25), ("025_mug", 1)):
        env = make_env("hop_grasp_lift", objects=(name,))
        env.reset(seed=0)
        assert len(env.object_geoms) == parts  # the bowl is decomposed so its inside stays open
        assert env.model.body_mass[env.object_body] == pytest.approx(object_spec(name).mass)
        for geom in env.object_geoms:
            # MuJoCo's maxhullvert caps each collision hull, so contact cost stays bounded
            hull_vertices = int(env.model.mesh_graph[env.model.mesh_graphadr[env.model.geom_dataid[geom]]])
            assert 4 <= hull_vertices <= MAX_HULL_VERTICES


def test_bowl_collision_keeps_its_cavity(make_env):
    """The thumb-inside rim grasp needs the bowl's inside free: no convex piece may fill it."""
    env = make_env("hop_grasp_lift", objects=("024_bowl",))
    env.reset(seed=0)
    bottom = env.object_pose()[0]
    cavity = bottom + np.array([0.0, 0.0, 0.035])
    assert not any(_in_hull(env, int(g), cavity) for g in env.object_geoms)
    # ... while the pieces together still reach the rim all round
    corners = np.concatenate([_hull_world(env, int(g)) for g in env.object_geoms])
    radius = np.linalg.norm(corners[:, :2] - bottom[:2], axis=1)
    assert radius.max() > 0.075 and np.ptp(corners[:, 2]) > 0.05


def _hull_world(env, geom: int) -> np.ndarray:
    mesh = env.model.geom_dataid[geom]
    start, count = env.model.mesh_vertadr[mesh], env.model.mesh_vertnum[mesh]
    local = env.model.mesh_vert[start : start + count]
    return local @ env.data.geom_xmat[geom].reshape(3, 3).T + env.data.geom_xpos[geom]


def _in_hull(env, geom: int, point: np.ndarray) -> bool:
    return bool(Delaunay(_hull_world(env, geom)).find_simplex(point) >= 0)


def test_disturbance_pushes_only_a_held_object(make_env):
    env = make_env("hop_grasp_lift", objects=("005_tomato_soup_can",), disturbance=True)
    expert = GraspLiftExpert()
    env.reset(seed=3)
    expert.reset(env)
    held_steps = 0
    for _ in range(150):
        held = env.is_held()  # the force for a step is decided from the state before it
        env.step(expert.act(env))
        force = env.data.xfrc_applied[env.object_body, :3]
        if held:
            held_steps += 1
            assert np.linalg.norm(force) == pytest.approx(env.object_mass * 9.81)
        else:
            assert not force.any()
    assert held_steps > 20


def test_pour_counts_only_a_bottle_tipped_into_the_bowl(make_env):
    """Grasp & pour's check on poses set by hand: the cap above the bowl's near side, the bottle tipped
    toward the opening, counts; the same cap with the bottle upright, tipped away, or the whole pose
    moved off the bowl does not."""
    env = make_env("hop_grasp_pour")
    env.reset(seed=0)
    opening = env.bowl_opening
    radial = np.array([*opening[:2], 0.0]) / np.linalg.norm(opening[:2])
    cap = opening - 0.08 * radial + [0.0, 0.0, 0.05]

    def pours(cap: np.ndarray, axis: np.ndarray) -> bool:
        axis = axis / np.linalg.norm(axis)
        side = np.cross(axis, [1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.cross(axis, [0.0, 1.0, 0.0])
        side /= np.linalg.norm(side)
        rotation = np.stack([np.cross(side, axis), side, axis], axis=1)  # columns x, y, z = axis
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, rotation.ravel())
        address = env._object_qpos
        env.data.qpos[address : address + 7] = [*(cap - rotation @ env._cap_local), *quaternion]
        mujoco.mj_forward(env.model, env.data)
        np.testing.assert_allclose(env.cap_position(), cap, atol=1e-9)
        return env._goal_terms(env.object_centre(), lifted=True)[1]

    toward = opening - cap
    assert pours(cap, toward)
    assert not pours(cap, np.array([0.0, 0.0, 1.0]))  # upright: nothing runs out
    assert not pours(cap, toward * [-1.0, -1.0, 1.0])  # tipped, but away from the bowl
    off_the_bowl = cap - 0.2 * radial
    assert not pours(off_the_bowl, opening - off_the_bowl)  # points at it from beyond its rim


@pytest.mark.parametrize("name", ["036_wood_block", "024_bowl"])  # the heaviest; the rim grasp near the table
def test_contact_physics_is_stable_during_a_grasp(make_env, name):
    """No NaNs, no object sinking into the table, no deep hand-table penetration."""
    env = make_env("hop_grasp_lift", objects=(name,))
    expert = GraspLiftExpert()
    env.reset(seed=0)
    expert.reset(env)
    table = env.model.geom("table").id
    for _ in range(120):
        env.step(expert.act(env))
        assert np.all(np.isfinite(env.data.qpos))
        assert env.object_pose()[0][2] > -0.01
        contacts = env.data.contact
        on_table = (contacts.geom1 == table) | (contacts.geom2 == table)
        assert np.all(contacts.dist[on_table] > -0.01)
    assert env.object_centre()[2] > 0.2  # it was lifted
    # MuJoCo flags divergence (bad accelerations) and contact-buffer overflow as warnings
    for warning in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_CONTACTFULL):
        assert env.data.warning[warning].number == 0


@requires_gl
def test_render_and_depth_pixels(make_env):
    env = make_env("hop_lift_throw", obs_type="pointcloud_pixels")
    obs, _ = env.reset(seed=0)
    depth = obs["pixels"]
    assert depth.shape == (128, 128, 1) and depth.dtype == np.uint8
    assert depth.std() > 5  # table, bucket and robot at different depths
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8 and frame.std() > 10


def test_render_command_offers_the_tasks():
    import draccus
    from draccus.utils import DecodingError

    from lerobot_hop.envs.render import RenderTasksConfig

    assert draccus.parse(RenderTasksConfig, args=[]).env_types == sorted(GYM_TASKS)
    choices = re.escape(str(sorted(GYM_TASKS)))
    with pytest.raises(DecodingError, match=rf"(?s)env_types.*'hop_juggle' is not one of {choices}"):
        draccus.parse(RenderTasksConfig, args=["--env_types=[hop_lift_throw,hop_juggle]"])


@requires_gl
def test_render_command_writes_a_video_and_contact_sheet(tmp_path):
    import av
    from PIL import Image

    from lerobot_hop.envs.render import main

    main(["--env_types=[hop_open_cabinet]", "--frames=3", f"--output_dir={tmp_path}"])
    with av.open(str(tmp_path / "hop_open_cabinet.mp4")) as video:
        frames = [frame.to_ndarray(format="rgb24") for frame in video.decode(video=0)]
    assert len(frames) > 20 and frames[0].shape == (256, 256, 3)
    # the drawer comes out: the rollout's last view differs from its first
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 2
    sheet = np.asarray(Image.open(tmp_path / "tasks.png"))
    assert sheet.shape[1] > 3 * 100 and sheet.std() > 10
