"""Offscreen-OpenGL probe shared by the tests that render (tasks, retargeting views)."""

from __future__ import annotations

import functools

import mujoco
import pytest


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
