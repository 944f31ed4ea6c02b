"""Record N successful scripted-expert demos of a task into a LeRobotDataset (the BC finetuning data).

    hop-record --env.type=hop_grasp_lift --num_demos=15 --root=data/gl_demos

Episodes are written only if the expert succeeded, so the dataset holds exactly N successful demos
with the pretraining dataset's features (`lerobot_hop.features.dataset_features`). `--env` is the
task's LeRobot env config, so any of its fields applies (`--env.object_set=heldout`, ...). With
`--env.obs_type=pointcloud_pixels` each frame also holds the env's depth image (`pixels`) under
`observation.image`, stored as the depth corpus of `hop-retarget --retarget.depth=true` stores it
(1-channel 8-bit PNG, one-channel stats). It appears at `--root` only when complete; an
interrupted run leaves nothing there and can simply be rerun.

`--action_noise=SIGMA` records DART-style demos (Laskey et al., 2017): the env executes the expert's
arm-joint targets plus Gaussian noise (SIGMA rad per joint and step), the dataset keeps the expert's
own targets. The expert plans from its commands, not the perturbed joints, so its labels are what
it would have done, and the policy sees states off the nominal path labelled with the way back.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

import draccus
import gymnasium as gym
import numpy as np
import pandas as pd
from lerobot.envs.configs import EnvConfig
from tqdm import tqdm

from lerobot_hop.datasets.export import (
    PROVENANCE_FILE,
    create_dataset,
    depth_frame,
    finalize_dataset,
    save_card,
    staged_directory,
)
from lerobot_hop.envs.configs import EPISODE_LENGTH, GYM_TASKS, PIXELS, HopEnvConfig, HopGraspLiftEnv, gym_id
from lerobot_hop.envs.experts import (
    GraspDropExpert,
    GraspLiftExpert,
    GraspPourExpert,
    LiftThrowExpert,
    OpenCabinetExpert,
    ScriptedExpert,
)
from lerobot_hop.features import (
    ACTION,
    DEPTH_IMAGE,
    ENV_AGENT_POS,
    ENV_ENVIRONMENT_STATE,
    ENV_POINTCLOUD,
    ENVIRONMENT_STATE,
    POINTCLOUD,
    STATE,
    dataset_features,
)
from lerobot_hop.robot.model import ARM_JOINTS

NOISE_STREAM = 7  # the action-noise generator's stream beside the episode seed

EXPERTS: dict[str, type[ScriptedExpert]] = {
    "hop_grasp_lift": GraspLiftExpert,
    "hop_lift_throw": LiftThrowExpert,
    "hop_grasp_drop": GraspDropExpert,
    "hop_grasp_pour": GraspPourExpert,
    "hop_open_cabinet": OpenCabinetExpert,
}


@dataclass
class Episode:
    frames: list[dict]
    success: bool
    variant: str
    images: list[np.ndarray] = field(default_factory=list)


def make_task_env(env_type: str, episode_length: int = EPISODE_LENGTH, **kwargs) -> gym.Env:
    return gym.make(gym_id(env_type), max_episode_steps=episode_length, **kwargs)


def run_expert_episode(
    env: gym.Env, expert: ScriptedExpert, seed: int, render: bool = False, action_noise: float = 0.0
) -> Episode:
    """One episode of the expert; frames pair each observation with the expert's action from it
    (and its depth image, with obs_type=pointcloud_pixels).

    With `render`, `images` holds the RGB view before every step and after the last one. With
    `action_noise`, the env executes the action plus N(0, action_noise²) on the arm joints (the
    noise drawn from `seed`); the frames keep the expert's action."""
    noise = np.random.default_rng([seed, NOISE_STREAM])
    obs, info = env.reset(seed=seed)
    task = env.unwrapped
    expert.reset(task)
    frames, images = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        if render:
            images.append(env.render())
        action = expert.act(task)
        frame = {
            STATE: obs[ENV_AGENT_POS],
            ACTION: action,
            POINTCLOUD: obs[ENV_POINTCLOUD],
            ENVIRONMENT_STATE: obs[ENV_ENVIRONMENT_STATE],
            "task": task.task_description,
        }
        if PIXELS in obs:
            frame[DEPTH_IMAGE] = depth_frame(obs[PIXELS])
        frames.append(frame)
        executed = action.copy()
        if action_noise > 0:
            executed[: len(ARM_JOINTS)] += noise.normal(0.0, action_noise, len(ARM_JOINTS)).astype(np.float32)
        obs, _, terminated, truncated, info = env.step(executed)
    if render:
        images.append(env.render())
    return Episode(frames, bool(info["is_success"]), task.variant, images)


def record_demos(
    env_type: str,
    num_demos: int,
    root: str | Path,
    repo_id: str | None = None,
    seed: int = 0,
    max_attempts: int | None = None,
    episode_length: int = EPISODE_LENGTH,
    progress: bool = True,
    obs_type: str = "pointcloud",
    action_noise: float = 0.0,
    **env_kwargs,
):
    """Write `num_demos` successful expert episodes; returns the finalized LeRobotDataset.

    Attempt k runs from seed `seed + k`, so the same arguments give the same dataset. The dataset
    is built beside `root` and renamed into place when complete (`staged_directory`), and
    `meta/hop_provenance.parquet` records each episode's seed and object. `obs_type` is the env's
    (pointcloud_pixels: the depth image too, at the env's `depth_size`); `action_noise` (rad) makes
    DART demos (`run_expert_episode`).
    """
    if action_noise < 0:
        raise ValueError(f"action_noise must be >= 0, got {action_noise}")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    if root.exists():
        raise FileExistsError(f"{root} exists: remove it or choose another --root")
    repo_id = repo_id or f"local/{env_type}_demos"
    max_attempts = max_attempts or 3 * num_demos
    env = make_task_env(env_type, episode_length, obs_type=obs_type, **env_kwargs)
    depth_size = env.unwrapped.config.depth_size if obs_type == "pointcloud_pixels" else None
    expert = EXPERTS[env_type]()
    provenance = []
    with staged_directory(root) as staging, contextlib.closing(env):
        dataset = create_dataset(repo_id, staging, dataset_features(depth_size=depth_size))
        attempts = 0
        with tqdm(total=num_demos, desc=f"{env_type} demos", disable=not progress) as bar:
            while dataset.num_episodes < num_demos and attempts < max_attempts:
                episode = run_expert_episode(env, expert, seed + attempts, action_noise=action_noise)
                if episode.success:
                    for frame in episode.frames:
                        dataset.add_frame(frame)
                    dataset.save_episode()
                    provenance.append(
                        {
                            "episode_index": len(provenance),
                            "env_type": env_type,
                            "seed": seed + attempts,
                            "object": episode.variant,
                            "action_noise": action_noise,
                        }
                    )
                    bar.update(1)
                attempts += 1
                bar.set_postfix(attempts=attempts, success_rate=f"{dataset.num_episodes / attempts:.0%}")
        finalize_dataset(dataset, staging)
        if dataset.num_episodes < num_demos:
            raise RuntimeError(
                f"only {dataset.num_episodes}/{num_demos} successful demos in {attempts} attempts"
            )
        pd.DataFrame(provenance).to_parquet(staging / PROVENANCE_FILE, index=False)
        save_card(
            dataset,
            repo_id,
            f"{num_demos} successful scripted-expert demos of {env_type} (seeds from {seed})"
            + (", with the env's depth image" if depth_size else "")
            + (f", executed with N(0, {action_noise}²) rad arm-joint noise (DART)." if action_noise else "."),
            tags=("hop", "scripted-demos", env_type, "xarm7", "allegro"),
        )
    return LeRobotDataset(repo_id, root=root)


@dataclass
class RecordConfig:
    root: Path  # the dataset directory: must not exist; written only when complete
    env: EnvConfig = field(default_factory=HopGraspLiftEnv)  # --env.type=<a hop task> and its fields
    num_demos: int = 15
    repo_id: str | None = None
    seed: int = 0  # attempt k runs from seed + k
    max_attempts: int | None = None  # default: 3 x num_demos
    action_noise: float = 0.0  # DART demos: std (rad) of the noise on the executed arm-joint targets

    def __post_init__(self) -> None:
        if not isinstance(self.env, HopEnvConfig):
            raise ValueError(
                f"--env.type={self.env.type} has no scripted expert; choose from {sorted(GYM_TASKS)}"
            )


def main(argv: list[str] | None = None) -> None:
    cfg = draccus.parse(RecordConfig, args=argv)
    env_kwargs = dict(cfg.env.gym_kwargs)
    episode_length, obs_type = env_kwargs.pop("max_episode_steps"), env_kwargs.pop("obs_type")
    dataset = record_demos(
        cfg.env.type,
        cfg.num_demos,
        cfg.root,
        cfg.repo_id,
        cfg.seed,
        cfg.max_attempts,
        episode_length=episode_length,
        obs_type=obs_type,
        action_noise=cfg.action_noise,
        **env_kwargs,
    )
    print(f"wrote {dataset.num_episodes} episodes, {dataset.num_frames} frames to {cfg.root}")


if __name__ == "__main__":
    main()
