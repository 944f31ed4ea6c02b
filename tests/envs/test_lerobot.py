"""LeRobot integration: env types, vectorised envs, `lerobot-eval` end to end, demo recording."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import draccus
import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gl_helpers import requires_gl
from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors
from lerobot.envs.utils import env_to_policy_features, preprocess_observation
from packaging.version import Version

import lerobot_hop  # noqa: F401  (registers the env types)
from lerobot_hop.envs.configs import GYM_TASKS
from lerobot_hop.envs.experts import OpenCabinetExpert
from lerobot_hop.envs.record import make_task_env, run_expert_episode
from lerobot_hop.experiment.ledger import episodes
from lerobot_hop.features import ACTION, DEPTH_IMAGE, ENVIRONMENT_STATE, STATE, dataset_features
from lerobot_hop.robot import NUM_JOINTS

ENV_TYPES = sorted(GYM_TASKS)
LEROBOT_EVAL = Path(sys.executable).with_name("lerobot-eval")


# one option of each task, set to a non-default value from the command line
OPTION_FLAGS = {
    "hop_grasp_lift": ("success_radius", "0.07", 0.07),
    "hop_lift_throw": ("bucket_radius", "0.1", 0.1),
    "hop_grasp_drop": ("base_size", "[0.1,0.1,0.05]", (0.1, 0.1, 0.05)),
    "hop_grasp_pour": ("pour_angle", "0.5", 0.5),
    "hop_open_cabinet": ("travel", "0.3", 0.3),
}


@dataclasses.dataclass
class EnvFlags:
    env: EnvConfig


@pytest.mark.parametrize("env_type", ENV_TYPES)
def test_every_task_option_is_an_env_flag_that_reaches_the_env(env_type):
    config = make_env_config(env_type)
    options = {f.name for f in dataclasses.fields(config.task_options)}
    assert options <= {f.name for f in dataclasses.fields(config)}
    assert options <= set(config.gym_kwargs)
    name, flag, value = OPTION_FLAGS[env_type]
    parsed = draccus.parse(EnvFlags, args=[f"--env.type={env_type}", f"--env.{name}={flag}"]).env
    env = gym.make(parsed.gym_id, **parsed.gym_kwargs)
    try:
        assert getattr(env.unwrapped.config, name) == value
    finally:
        env.close()


@pytest.mark.parametrize("env_type", ENV_TYPES)
def test_env_config_features_match_the_dataset(env_type):
    config = make_env_config(env_type)
    assert config.fps == 20 and config.episode_length == 600
    policy_features = env_to_policy_features(config)
    expected = dataset_features()
    assert set(policy_features) == set(expected)
    for key, feature in policy_features.items():
        assert tuple(feature.shape) == tuple(expected[key]["shape"]), key
    assert policy_features[ENVIRONMENT_STATE].type is FeatureType.ENV


def policy_observation(vec, config, obs) -> dict:
    """An env batch as lerobot-eval hands it to a policy: LeRobot >= 0.7's vector envs already use
    LeRobot keys (canonical observations), 0.6's are mapped by preprocess_observation; then the env
    processors."""
    if vec.metadata.get("canonical_observations"):
        from lerobot.envs.utils import prepare_canonical_observation

        batch = prepare_canonical_observation(obs)
    else:
        batch = preprocess_observation(obs)
    env_preprocessor, _ = make_env_pre_post_processors(config, None)
    return {key: value for key, value in env_preprocessor(batch).items() if key.startswith("observation.")}


@pytest.mark.parametrize("env_type", ENV_TYPES)
def test_vectorised_env_observations_reach_policy_keys(env_type):
    config = make_env_config(env_type, episode_length=3)
    vec = next(iter(make_env(config, n_envs=2).values()))[0]
    obs, _ = vec.reset(seed=[0, 1])
    batch = policy_observation(vec, config, obs)
    features = dataset_features()
    assert set(batch) == set(features) - {ACTION}  # camera frames (videos only) dropped
    for key in set(features) - {ACTION}:
        assert tuple(batch[key].shape) == (2, *features[key]["shape"])
    assert vec.call("_max_episode_steps") == (3, 3)
    for _ in range(3):
        obs, _, terminated, truncated, _ = vec.step(batch[STATE].numpy())
    assert truncated.all() and not terminated.any()
    vec.close()


@requires_gl
@pytest.mark.parametrize("channels", [1, 3])
def test_depth_observations_reach_the_policy_as_the_corpus_stores_them(channels):
    """pointcloud_pixels: the depth image arrives as observation.image in [0, 1], equal to the env's
    own depth rendering, on every LeRobot (0.7 sends it as grey RGB); `depth_channels=3` repeats it
    for RGB backbones."""
    config = make_env_config(
        "hop_grasp_lift", episode_length=3, obs_type="pointcloud_pixels", depth_channels=channels
    )
    vec = next(iter(make_env(config, n_envs=1).values()))[0]
    obs, _ = vec.reset(seed=[4])
    batch = policy_observation(vec, config, obs)
    assert batch[DEPTH_IMAGE].shape == (1, channels, 128, 128)
    env = make_task_env("hop_grasp_lift", obs_type="pointcloud_pixels")
    own, _ = env.reset(seed=4)
    for channel in range(channels):
        levels = np.rint(batch[DEPTH_IMAGE][0, channel].numpy() * 255)
        np.testing.assert_array_equal(levels, own["pixels"][..., 0])
    vec.close()
    env.close()


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory) -> Path:
    """An untrained 34k-parameter ACT policy on state + flattened point cloud (no hop policy needed)."""
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    identity = {k: NormalizationMode.IDENTITY for k in ("STATE", "ENV", "ACTION")}
    config = ACTConfig(
        input_features={
            STATE: PolicyFeature(FeatureType.STATE, (NUM_JOINTS,)),
            ENVIRONMENT_STATE: PolicyFeature(FeatureType.ENV, (300,)),
        },
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (NUM_JOINTS,))},
        dim_model=32,
        n_heads=2,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=1,
        chunk_size=5,
        n_action_steps=5,
        use_vae=False,
        device="cpu",
        normalization_mapping=identity,
        push_to_hub=False,
    )
    path = tmp_path_factory.mktemp("tiny_act")
    ACTPolicy(config).save_pretrained(path)
    for processor in make_pre_post_processors(config, dataset_stats=None):
        processor.save_pretrained(path)
    return path


@pytest.fixture(scope="module")
def eval_runs(tiny_policy, tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """`lerobot-eval` on each task, run concurrently (2 episodes, 2 vectorised envs, 8 steps)."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    procs = {}
    for env_type in ENV_TYPES:
        out = tmp_path_factory.mktemp(f"eval_{env_type}") / "out"
        cmd = [
            str(LEROBOT_EVAL),
            f"--policy.path={tiny_policy}",
            f"--env.type={env_type}",
            "--env.episode_length=8",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",
            f"--eval.use_async_envs={'true' if env_type == 'hop_grasp_lift' else 'false'}",
            "--policy.device=cpu",
            f"--output_dir={out}",
        ]
        procs[env_type] = (
            subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
            out,
        )
    results = {}
    for env_type, (proc, out) in procs.items():
        stdout, _ = proc.communicate(timeout=300)
        results[env_type] = (subprocess.CompletedProcess(proc.args, proc.returncode, stdout), out)
    return results


@requires_gl  # lerobot-eval always renders eval videos
@pytest.mark.parametrize("env_type", ENV_TYPES)
def test_lerobot_eval_runs_end_to_end(env_type, eval_runs):
    run, out = eval_runs[env_type]
    assert run.returncode == 0, run.stdout[-4000:]
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2
    assert overall["pc_success"] == 0.0  # an untrained policy in 8 steps
    assert np.isfinite(overall["avg_sum_reward"])
    assert len(overall["video_paths"]) == 2 and all(
        Path(p).stat().st_size > 0 for p in overall["video_paths"]
    )
    if Version(version("lerobot")) >= Version("0.7"):  # it keeps each episode's info["metrics"]
        env = make_task_env(env_type)
        env.reset(seed=0)
        names = set(env.unwrapped.reached)
        env.close()
        reached = episodes(out / "eval_info.json")["milestones"]
        assert names and set(reached) == names
        assert all(len(episode) == 2 for episode in reached.values())


def test_record_demos_writes_successful_episodes(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_hop.envs.record import main

    root = tmp_path / "demos"
    main(["--env.type=hop_open_cabinet", "--num_demos=2", f"--root={root}", "--max_attempts=4"])
    dataset = LeRobotDataset("local/hop_open_cabinet_demos", root=root)
    assert dataset.num_episodes == 2
    assert dataset.meta.robot_type == "xarm7_allegro_right" and dataset.fps == 20
    for key, spec in dataset_features().items():
        assert tuple(dataset.features[key]["shape"]) == tuple(spec["shape"])
    last = dataset[dataset.num_frames - 1]
    # the demo ends open: the handle points have moved >= 80% of 0.4 m toward the robot
    first = dataset[0]
    moved = first["observation.pointcloud"][:, 0] - last["observation.pointcloud"][:, 0]
    assert float(moved.mean()) > 0.3
    assert first["task"] == "open the drawer"
    # provenance names each episode's seed: replaying it gives the recorded actions
    provenance = pd.read_parquet(root / "meta" / "hop_provenance.parquet")
    assert list(provenance.episode_index) == [0, 1]
    replay = run_expert_episode(
        make_task_env("hop_open_cabinet"), OpenCabinetExpert(), int(provenance.seed[1])
    )
    recorded = dataset.hf_dataset.filter(lambda row: row["episode_index"] == 1)["action"]
    np.testing.assert_allclose(
        np.stack([f["action"] for f in replay.frames]), np.asarray(recorded), atol=1e-6
    )
    assert (root / "README.md").read_text().count("scripted-demos") >= 1


def test_record_demos_leaves_nothing_at_root_when_it_fails(tmp_path):
    from lerobot_hop.envs.record import record_demos

    root = tmp_path / "demos"
    # the drawer cannot be opened in 5 steps: every attempt fails
    with pytest.raises(RuntimeError, match="only 0/1 successful demos"):
        record_demos("hop_open_cabinet", 1, root, max_attempts=2, episode_length=5, progress=False)
    assert not root.exists()
    root.mkdir()
    with pytest.raises(FileExistsError, match="exists"):
        record_demos("hop_open_cabinet", 1, root, progress=False)


@requires_gl
def test_record_demos_with_depth_stores_the_envs_depth_image_as_the_corpus_does(tmp_path):
    """--env.obs_type=pointcloud_pixels: the env's `pixels` under observation.image, with the depth
    corpus's feature spec and one-channel stats, frame for frame the depth the env rendered."""
    from lerobot.datasets.io_utils import load_stats
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_hop.envs.record import main
    from lerobot_hop.features import DEPTH_IMAGE

    root = tmp_path / "demos"
    main(["--env.type=hop_open_cabinet", "--num_demos=1", f"--root={root}", "--max_attempts=2",
          "--env.obs_type=pointcloud_pixels", "--repo_id=local/depth_demos"])  # fmt: skip
    dataset = LeRobotDataset("local/depth_demos", root=root)
    expected = dataset_features(depth_size=128)
    assert set(dataset.features) >= set(expected)
    for key, spec in expected.items():
        assert dataset.features[key]["dtype"] == spec["dtype"]
        assert tuple(dataset.features[key]["shape"]) == tuple(spec["shape"]), key
    assert load_stats(root)[DEPTH_IMAGE]["mean"].shape == (1, 1, 1)
    seed = int(pd.read_parquet(root / "meta" / "hop_provenance.parquet").seed[0])
    replay = run_expert_episode(
        make_task_env("hop_open_cabinet", obs_type="pointcloud_pixels"), OpenCabinetExpert(), seed
    )
    assert dataset.num_frames == len(replay.frames)
    for index in (0, dataset.num_frames // 2, dataset.num_frames - 1):
        stored = np.rint(dataset[index][DEPTH_IMAGE].numpy() * 255).astype(np.uint8)
        assert stored.shape == (1, 128, 128)
        np.testing.assert_array_equal(stored[0], np.asarray(replay.frames[index][DEPTH_IMAGE]))


def test_dart_demos_execute_noise_but_keep_the_experts_labels():
    """With action noise the arm leaves the nominal path while the labels stay the expert's plan."""
    env = make_task_env("hop_open_cabinet")
    nominal = run_expert_episode(env, OpenCabinetExpert(), seed=3)
    noisy = run_expert_episode(env, OpenCabinetExpert(), seed=3, action_noise=0.03)
    env.close()
    steps = min(len(nominal.frames), len(noisy.frames))
    actions = [np.stack([f["action"] for f in e.frames[:steps]]) for e in (nominal, noisy)]
    states = [np.stack([f["observation.state"] for f in e.frames[:steps]]) for e in (nominal, noisy)]
    np.testing.assert_allclose(actions[0], actions[1], atol=1e-6)
    arm_gap = np.abs(states[0][:, :7] - states[1][:, :7]).max(axis=1)
    assert arm_gap[0] == 0.0 and arm_gap[1:].mean() > 0.005  # the noise moved the arm, from step 1 on
