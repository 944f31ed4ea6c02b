"""Scenes around the robot: floor, table, pedestal, optional walls, lights and cameras.

Convention (shared by clips, retargeting and tasks): world = robot base frame, z up; the robot
stands on a pedestal whose top is the table-top height z = 0; the floor is 0.75 m below; the
table's near edge faces the robot with its centre nominally 0.65 m ahead on +x.
Geoms are named ("floor", "table", "pedestal", "wall_<i>") so contact checks can find them.
World geoms use contype 1 / conaffinity 3: they touch the robot (contype 2) and objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_hop.robot.model import robot_spec

WORLD_CONTYPE = 1
WORLD_CONAFFINITY = 3


@dataclass(frozen=True)
class Box:
    """An axis-aligned (up to yaw) box obstacle, e.g. a wall."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneConfig:
    table_center_xy: tuple[float, float] = (0.65, 0.0)
    table_height: float = 0.0  # z of the table top
    table_half_size: tuple[float, float] = (0.3, 0.5)
    table_yaw: float = 0.0
    floor_z: float = -0.75
    walls: tuple[Box, ...] = field(default_factory=tuple)
    table_friction: float = 1.0


def scene_spec(config: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """Robot + scene as an editable spec: add objects, then `spec.compile()`."""
    spec = robot_spec()
    spec.modelname = "xarm7_allegro_scene"
    world = spec.worldbody
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480

    def add_box(name: str, center, half_size, yaw: float = 0.0, rgba=(0.6, 0.5, 0.4, 1)) -> None:
        world.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(center),
            size=list(half_size),
            quat=_yaw_quat(yaw),
            rgba=list(rgba),
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
            friction=[config.table_friction, 0.01, 0.001],
        )

    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[0, 0, config.floor_z],
        size=[0, 0, 0.05],
        rgba=[0.3, 0.32, 0.35, 1],
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
    )
    thickness = 0.03
    table_z = config.table_height - thickness
    leg_height = (config.table_height - config.floor_z) / 2
    add_box(
        "table", (*config.table_center_xy, table_z), (*config.table_half_size, thickness), config.table_yaw
    )
    add_box(
        "table_base",
        (*config.table_center_xy, config.floor_z + leg_height - thickness),
        (0.05, 0.05, leg_height - thickness),
        rgba=(0.4, 0.35, 0.3, 1),
    )
    pedestal_half_height = (0.0 - config.floor_z) / 2
    add_box(
        "pedestal",
        (0, 0, -pedestal_half_height),
        (0.12, 0.12, pedestal_half_height),
        rgba=(0.25, 0.25, 0.3, 1),
    )
    for i, wall in enumerate(config.walls):
        add_box(f"wall_{i}", wall.center, wall.half_size, wall.yaw, rgba=(0.8, 0.8, 0.75, 0.4))

    world.add_light(
        name="key", pos=[0.6, -0.6, 1.8], dir=[-0.2, 0.4, -1], diffuse=[0.6, 0.6, 0.6], castshadow=False
    )
    world.add_camera(name="front", pos=[1.6, 0.0, 0.9], xyaxes=[0, 1, 0, -0.6, 0, 0.8])
    world.add_camera(name="overhead", pos=[0.65, 0.0, 1.2], xyaxes=[0, -1, 0, 1, 0, 0])
    return spec


def load_scene_model(config: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """The robot in a scene, compiled."""
    return scene_spec(config).compile()


def scene_geom_ids(model: mujoco.MjModel) -> dict[str, int]:
    """Name -> id of the static scene geoms present in `model`."""
    names = ["floor", "table", "table_base", "pedestal"] + [
        model.geom(g).name for g in range(model.ngeom) if model.geom(g).name.startswith("wall_")
    ]
    return {n: model.geom(n).id for n in names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) >= 0}


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]
