"""Open cabinet (HOP): pull a drawer open by its handle.

Scene: a static cabinet on the table facing the robot, with a drawer on a slide joint (0.4 m of
travel toward the robot, damped, with friction) and a bar handle standing off the drawer front.
The point cloud is the handle's surface, moved with the drawer. Success: the drawer open at least
80% of its travel for 10 consecutive steps. Dense reward: fingertip approach to the handle, the
opening fraction, a bonus past the success threshold and a joint-velocity penalty.
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

from lerobot_hop.envs.base import HopTaskEnv, StepResult
from lerobot_hop.envs.configs import OpenCabinetConfig
from lerobot_hop.features import NUM_POINTS
from lerobot_hop.robot.scene import WORLD_CONAFFINITY, WORLD_CONTYPE


def handle_local(cfg: OpenCabinetConfig) -> np.ndarray:
    """Handle axis centre in the drawer frame (origin: centre of the drawer front face)."""
    return np.array([-cfg.handle_standoff, 0.0, 0.0])


def add_cabinet(spec: mujoco.MjSpec, cfg: OpenCabinetConfig) -> None:
    """Scene: a static carcass on the table and a drawer on a damped slide joint, with a bar handle."""
    depth, width, height = cfg.drawer_size
    wall = 0.012
    front_z = cfg.drawer_bottom + height / 2
    style = {"contype": WORLD_CONTYPE, "conaffinity": WORLD_CONAFFINITY, "condim": 3}

    def plate(body, name, centre, half, rgba):
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half, rgba=rgba, **style)

    # carcass, in a frame at the closed drawer's front-face centre; x points into the cabinet
    cabinet = spec.worldbody.add_body(name="cabinet", pos=[*cfg.front_xy, front_z])
    wood = [0.55, 0.4, 0.3, 1]
    inner_w, inner_h = width / 2 + 0.005, height / 2 + 0.005
    plate(
        cabinet,
        "cabinet_top",
        [depth / 2 + wall, 0, inner_h + wall],
        [depth / 2 + wall, inner_w + 2 * wall, wall],
        wood,
    )
    plate(
        cabinet,
        "cabinet_base",
        [depth / 2 + wall, 0, -inner_h - wall],
        [depth / 2 + wall, inner_w + 2 * wall, wall],
        wood,
    )
    for side, sign in (("left", 1), ("right", -1)):
        plate(
            cabinet,
            f"cabinet_{side}",
            [depth / 2 + wall, sign * (inner_w + wall), 0],
            [depth / 2 + wall, wall, inner_h],
            wood,
        )
    plate(cabinet, "cabinet_back", [depth + wall, 0, 0], [wall, inner_w, inner_h], wood)
    base_z = -inner_h - 2 * wall  # underside of the carcass; a plinth fills down to the table
    plate(
        cabinet,
        "cabinet_plinth",
        [depth / 2, 0, (base_z - front_z) / 2],
        [depth / 2, width / 2, (base_z + front_z) / 2],
        wood,
    )

    drawer = cabinet.add_body(name="drawer")
    drawer.add_joint(
        name="drawer_slide",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[-1, 0, 0],
        range=[0, cfg.travel],
        damping=cfg.slide_damping,
        frictionloss=cfg.slide_friction,
        armature=0.5,
    )
    paint = [0.75, 0.7, 0.6, 1]
    plate(drawer, "drawer_front", [wall / 2, 0, 0], [wall / 2, width / 2, height / 2], paint)
    plate(
        drawer,
        "drawer_bottom",
        [depth / 2, 0, -height / 2 + wall / 2],
        [depth / 2, width / 2 - wall, wall / 2],
        paint,
    )
    for side, sign in (("left", 1), ("right", -1)):
        plate(
            drawer,
            f"drawer_{side}",
            [depth / 2, sign * (width / 2 - wall / 2), 0],
            [depth / 2, wall / 2, height / 2],
            paint,
        )
    plate(drawer, "drawer_back", [depth - wall / 2, 0, 0], [wall / 2, width / 2, height / 2], paint)
    metal = [0.7, 0.7, 0.75, 1]
    half_length = np.array([0.0, cfg.handle_length / 2, 0.0])
    drawer.add_geom(
        name="handle",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*(handle_local(cfg) - half_length), *(handle_local(cfg) + half_length)],
        size=[cfg.handle_radius, 0, 0],
        rgba=metal,
        **style,
    )
    for sign in (1, -1):
        y = sign * (cfg.handle_length / 2 - 0.01)
        plate(
            drawer,
            f"handle_post_{'lr'[sign < 0]}",
            [-cfg.handle_standoff / 2, y, 0],
            [cfg.handle_standoff / 2, 0.008, 0.008],
            metal,
        )
    # the drawer rides on its joint: no contacts between it and the carcass it slides in
    spec.add_exclude(bodyname1="cabinet", bodyname2="drawer")


class OpenCabinetEnv(HopTaskEnv):
    """xArm7 + Allegro: open a drawer by pulling its handle."""

    task_description = "open the drawer"
    config: OpenCabinetConfig

    def __init__(
        self, config: OpenCabinetConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        super().__init__(config or OpenCabinetConfig(**kwargs), render_mode)
        cfg = self.config
        handle = trimesh.creation.cylinder(radius=cfg.handle_radius, height=cfg.handle_length, sections=24)
        handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        points, _ = trimesh.sample.sample_surface(handle, NUM_POINTS, seed=0)
        self._points = np.asarray(points) + handle_local(self.config)

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        add_cabinet(spec, self.config)

    def _on_activate(self) -> None:
        self.drawer_body = self.model.body("drawer").id
        self.cabinet_body = self.model.body("cabinet").id
        self._slide_qpos = self.model.joint("drawer_slide").qposadr[0]
        self._slide_dof = self.model.joint("drawer_slide").dofadr[0]
        self.points_body = self.drawer_body
        self.drawer_geoms = np.flatnonzero(self.model.geom_bodyid == self.drawer_body)

    def _local_points(self) -> np.ndarray:
        return self._points

    def _initialize_episode(self, rng: np.random.Generator) -> None:
        cfg = self.config
        offset = rng.uniform(-cfg.xy_noise, cfg.xy_noise, 2)
        self.model.body_pos[self.cabinet_body, :2] = np.asarray(cfg.front_xy) + offset
        self.data.qpos[self._slide_qpos] = 0.0

    def drawer_opening(self) -> float:
        return float(self.data.qpos[self._slide_qpos])

    def handle_position(self) -> np.ndarray:
        rotation = self.data.xmat[self.drawer_body].reshape(3, 3)
        return self.data.xpos[self.drawer_body] + rotation @ handle_local(self.config)

    def _task_state(self) -> np.ndarray:
        """Drawer opening and its speed, and the handle's position."""
        speed = self.data.qvel[self._slide_dof]
        return np.concatenate([[self.drawer_opening(), speed], self.handle_position()])

    def _evaluate(self) -> StepResult:
        cfg = self.config
        fraction = self.drawer_opening() / cfg.travel
        tip_distance = float(
            np.linalg.norm(self.fingertip_positions() - self.handle_position(), axis=1).mean()
        )
        success = fraction >= cfg.open_fraction
        terms = {
            "open_fraction": fraction,
            "tip_distance": tip_distance,
            "r_reach": -cfg.reach_weight * tip_distance,
            "r_open": cfg.open_weight * fraction,
            "r_open_bonus": cfg.open_bonus * success,
            "r_velocity": -cfg.velocity_weight * self.joint_velocity_penalty(),
        }
        reward = sum(v for k, v in terms.items() if k.startswith("r_"))
        milestones = {
            "touched": len(self.robot_contacts(self.drawer_geoms)) > 0,
            "half_open": fraction >= cfg.open_fraction / 2,
        }
        return StepResult(float(reward), success, terms, milestones)
