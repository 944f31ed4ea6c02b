"""Look at the tasks: one scripted-expert rollout per task as an MP4 and a contact sheet PNG.

    python -m lerobot_hop.envs.render                          # all tasks -> outputs/tasks/
    python -m lerobot_hop.envs.render --env-type hop_lift_throw --seed 3 --frames 6

Writes `<env_type>.mp4` (20 fps, the control rate) per task and `tasks.png`: one row per task, the
rollout at evenly spaced instants, titled with the object variant and whether the expert
succeeded. Needs offscreen OpenGL (`MUJOCO_GL=egl` or `osmesa`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot.utils.io_utils import write_video

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.contact_sheet import contact_sheet
from lerobot_hop.envs.configs import GYM_TASKS
from lerobot_hop.envs.record import EXPERTS, Episode, make_task_env, run_expert_episode


def render_rollout(env_type: str, seed: int = 0) -> Episode:
    """The expert's episode on `env_type` from `seed`, with a rendered image per step."""
    env = make_task_env(env_type)
    try:
        return run_expert_episode(env, EXPERTS[env_type](), seed, render=True)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--env-type", choices=sorted(GYM_TASKS), action="append", help="repeatable; default: every task"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=5, help="instants per task in the PNG")
    parser.add_argument("--out", type=Path, default=Path("outputs/tasks"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = {}
    for env_type in args.env_type or sorted(GYM_TASKS):
        episode = render_rollout(env_type, args.seed)
        outcome = "success" if episode.success else "failure"
        video = args.out / f"{env_type}.mp4"
        write_video(video, episode.images, CONTROL_FPS)
        print(f"{env_type}: {len(episode.frames)} steps, {episode.variant}, {outcome} -> {video}")
        rows[f"{env_type}\n{episode.variant}\n{outcome}"] = episode.images
    sheet = args.out / "tasks.png"
    contact_sheet(rows, sheet, args.frames)
    print(f"contact sheet -> {sheet}")


if __name__ == "__main__":
    main()
