"""Lift & throw (HOP): grasp a YCB object and throw it into a bucket 0.37 m from the table centre.

Scene: the grasp & lift scene plus a static open bucket on the table to the robot's right.
Success: the object rests inside the bucket (centre within the inner radius, below the rim, slow,
and not touched by the hand) for 10 consecutive steps. Dense reward: the grasp & lift approach and
lift terms, then the horizontal object-to-bucket distance once the object has been lifted, and
an in-bucket bonus.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_hop.envs.configs import LiftThrowConfig
from lerobot_hop.envs.grasp_lift import TABLE_CENTER, GraspLiftEnv
from lerobot_hop.robot.scene import WORLD_CONAFFINITY, WORLD_CONTYPE

BUCKET_STAVES = 16


def add_bucket(spec: mujoco.MjSpec, cfg: LiftThrowConfig) -> None:
    """Scene: a static open bucket (a floor disc and a ring of wall staves) on the table."""
    centre = [*(TABLE_CENTER[:2] + np.asarray(cfg.bucket_offset)), 0.0]
    bucket = spec.worldbody.add_body(name="bucket", pos=centre)
    style = {
        "contype": WORLD_CONTYPE,
        "conaffinity": WORLD_CONAFFINITY,
        "rgba": [0.2, 0.45, 0.7, 1],
        "condim": 3,
    }
    outer = cfg.bucket_radius + cfg.wall_thickness
    bucket.add_geom(
        name="bucket_bottom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[outer, cfg.wall_thickness / 2, 0],
        pos=[0, 0, cfg.wall_thickness / 2],
        **style,
    )
    # the wall: staves tangent to the circle, wide enough to close the gaps between them
    half_width = (cfg.bucket_radius + cfg.wall_thickness) * np.tan(np.pi / BUCKET_STAVES) + 0.002
    for i in range(BUCKET_STAVES):
        angle = 2 * np.pi * i / BUCKET_STAVES
        radius = cfg.bucket_radius + cfg.wall_thickness / 2
        bucket.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[cfg.wall_thickness / 2, half_width, cfg.bucket_height / 2],
            pos=[radius * np.cos(angle), radius * np.sin(angle), cfg.bucket_height / 2],
            quat=[np.cos(angle / 2), 0, 0, np.sin(angle / 2)],
            **style,
        )


class LiftThrowEnv(GraspLiftEnv):
    """xArm7 + Allegro: lift a YCB object and throw it into a bucket."""

    task_description = "grasp the object and throw it into the bucket"
    config: LiftThrowConfig

    def __init__(
        self, config: LiftThrowConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        super().__init__(config or LiftThrowConfig(**kwargs), render_mode)
        self.bucket_centre = TABLE_CENTER + np.array([*self.config.bucket_offset, 0.0])

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        super()._build_scene(spec, variant)
        add_bucket(spec, self.config)

    def _initialize_episode(self, rng: np.random.Generator) -> None:
        super()._initialize_episode(rng)
        self._was_lifted = False

    def object_in_bucket(self, centre: np.ndarray) -> bool:
        cfg = self.config
        horizontal = float(np.linalg.norm(centre[:2] - self.bucket_centre[:2]))
        return horizontal < cfg.bucket_radius and centre[2] < cfg.bucket_height

    def _goal_terms(self, centre: np.ndarray, lifted: bool) -> tuple[dict[str, float], bool, dict[str, bool]]:
        cfg = self.config
        self._was_lifted = self._was_lifted or lifted
        distance = float(np.linalg.norm(centre[:2] - self.bucket_centre[:2]))
        speed = float(np.linalg.norm(self.data.qvel[self._object_dof : self._object_dof + 3]))
        inside = self.object_in_bucket(centre)
        resting = inside and speed < cfg.rest_speed and len(self.robot_contacts(self.object_geoms)) == 0
        terms = {
            "bucket_distance": distance,
            "r_goal": -cfg.bucket_weight * (distance if self._was_lifted else 0.5),
            "r_goal_bonus": cfg.bucket_bonus * inside,
        }
        return terms, resting, {"in_bucket": inside}

    def _task_state(self) -> np.ndarray:
        return np.concatenate([super()._task_state(), self.bucket_centre - self.object_centre()])
