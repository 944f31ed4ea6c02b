"""Grasp & lift (HOP): pick a YCB object off the table and hold it at a goal 0.45 m above the table.

Scene: the robot table scene plus one free YCB object (one compiled model per object; reset picks
one at random). Success: object centre within 0.1125 m of the goal for 50 consecutive steps.
Dense reward after HOP's IsaacGym task: fingertip approach, lift (capped at 0.10 m, then a
bonus), object-to-goal distance once lifted, a near-goal bonus and a joint-velocity penalty.
Robustness switch: while the object is held off the table, a force equal to its weight pushes it
in a direction drawn once per episode.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_hop.envs.base import HopTaskEnv, StepResult
from lerobot_hop.envs.configs import GraspLiftConfig
from lerobot_hop.envs.objects import (
    OBJECT_SETS,
    ObjectSpec,
    add_object,
    collision_geoms,
    object_geometry,
    object_spec,
)
from lerobot_hop.features import NUM_POINTS

TABLE_CENTER = np.array([0.65, 0.0, 0.0])
GRAVITY = 9.81


class GraspLiftEnv(HopTaskEnv):
    """xArm7 + Allegro grasp & lift of a YCB object."""

    task_description = "grasp the object and lift it to the goal"
    config: GraspLiftConfig

    def __init__(
        self, config: GraspLiftConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        config = config or GraspLiftConfig(**kwargs)
        self.objects: tuple[ObjectSpec, ...] = (
            tuple(object_spec(name) for name in config.objects)
            if config.objects
            else OBJECT_SETS[config.object_set]
        )
        super().__init__(config, render_mode)
        self.goal = TABLE_CENTER + np.asarray(config.goal_offset)

    # --- scene --------------------------------------------------------------------------------

    def _variants(self) -> tuple[str, ...]:
        return tuple(obj.name for obj in self.objects)

    def _select_variant(self, rng: np.random.Generator) -> str:
        variants = self._variants()
        return variants[rng.integers(len(variants))]

    def _object_of(self, variant: str) -> ObjectSpec:
        """The object a scene variant holds (a variant is an object's name here)."""
        return object_spec(variant)

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        add_object(spec, self._object_of(variant))

    def _on_activate(self) -> None:
        self.object_body = self.model.body("object").id
        self.object_geoms = collision_geoms(self.model)
        self.table_geoms = np.array([self.model.geom("table").id])
        self._object_qpos = self.model.joint("object_joint").qposadr[0]
        self._object_dof = self.model.joint("object_joint").dofadr[0]
        self.points_body = self.object_body
        self.geometry = object_geometry(self._object_of(self.variant).name)
        self._points = self.geometry.surface_points(NUM_POINTS)
        self._centre_local = np.array([0.0, 0.0, self.geometry.height / 2])
        self.object_mass = float(self.model.body_subtreemass[self.object_body])

    def _local_points(self) -> np.ndarray:
        return self._points

    # --- episode ------------------------------------------------------------------------------

    def _initialize_episode(self, rng: np.random.Generator) -> None:
        xy = TABLE_CENTER[:2] + rng.uniform(-self.config.xy_noise, self.config.xy_noise, 2)
        yaw = rng.uniform(-np.pi, np.pi)
        self.data.qpos[self._object_qpos : self._object_qpos + 7] = [
            *xy,
            0.002,
            np.cos(yaw / 2),
            0,
            0,
            np.sin(yaw / 2),
        ]
        direction = rng.normal(size=3)
        self.disturbance_direction = direction / np.linalg.norm(direction)
        self.initial_centre_z: float | None = None

    @property
    def support_height(self) -> float:
        """Height of the surface the object starts on (the table's)."""
        return 0.0

    def object_centre(self) -> np.ndarray:
        rotation = self.data.xmat[self.object_body].reshape(3, 3)
        return self.data.xpos[self.object_body] + rotation @ self._centre_local

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position of the object frame (bottom centre) and its 3x3 rotation."""
        return self.data.xpos[self.object_body].copy(), self.data.xmat[self.object_body].reshape(3, 3).copy()

    def is_held(self) -> bool:
        """Touched by the hand and clear of the table: what the disturbance force waits for."""
        return len(self.robot_contacts(self.object_geoms)) >= 2 and not self.geoms_touch(
            self.object_geoms, self.table_geoms
        )

    def _before_physics(self) -> None:
        force = np.zeros(3)
        if self.config.disturbance and self.is_held():
            force = self.object_mass * GRAVITY * self.disturbance_direction
        self.data.xfrc_applied[self.object_body, :3] = force

    def _task_state(self) -> np.ndarray:
        """Object centre, orientation, velocity, offset to the goal, and lift so far."""
        centre = self.object_centre()
        quat = self.data.qpos[self._object_qpos + 3 : self._object_qpos + 7]
        velocity = self.data.qvel[self._object_dof : self._object_dof + 6]
        lift = centre[2] - (self.initial_centre_z or centre[2])
        return np.concatenate([centre, quat, velocity, self.goal - centre, [lift]])

    # --- reward -------------------------------------------------------------------------------

    def _grasp_terms(self, centre: np.ndarray) -> dict[str, float]:
        """Shared by the object tasks: fingertip approach and lift progress."""
        if self.initial_centre_z is None:  # first evaluation after the object settled
            self.initial_centre_z = float(centre[2])
        cfg = self.config
        tip_distance = float(np.linalg.norm(self.fingertip_positions() - centre, axis=1).mean())
        lift = float(centre[2] - self.initial_centre_z)
        return {
            "tip_distance": tip_distance,
            "lift": lift,
            "r_reach": -cfg.reach_weight * tip_distance,
            "r_lift": cfg.lift_weight * float(np.clip(lift, 0.0, cfg.lift_cap))
            + cfg.lift_bonus * (lift > cfg.lift_cap),
            "r_velocity": -cfg.velocity_weight * self.joint_velocity_penalty(),
        }

    def _goal_terms(self, centre: np.ndarray, lifted: bool) -> tuple[dict[str, float], bool, dict[str, bool]]:
        """(the goal's reward terms, whether its success condition holds, its milestones holding now)."""
        cfg = self.config
        distance = float(np.linalg.norm(centre - self.goal))
        near = distance < cfg.success_radius
        terms = {
            "goal_distance": distance,
            "r_goal": -cfg.goal_weight * distance if lifted else -cfg.goal_weight * 0.5,
            "r_goal_bonus": cfg.goal_bonus * near,
        }
        return terms, near, {"at_goal": near}

    def _evaluate(self) -> StepResult:
        centre = self.object_centre()
        terms = self._grasp_terms(centre)
        lifted = terms["lift"] > self.config.lift_cap
        goal_terms, success, goal_milestones = self._goal_terms(centre, lifted)
        terms.update(goal_terms)
        reward = sum(v for k, v in terms.items() if k.startswith("r_"))
        touched = len(self.robot_contacts(self.object_geoms)) > 0
        milestones = {"touched": touched, "lifted": lifted, **goal_milestones}
        return StepResult(float(reward), success, terms, milestones)
