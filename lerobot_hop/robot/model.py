"""The xArm7 + Allegro robot: its MJCF, joint order, limits, and MuJoCo/pinocchio loaders.

`xarm7_allegro.xml` is the single source of truth: MuJoCo compiles it for simulation and pinocchio
parses the same file for kinematics, so the two can never disagree about link offsets or limits.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from lerobot_hop.constants import CONTROL_DT

ROBOT_XML = Path(__file__).with_name("xarm7_allegro.xml")
ROBOT_TYPE = "xarm7_allegro_right"

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
HAND_JOINTS = tuple(f"{finger}j{i}" for finger in ("ff", "mf", "rf", "th") for i in range(4))
JOINT_NAMES = ARM_JOINTS + HAND_JOINTS
NUM_JOINTS = len(JOINT_NAMES)  # 23: the length of observation.state and action
ROOT_BODY = "link_base"
FLANGE_SITE = "attachment_site"
PALM_BODY = "palm"


@cache
def _compiled_robot() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


def control_substeps(model: mujoco.MjModel) -> int:
    """Physics steps per 20 Hz control step for this model's timestep (20 at the MJCF's 2.5 ms)."""
    substeps = round(CONTROL_DT / model.opt.timestep)
    if substeps < 6 or abs(substeps * model.opt.timestep - CONTROL_DT) > 1e-9:
        raise ValueError(
            f"timestep {model.opt.timestep} does not divide the {CONTROL_DT} s control step 6+ times"
        )
    return substeps


def robot_spec() -> mujoco.MjSpec:
    """A fresh editable spec of the robot alone (add scene elements or objects, then compile)."""
    return mujoco.MjSpec.from_file(str(ROBOT_XML))


def load_mujoco_model() -> mujoco.MjModel:
    """The robot alone, compiled (no floor). Use `lerobot_hop.robot.scene` for a scene."""
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


def load_pinocchio_model() -> pin.Model:
    """Pinocchio model parsed from the same MJCF; its q is the project's 23-joint vector."""
    model = pin.buildModelFromMJCF(str(ROBOT_XML))
    names = tuple(model.names[1:])
    if names != JOINT_NAMES or model.nq != NUM_JOINTS:
        raise RuntimeError(f"pinocchio joint order {names} differs from the project's {JOINT_NAMES}")
    return model


def joint_limits() -> np.ndarray:
    """(23, 2) lower/upper joint limits in radians, in JOINT_NAMES order, read from the MJCF."""
    model = _compiled_robot()
    return np.array([model.joint(name).range for name in JOINT_NAMES], dtype=np.float64)


def home_qpos() -> np.ndarray:
    """The 'home' keyframe: arm raised over the table, fingers slightly flexed."""
    model = _compiled_robot()
    return model.key("home").qpos[joint_qpos_indices(model)].copy()


def ready_qpos() -> np.ndarray:
    """The 'ready' keyframe the tasks start from: palm down over the table, fingers forward."""
    model = _compiled_robot()
    return model.key("ready").qpos[joint_qpos_indices(model)].copy()


def joint_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the 23 robot joints in `model` (which may hold other free joints too)."""
    return np.array([model.joint(name).qposadr[0] for name in JOINT_NAMES])


def joint_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the 23 robot joints in `model`."""
    return np.array([model.joint(name).dofadr[0] for name in JOINT_NAMES])


def actuator_indices(model: mujoco.MjModel) -> np.ndarray:
    """ctrl indices of the 23 position servos, in JOINT_NAMES order (actuators share joint names)."""
    return np.array([model.actuator(name).id for name in JOINT_NAMES])


def robot_body_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of every body of the robot (the subtree rooted at link_base)."""
    root = model.body(ROOT_BODY).id
    ids = [b for b in range(model.nbody) if _is_descendant(model, b, root)]
    return np.array(ids)


def robot_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of every geom attached to a robot body."""
    bodies = set(robot_body_ids(model).tolist())
    return np.array([g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in bodies])


def _is_descendant(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body != 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return root == 0
