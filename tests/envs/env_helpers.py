"""Helpers for the task tests: env classes by LeRobot type and an offscreen-GL probe."""

from __future__ import annotations

import functools

import mujoco
import pytest

from lerobot_hop.envs.grasp_lift import GraspLiftEnv
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.envs.open_cabinet import OpenCabinetEnv

ENV_CLASSES = {
    "hop_grasp_lift": GraspLiftEnv,
    "hop_lift_throw": LiftThrowEnv,
    "hop_open_cabinet": OpenCabinetEnv,
}


@functools.cache
def gl_available() -> bool:
    try:
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
    except Exception:
        return False
    renderer.close()
    return True


requires_gl = pytest.mark.skipif(
    not gl_available(), reason="no offscreen OpenGL (set MUJOCO_GL=egl or osmesa)"
)
