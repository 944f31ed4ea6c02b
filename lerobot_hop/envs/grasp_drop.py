"""Grasp & drop (HOP's real-robot task, in simulation): pick a foam brick off a block, drop it in a bowl.

Scene: the grasp & lift scene with a fixed block at the table centre, the foam brick (YCB
061_foam_brick, 28 g, with a soft contact: `GraspDropConfig.object_solref` / `object_solimp`) resting
on it with a little noise in place and yaw, and a low open bowl at a fixed place to the robot's
right (lift & throw's container, smaller). Success, reward and episode logic are lift & throw's:
the brick resting inside the bowl, untouched by the hand, for 10 consecutive steps; the dense reward
approaches, lifts, then brings the brick over the bowl.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_hop.envs.configs import GraspDropConfig
from lerobot_hop.envs.grasp_lift import TABLE_CENTER
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.robot.scene import WORLD_CONAFFINITY, WORLD_CONTYPE


class GraspDropEnv(LiftThrowEnv):
    """xArm7 + Allegro: grasp a foam brick stacked on a block and drop it into a bowl."""

    task_description = "pick up the soft block and drop it into the bowl"
    config: GraspDropConfig

    def __init__(
        self, config: GraspDropConfig | None = None, render_mode: str | None = "rgb_array", **kwargs
    ):
        super().__init__(config or GraspDropConfig(**kwargs), render_mode)

    @property
    def support_height(self) -> float:
        """The top of the block the brick starts on."""
        return self.config.base_size[2]

    def _build_scene(self, spec: mujoco.MjSpec, variant: str) -> None:
        super()._build_scene(spec, variant)
        for geom in spec.body("object").geoms:
            if geom.contype:
                geom.solref, geom.solimp = self.config.object_solref, self.config.object_solimp
        half = np.asarray(self.config.base_size) / 2
        spec.worldbody.add_geom(
            name="base_block",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half.tolist(),
            pos=[*TABLE_CENTER[:2], half[2]],
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
            rgba=[0.55, 0.4, 0.25, 1],
        )

    def _initialize_episode(self, rng: np.random.Generator) -> None:
        super()._initialize_episode(rng)
        self.data.qpos[self._object_qpos + 2] += self.support_height
