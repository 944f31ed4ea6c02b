"""Depth images in the retargeting export: the camera matches the tasks' depth camera relative to the
table, jitters per attempt within its range, the images round-trip through the dataset exactly,
match an independent render of the recorded state, and a depth corpus trains and is viewable."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd
import pytest
from gl_helpers import requires_gl

from lerobot_hop.datasets.export import ATTEMPTS_FILE, load_provenance
from lerobot_hop.envs.base import encode_depth, look_at
from lerobot_hop.features import DEPTH_IMAGE, POINTCLOUD, STATE
from lerobot_hop.retarget.attempt import RetargetConfig, farthest_points, prepare_clip
from lerobot_hop.retarget.clips import ClipsConfig
from lerobot_hop.retarget.depth import DepthCameraConfig, sample_camera, table_camera
from lerobot_hop.retarget.results import load_result
from lerobot_hop.retarget.run import EXIT_OK, RetargetJobConfig, run
from lerobot_hop.retarget.sim import DEPTH_CAMERA, RetargetScene, SimConfig
from lerobot_hop.robot import SceneConfig, joint_qpos_indices, scene_spec

REPO_ID = "local/hop_depth_test"
FAR_AWAY = np.eye(4)
FAR_AWAY[:3, 3] = [0.0, 0.0, -40.0]  # an object pose out of every view


def _yaw(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _scene() -> RetargetScene:
    cube = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (0.0, 0.08)])
    return RetargetScene(cube, (), SceneConfig(), SimConfig())


@pytest.fixture(scope="module")
def task_env():
    from lerobot_hop.envs.configs import GraspLiftConfig
    from lerobot_hop.envs.grasp_lift import GraspLiftEnv

    env = GraspLiftEnv(GraspLiftConfig(obs_type="pointcloud_pixels"))
    env.reset(seed=0)
    yield env
    env.close()


@requires_gl
def test_camera_is_the_task_camera_carried_with_the_table(task_env):
    model, data = task_env.model, task_env.data
    cam = model.camera("task_view").id
    env_pose = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3), model.cam_fovy[cam]
    scene = _scene()
    q = task_env.joint_positions()
    for table_xy, yaw in (((0.65, 0.0), 0.0), ((0.69, -0.04), 0.08)):
        scene.reset(q, table_xy, yaw, FAR_AWAY)
        scene.depth_images(q[None], FAR_AWAY[None], table_camera(table_xy, yaw))  # places the camera
        cam = scene.model.camera(DEPTH_CAMERA).id
        position, frame = scene.data.cam_xpos[cam], scene.data.cam_xmat[cam].reshape(3, 3)
        rotation = _yaw(yaw)
        # expressed in its table's frame, the camera is the task's in the task's table frame
        centre = np.array([*table_xy, 0.0])
        np.testing.assert_allclose(
            rotation.T @ (position - centre), env_pose[0] - [0.65, 0.0, 0.0], atol=1e-9
        )
        np.testing.assert_allclose(rotation.T @ frame, env_pose[1], atol=1e-9)
        assert scene.model.cam_fovy[cam] == pytest.approx(env_pose[2])
        table = scene.data.geom_xmat[scene.model.geom("table").id].reshape(3, 3)
        np.testing.assert_allclose(table, rotation, atol=1e-12)  # the table turns as the camera does
    scene.close()


def test_camera_jitter_stays_in_its_range_and_follows_the_seed():
    config = DepthCameraConfig()
    nominal = table_camera((0.7, 0.02), 0.05)
    cameras = [sample_camera(seed, (0.7, 0.02), 0.05, 0.0, config) for seed in range(200)]
    offsets = np.array([c.position - nominal.position for c in cameras])
    targets = np.array([c.target - nominal.target for c in cameras])
    fovy = np.array([c.fovy - nominal.fovy for c in cameras])
    assert np.abs(offsets).max() <= config.position and np.abs(offsets).max() > 0.9 * config.position
    assert np.abs(targets).max() <= config.target and np.abs(fovy).max() <= config.fovy
    assert np.abs(fovy).max() > 0.9 * config.fovy
    again = sample_camera(7, (0.7, 0.02), 0.05, 0.0, config)
    assert again.metrics() == cameras[7].metrics() != cameras[8].metrics()


@requires_gl
def test_depth_matches_the_task_envs_depth_image(task_env):
    """The same robot state seen by the env's `pixels` and by the retargeting scene's camera."""
    env = task_env
    env.data.qpos[env._object_qpos : env._object_qpos + 3] = [0.0, 0.0, -40.0]
    mujoco.mj_forward(env.model, env.data)
    pixels = env._observation()["pixels"][..., 0]
    scene = _scene()
    scene.reset(env.joint_positions(), (0.65, 0.0), 0.0, FAR_AWAY)
    (image,) = scene.depth_images(env.joint_positions()[None], FAR_AWAY[None], table_camera((0.65, 0.0), 0.0))
    scene.close()
    assert image.dtype == np.uint8 and image.shape == pixels.shape == (128, 128)
    assert len(np.unique(image)) > 20  # robot, table and floor at many depths
    np.testing.assert_array_equal(image, pixels)


@pytest.fixture(scope="module")
def depth_job(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("depth_job")
    config = RetargetJobConfig(
        clips=ClipsConfig(num=1),
        attempts=2,
        chunk_size=2,
        workers=1,
        repo_id=REPO_ID,
        output_dir=str(out),
        retarget=RetargetConfig(depth=True),
    )
    assert run(config) == EXIT_OK
    return out


@requires_gl
def test_depth_corpus_reloads_exactly_with_state_indexing_and_camera_provenance(depth_job):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = depth_job / "dataset"
    window = [i / 20 for i in range(-15, 1)]
    ds = LeRobotDataset(REPO_ID, root=root, delta_timestamps={STATE: window, DEPTH_IMAGE: window})
    assert ds.meta.features[DEPTH_IMAGE]["shape"] == (128, 128, 1)
    provenance = load_provenance(root)
    assert ds.num_episodes == len(provenance) > 0
    first = provenance.iloc[0]
    (path,) = (depth_job / "work/results").glob("clip000000_*.npz")
    attempt = dict(load_result(path).kept)[int(first.attempt)]
    assert attempt.depth.shape == (len(attempt.states), 128, 128) and attempt.depth.dtype == np.uint8
    last = int(ds.meta.episodes[0]["dataset_to_index"]) - 1
    item = ds[last]
    assert item[DEPTH_IMAGE].shape == (16, 1, 128, 128) and item[STATE].shape == (16, 23)
    # frame j holds the depth of state j: lossless PNG, level / 255 as LeRobot reads any image
    np.testing.assert_array_equal(item[DEPTH_IMAGE][:, 0].numpy() * 255, attempt.depth[last - 15 : last + 1])
    np.testing.assert_allclose(item[STATE].numpy(), attempt.states[last - 15 : last + 1], atol=1e-6)
    # the camera of each episode is in its provenance, within the jitter of its table's camera
    nominal = table_camera((first.table_x, first.table_y), first.table_yaw)
    offset = np.array([first.camera_x, first.camera_y, first.camera_z]) - nominal.position
    assert 0 < np.abs(offset).max() <= DepthCameraConfig().position
    assert abs(first.camera_fovy - nominal.fovy) <= DepthCameraConfig().fovy
    attempts = pd.read_parquet(root / ATTEMPTS_FILE)
    assert attempts.loc[attempts.kept, "camera_fovy"].notna().all()


@requires_gl
def test_exported_depth_matches_an_independent_render(depth_job):
    """A scene built here from the provenance alone: table, camera, the object pose fitted to the
    frame's point cloud (Kabsch), the robot at the frame's state."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_hop.datasets.synthetic import generate_clip

    root = depth_job / "dataset"
    ds = LeRobotDataset(REPO_ID, root=root)
    info = load_provenance(root).iloc[0]
    clip = prepare_clip(generate_clip(0, 0), RetargetConfig())
    local = clip.object_points[farthest_points(clip.object_points, 100)]
    spec = scene_spec(SceneConfig(table_center_xy=(info.table_x, info.table_y), table_yaw=info.table_yaw))
    spec.geom("table_base").quat = spec.geom("table").quat  # retargeting turns the table's leg too
    mesh = spec.add_mesh(name="hull")
    mesh.uservert = np.asarray(clip.object_vertices, dtype=np.float32).reshape(-1)
    mesh.maxhullvert = SimConfig().hull_vertices
    body = spec.worldbody.add_body(name="obj")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="hull", contype=0, conaffinity=0)
    position = np.array([info.camera_x, info.camera_y, info.camera_z])
    target = np.array([info.camera_target_x, info.camera_target_y, info.camera_target_z])
    spec.worldbody.add_camera(
        name="cam", pos=position, xyaxes=look_at(position, target), fovy=info.camera_fovy
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, 128, 128)
    renderer.enable_depth_rendering()
    mismatched = []
    try:
        episode = ds.meta.episodes[0]
        for frame in (episode["dataset_from_index"], episode["dataset_to_index"] - 1):
            item = ds[frame]
            cloud = item[POINTCLOUD].numpy().astype(np.float64)
            u, _, vt = np.linalg.svd((cloud - cloud.mean(0)).T @ (local - local.mean(0)))
            rotation = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
            model.body_pos[body.id] = cloud.mean(0) - rotation @ local.mean(0)
            mujoco.mju_mat2Quat(model.body_quat[body.id], rotation.ravel())
            data.qpos[joint_qpos_indices(model)] = item[STATE].numpy()
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="cam")
            expected = encode_depth(renderer.render())
            stored = np.rint(item[DEPTH_IMAGE][0].numpy() * 255).astype(int)
            assert len(np.unique(stored)) > 20
            mismatched.append(np.mean(np.abs(stored - expected) > 1))
    finally:
        renderer.close()
    assert max(mismatched) < 0.002  # float32 states and a refitted pose move a few edge pixels


def _lerobot(tool: str, *args: str, timeout: int = 240) -> subprocess.CompletedProcess:
    command = [str(Path(sys.executable).with_name(tool)), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


@requires_gl
def test_lerobot_train_pretrains_the_depth_cnn_on_the_corpus(depth_job, tmp_path):
    out = tmp_path / "train"
    result = _lerobot(
        "lerobot-train",
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={depth_job / 'dataset'}",
        "--policy.type=hop",
        "--policy.object_observation=depth",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--steps=2",
        "--save_freq=2",
        "--batch_size=2",
        "--num_workers=0",
        "--log_freq=1",
        f"--output_dir={out}",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "step:2" in result.stdout + result.stderr
    from safetensors import safe_open

    model = out / "checkpoints/last/pretrained_model"
    config = json.loads((model / "config.json").read_text())
    assert config["object_observation"] == "depth"
    assert config["input_features"][DEPTH_IMAGE]["shape"] == [1, 128, 128]
    with safe_open(model / "model.safetensors", "pt") as weights:
        first_conv = weights.get_tensor("model.object_encoder.conv.0.weight")
    assert first_conv.shape[1] == 1


def test_object_observation_picks_the_encoder_input():
    from lerobot.configs import FeatureType, PolicyFeature

    from lerobot_hop.policies.hop.configuration_hop import OBS_POINTCLOUD, HOPConfig

    features = {
        STATE: PolicyFeature(FeatureType.STATE, (23,)),
        OBS_POINTCLOUD: PolicyFeature(FeatureType.STATE, (100, 3)),
        DEPTH_IMAGE: PolicyFeature(FeatureType.VISUAL, (1, 128, 128)),
    }
    picks = {}
    for choice in ("auto", "pointcloud", "depth"):
        config = HOPConfig(object_observation=choice)
        config.input_features = features
        picks[choice] = config.object_feature_key
    assert picks == {"auto": OBS_POINTCLOUD, "pointcloud": OBS_POINTCLOUD, "depth": DEPTH_IMAGE}
    config = HOPConfig(object_observation="pointcloud")
    config.input_features = {k: v for k, v in features.items() if k != OBS_POINTCLOUD}
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (23,))}
    with pytest.raises(ValueError, match=r"needs 'observation\.pointcloud'"):
        config.validate_features()
    with pytest.raises(ValueError, match="object_observation"):
        HOPConfig(object_observation="rgb")


@requires_gl
def test_lerobot_dataset_viz_and_the_contact_sheet_show_the_depth(depth_job, tmp_path, monkeypatch):
    result = _lerobot(
        "lerobot-dataset-viz",
        f"--repo-id={REPO_ID}",
        f"--root={depth_job / 'dataset'}",
        "--episode-index=0",
        "--save=1",
        f"--output-dir={tmp_path}",
        "--num-workers=0",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (recording,) = tmp_path.glob("*.rrd")
    assert DEPTH_IMAGE.encode() in recording.read_bytes()

    from lerobot_hop.retarget import render

    sheets = []
    monkeypatch.setattr(render, "contact_sheet", lambda rows, path, instants: sheets.append(rows))
    monkeypatch.setattr(
        render,
        "render_episode",
        lambda states, points, scene: [np.zeros((16, 16, 3), np.uint8)] * len(states),
    )
    render.main(
        [f"--dataset_root={depth_job / 'dataset'}", "--episodes=[0]", f"--output_dir={tmp_path / 'views'}"]
    )
    (rows,) = sheets
    label, depth = list(rows.items())[1]
    assert "depth" in label and len(depth) == len(next(iter(rows.values())))
    stored = render.open_dataset(depth_job / "dataset")[0][DEPTH_IMAGE][0].numpy()
    assert depth[0].dtype == np.uint8 and depth[0].shape == (128, 128, 3)
    np.testing.assert_array_equal(depth[0][..., 1], np.rint(stored * 255))


def test_fingerprint_ignores_the_camera_while_depth_is_off():
    base = RetargetJobConfig()
    moved = replace(base, retarget=replace(base.retarget, camera=DepthCameraConfig(fovy=5.0)))
    assert base.fingerprint() == moved.fingerprint()
    assert "depth" not in base.fingerprint()["retarget"]
    on = replace(base, retarget=replace(base.retarget, depth=True))
    assert on.fingerprint()["retarget"]["camera"] == {"position": 0.02, "target": 0.02, "fovy": 2.0}
    assert (
        on.fingerprint()
        != replace(on, retarget=replace(on.retarget, camera=DepthCameraConfig(fovy=5.0))).fingerprint()
    )
