"""Helpers for the task tests: env classes by LeRobot type."""

from __future__ import annotations

from lerobot_hop.envs.grasp_drop import GraspDropEnv
from lerobot_hop.envs.grasp_lift import GraspLiftEnv
from lerobot_hop.envs.grasp_pour import GraspPourEnv
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.envs.open_cabinet import OpenCabinetEnv

ENV_CLASSES = {
    "hop_grasp_lift": GraspLiftEnv,
    "hop_lift_throw": LiftThrowEnv,
    "hop_grasp_drop": GraspDropEnv,
    "hop_grasp_pour": GraspPourEnv,
    "hop_open_cabinet": OpenCabinetEnv,
}
