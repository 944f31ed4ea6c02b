"""Grasp & pour (HOP's real-robot task, in simulation): pick a bottle up and turn its cap into a bowl.

Scene: the grasp & lift scene with an upright bottle (the YCB mustard bottle's shape, 19 cm) at the
table centre with a little noise in place and yaw, light or heavy (`GraspPourConfig.bottle_masses`,
one drawn per episode, as the paper's 3D-printed and water-filled bottles; a compiled scene each),
and lift & throw's open bowl, low and near, at a fixed place to the robot's right. Success: the
bottle tipped past the horizontal (cap below its base), the cap over the bowl (within its radius) and
above its rim, its axis pointing within `pour_angle` of the centre of the bowl's opening, for
`success_hold_steps` consecutive steps. Dense reward: the grasp & lift approach and lift terms, then,
once lifted, the cap's distance from over the bowl and the axis' angle to its opening, and a bonus.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from lerobot_hop.envs.configs import GraspPourConfig
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.envs.objects import ObjectSpec, object_spec


class GraspPourEnv(LiftThrowEnv):
    """xArm7 + Allegro: grasp a bottle and pour from it into a bowl."""

    task_description = "pick up the bottle and pour it into the bowl"
    config: GraspPourConfig

    def __init__(
        self, config: GraspPourConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        super().__init__(config or GraspPourConfig(**kwargs), render_mode)

    def _variants(self) -> tuple[str, ...]:
        """One compiled scene per bottle mass, so the solver's per-body scales fit each bottle."""
        return tuple(f"{obj.name}@{mass:g}kg" for obj in self.objects for mass in self.config.bottle_masses)

    def _object_of(self, variant: str) -> ObjectSpec:
        name, mass = variant.split("@")
        bottle = replace(object_spec(name), friction=self.config.object_friction)
        return replace(bottle, mass=float(mass.removesuffix("kg")))

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        super()._build_scene(spec, variant)
        for geom in spec.body("object").geoms:
            if geom.contype:  # torsional friction: a squeezed bottle tipped by its weight pivots without
                geom.condim = 4
                geom.friction[1] = self.config.object_torsional_friction

    def _on_activate(self) -> None:
        super()._on_activate()
        vertices = self.geometry.hull_vertices
        top = vertices[vertices[:, 2] > self.geometry.height - 0.02]
        self._cap_local = np.array([*top[:, :2].mean(axis=0), self.geometry.height])

    def cap_position(self) -> np.ndarray:
        origin, rotation = self.object_pose()
        return origin + rotation @ self._cap_local

    def bottle_axis(self) -> np.ndarray:
        """The bottle's axis in the world, bottom to cap."""
        return self.object_pose()[1][:, 2]

    @property
    def bowl_opening(self) -> np.ndarray:
        """The centre of the bowl's opening (at its rim's height): where the cap must point."""
        return self.bucket_centre + np.array([0.0, 0.0, self.config.bucket_height])

    def pour_error(self) -> float:
        """Angle (rad) between the bottle's axis and the cap-to-bowl-opening direction."""
        to_bowl = self.bowl_opening - self.cap_position()
        cosine = self.bottle_axis() @ to_bowl / max(np.linalg.norm(to_bowl), 1e-9)
        return float(np.arccos(np.clip(cosine, -1.0, 1.0)))

    def _goal_terms(self, centre: np.ndarray, lifted: bool) -> tuple[dict[str, float], bool, dict[str, bool]]:
        cfg = self.config
        self._was_lifted = self._was_lifted or lifted
        cap = self.cap_position()
        over = float(np.linalg.norm(cap[:2] - self.bucket_centre[:2]))
        angle = self.pour_error()
        # tipped past the horizontal (the cap below the base: what is inside runs out), over the bowl
        tipped = self.bottle_axis()[2] < 0.0
        above = over < cfg.bucket_radius and cap[2] > cfg.bucket_height
        pouring = tipped and above and angle < cfg.pour_angle
        terms = {
            "cap_over_bowl": over,
            "pour_angle": angle,
            "r_goal": -cfg.bucket_weight * (over if self._was_lifted else 0.5)
            - cfg.pour_weight * (angle / np.pi if self._was_lifted else 1.0),
            "r_goal_bonus": cfg.pour_bonus * pouring,
        }
        return terms, pouring, {"over_bowl": above, "tipped": tipped, "pouring": pouring}

    def _task_state(self) -> np.ndarray:
        cap = self.cap_position()
        return np.concatenate(
            [super()._task_state(), cap, self.bottle_axis(), [self.pour_error(), self.object_mass]]
        )
