"""Depth images for the retargeting export: the task envs' depth camera, placed relative to each
attempt's table and jittered per attempt, rendered in the sim-in-the-loop scene.

The tasks' camera (`envs.base`: RENDER_CAMERA_POS looking at RENDER_CAMERA_TARGET, MuJoCo's default
45° vertical field of view, `depth_size`² pixels, `encode_depth`'s 8-bit levels) stands at a fixed
place relative to their table (grasp & lift's TABLE_CENTER, yaw 0). Each attempt moves the table,
so its camera is that pose carried along with the attempt's table (translation and yaw), plus a
small per-attempt jitter (`DepthCameraConfig`) so that a depth prior does not overfit one
viewpoint. The jitter is drawn from the attempt's seed on its own stream: the rest of the setup,
and so every existing result, is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot_hop.envs.base import RENDER_CAMERA_POS, RENDER_CAMERA_TARGET, encode_depth, look_at
from lerobot_hop.envs.configs import TaskConfig
from lerobot_hop.envs.grasp_lift import TABLE_CENTER

NOMINAL_FOVY = 45.0  # degrees: MuJoCo's camera default, which the tasks' camera keeps
DEPTH_SIZE = TaskConfig.depth_size
CAMERA_STREAM = 7919  # second entry of the jitter's seed sequence, apart from the setup's stream


@dataclass
class DepthCameraConfig:
    """Uniform jitter (±) of the depth camera per attempt: its position and the point it looks at
    move independently per axis (2 cm at the camera's ~1.6 m from its target is ~0.7° of view
    direction), and the vertical field of view changes by up to `fovy` degrees."""

    position: float = 0.02
    target: float = 0.02
    fovy: float = 2.0


@dataclass(frozen=True)
class CameraPose:
    position: np.ndarray  # (3,) world
    target: np.ndarray  # (3,) world point on the optical axis
    fovy: float  # degrees

    def quat(self) -> np.ndarray:
        """MuJoCo (w, x, y, z) orientation: x right, y up, looking along -z."""
        xyaxes = np.reshape(look_at(self.position, self.target), (2, 3))
        frame = np.column_stack([xyaxes[0], xyaxes[1], np.cross(xyaxes[0], xyaxes[1])])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, frame.reshape(9))
        return quat

    def metrics(self) -> dict[str, float]:
        """Provenance columns."""
        names = ("x", "y", "z")
        return {
            **{f"camera_{n}": float(v) for n, v in zip(names, self.position, strict=True)},
            **{f"camera_target_{n}": float(v) for n, v in zip(names, self.target, strict=True)},
            "camera_fovy": float(self.fovy),
        }


def table_camera(table_xy: tuple[float, float], table_yaw: float, table_height: float = 0.0) -> CameraPose:
    """The tasks' camera carried from their table to this one (no jitter)."""
    c, s = np.cos(table_yaw), np.sin(table_yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = np.array([table_xy[0], table_xy[1], table_height])

    def carry(point: np.ndarray) -> np.ndarray:
        return rotation @ (point - TABLE_CENTER) + origin

    return CameraPose(carry(RENDER_CAMERA_POS), carry(RENDER_CAMERA_TARGET), NOMINAL_FOVY)


def sample_camera(
    seed: int, table_xy: tuple[float, float], table_yaw: float, table_height: float, config: DepthCameraConfig
) -> CameraPose:
    """The attempt's jittered camera."""
    rng = np.random.default_rng([seed, CAMERA_STREAM])
    nominal = table_camera(table_xy, table_yaw, table_height)
    return CameraPose(
        nominal.position + rng.uniform(-config.position, config.position, 3),
        nominal.target + rng.uniform(-config.target, config.target, 3),
        float(nominal.fovy + rng.uniform(-config.fovy, config.fovy)),
    )


class DepthRenderer:
    """Renders a scene's `camera` (a camera in its model, moved per attempt) as encoded depth."""

    def __init__(self, model: mujoco.MjModel, camera: str, size: int = DEPTH_SIZE):
        self.model = model
        self.camera = model.camera(camera).id
        self.renderer = mujoco.Renderer(model, size, size)
        self.renderer.enable_depth_rendering()

    def place(self, pose: CameraPose) -> None:
        self.model.cam_pos[self.camera] = pose.position
        self.model.cam_quat[self.camera] = pose.quat()
        self.model.cam_fovy[self.camera] = pose.fovy

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """(size, size) uint8 depth of the current state (after mj_kinematics)."""
        self.renderer.update_scene(data, camera=self.camera)
        return encode_depth(self.renderer.render())

    def close(self) -> None:
        self.renderer.close()
