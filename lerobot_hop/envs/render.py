"""Look at the tasks: one scripted-expert rollout per task as an MP4 and a contact sheet PNG.

    hop-render-tasks                                                      # all tasks -> outputs/tasks/
    hop-render-tasks --env_types='[hop_lift_throw]' --seed=3 --frames=6 --output_dir=outputs/throw

(= `python -m lerobot_hop.envs.render`).

Writes `<env_type>.mp4` (20 fps, the control rate) per task and `tasks.png`: one row per task, the
rollout at evenly spaced instants, titled with the object variant and whether the expert
succeeded. Needs offscreen OpenGL (`MUJOCO_GL=egl` or `osmesa`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus
from lerobot.utils.io_utils import write_video

from lerobot_hop.choices import Choice, listed
from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.contact_sheet import contact_sheet
from lerobot_hop.envs.configs import GYM_TASKS
from lerobot_hop.envs.record import EXPERTS, Episode, make_task_env, run_expert_episode

EnvType = Choice("EnvType", {env_type: env_type for env_type in sorted(GYM_TASKS)}, module=__name__)


def render_rollout(env_type: str, seed: int = 0) -> Episode:
    """The expert's episode on `env_type` from `seed`, with a rendered image per step."""
    env = make_task_env(env_type)
    try:
        return run_expert_episode(env, EXPERTS[env_type](), seed, render=True)
    finally:
        env.close()


@dataclass
class RenderTasksConfig:
    # the tasks to roll out, one row each
    env_types: list[EnvType] = field(
        default_factory=lambda: list(EnvType), metadata=listed(EnvType, many=True)
    )
    seed: int = 0  # the episode's seed, on every task
    frames: int = 5  # instants per task in the PNG
    output_dir: Path = Path("outputs/tasks")  # <env_type>.mp4 per task and tasks.png

    def __post_init__(self) -> None:
        if not self.env_types:
            raise ValueError(f"env_types is empty: choose from {EnvType.values()}")
        if self.frames < 1:
            raise ValueError(f"frames must be >= 1, got {self.frames}")


def main(argv: list[str] | None = None) -> None:
    cfg = draccus.parse(RenderTasksConfig, args=argv)
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    rows = {}
    for env_type in map(str, cfg.env_types):
        episode = render_rollout(env_type, cfg.seed)
        outcome = "success" if episode.success else "failure"
        video = cfg.output_dir / f"{env_type}.mp4"
        write_video(video, episode.images, CONTROL_FPS)
        print(f"{env_type}: {len(episode.frames)} steps, {episode.variant}, {outcome} -> {video}")
        rows[f"{env_type}\n{episode.variant}\n{outcome}"] = episode.images
    sheet = cfg.output_dir / "tasks.png"
    contact_sheet(rows, sheet, cfg.frames)
    print(f"contact sheet -> {sheet}")


if __name__ == "__main__":
    main()
