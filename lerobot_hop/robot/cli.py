"""`hop-robot-info`: print the robot's joints, limits and keypoints; optionally render it to PNG.

hop-robot-info [--render=outputs/robot.png] [--camera=overhead]   # = python -m lerobot_hop.robot.cli
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus
import mujoco
import numpy as np

from lerobot_hop.choices import Choice, listed
from lerobot_hop.robot.keypoints import ROBOT_KEYPOINTS
from lerobot_hop.robot.kinematics import RobotKinematics
from lerobot_hop.robot.model import (
    JOINT_NAMES,
    actuator_indices,
    home_qpos,
    joint_limits,
    joint_qpos_indices,
    load_mujoco_model,
)
from lerobot_hop.robot.scene import load_scene_model


def render_scene_png(path: Path, qpos: np.ndarray, camera: str = "front", size=(480, 640)) -> Path:
    """Render the robot at `qpos` in the default scene (needs MUJOCO_GL=egl or osmesa headless)."""
    import matplotlib.pyplot as plt

    model = load_scene_model()
    data = mujoco.MjData(model)
    data.qpos[joint_qpos_indices(model)] = qpos
    data.ctrl[actuator_indices(model)] = qpos
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, *size) as renderer:
        renderer.update_scene(data, camera)
        image = renderer.render()
    path.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(path, image)
    return path


class Camera(Choice):  # the default scene's cameras (`lerobot_hop.robot.scene`)
    front = "front"
    overhead = "overhead"


@dataclass
class RobotInfoConfig:
    render: Path | None = None  # write a PNG of the robot at its home pose here
    camera: Camera = field(default=Camera.front, metadata=listed(Camera))  # the PNG's view


def main(argv: list[str] | None = None) -> None:
    cfg = draccus.parse(RobotInfoConfig, args=argv)

    model = load_mujoco_model()
    mass = model.body_subtreemass[model.body("link_base").id]
    print(
        f"xArm7 + Allegro right: {model.nu} actuated joints, {mass:.2f} kg, timestep {model.opt.timestep} s"
    )
    for name, (low, high) in zip(JOINT_NAMES, joint_limits(), strict=True):
        print(f"  {name:7s} [{low:+.4f}, {high:+.4f}] rad")
    positions = RobotKinematics().positions(home_qpos())
    print("keypoints at home (m, base frame):")
    for name, p in zip(ROBOT_KEYPOINTS, positions, strict=True):
        print(f"  {name:7s} {p[0]:+.3f} {p[1]:+.3f} {p[2]:+.3f}")
    if cfg.render:
        print(f"wrote {render_scene_png(cfg.render, home_qpos(), str(cfg.camera))}")


if __name__ == "__main__":
    main()
