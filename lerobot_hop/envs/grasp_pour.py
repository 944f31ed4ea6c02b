"""Grasp & pour (HOP's real-robot task, in simulation): pick a bottle up and turn its cap into a bowl.

Scene: the grasp & lift scene with an upright bottle (the YCB mustard bottle's shape, 19 cm) at the
table centre with a little noise in place and yaw, light or heavy (`GraspPourConfig.bottle_masses`,
one drawn per episode, as the paper's 3D-printed and water-filled bottles), and lift & throw's open
bowl, low and near, at a fixed place to the robot's right. Success: the cap over the bowl (within its
radius) and above its rim, the bottle's axis pointing within `pour_angle` of the bowl's centre, for
10 consecutive steps. Dense reward: the grasp & lift approach and lift terms, then, once lifted, the
cap's distance to its pouring place above the bowl and the axis' angle to the bowl, and a bonus.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_hop.envs.configs import GraspPourConfig
from lerobot_hop.envs.lift_throw import LiftThrowEnv


class GraspPourEnv(LiftThrowEnv):
    """xArm7 + Allegro: grasp a bottle and pour from it into a bowl."""

    task_description = "pick up the bottle and pour it into the bowl"
    config: GraspPourConfig

    def __init__(
        self, config: GraspPourConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        super().__init__(config or GraspPourConfig(**kwargs), render_mode)

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        super()._build_scene(spec, variant)
        for geom in spec.body("object").geoms:
            if geom.contype:
                geom.friction[0] = self.config.object_friction

    def _on_activate(self) -> None:
        super()._on_activate()
        vertices = self.geometry.hull_vertices
        top = vertices[vertices[:, 2] > self.geometry.height - 0.02]
        self._cap_local = np.array([*top[:, :2].mean(axis=0), self.geometry.height])
        # the compiled model's own mass and inertia, before any episode rescaled them
        self._nominal = getattr(self, "_nominal", None) or (
            float(self.model.body_mass[self.object_body]),
            self.model.body_inertia[self.object_body].copy(),
        )

    def _initialize_episode(self, rng: np.random.Generator) -> None:
        super()._initialize_episode(rng)
        masses = self.config.bottle_masses
        self.bottle_mass = float(masses[rng.integers(len(masses))])
        mass, inertia = self._nominal
        self.model.body_mass[self.object_body] = self.bottle_mass
        self.model.body_inertia[self.object_body] = inertia * (self.bottle_mass / mass)
        self.object_mass = self.bottle_mass

    def cap_position(self) -> np.ndarray:
        rotation = self.data.xmat[self.object_body].reshape(3, 3)
        return self.data.xpos[self.object_body] + rotation @ self._cap_local

    def bottle_axis(self) -> np.ndarray:
        """The bottle's axis in the world, bottom to cap."""
        return self.data.xmat[self.object_body].reshape(3, 3)[:, 2].copy()

    @property
    def bowl_opening(self) -> np.ndarray:
        """The centre of the bowl's opening (at its rim's height): where the cap must point."""
        return self.bucket_centre + np.array([0.0, 0.0, self.config.bucket_height])

    def pour_error(self) -> float:
        """Angle (rad) between the bottle's axis and the cap-to-bowl-opening direction."""
        to_bowl = self.bowl_opening - self.cap_position()
        cosine = self.bottle_axis() @ to_bowl / max(np.linalg.norm(to_bowl), 1e-9)
        return float(np.arccos(np.clip(cosine, -1.0, 1.0)))

    def _goal_terms(self, centre: np.ndarray, lifted: bool) -> tuple[dict[str, float], bool]:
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
        return terms, pouring

    def _task_state(self) -> np.ndarray:
        cap = self.cap_position()
        return np.concatenate(
            [super()._task_state(), cap, self.bottle_axis(), [self.pour_error(), self.bottle_mass]]
        )
