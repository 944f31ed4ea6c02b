"""The simulator in the loop: the robot in a MuJoCo scene with the clip's object as a mocap body.

Each chosen action is executed through the robot's PD position servos for one 50 ms control step
(10 physics steps of 5 ms, see SimConfig.timestep); the joint state reached is φ[k]. The object
does not move by physics: a mocap body follows its observed pose (the cheapest way to follow a
pose, and the hand still cannot pass through it). Contacts between the robot and the table, its
base, the floor or walls are watched at every physics step, since a touch inside one control step
still disqualifies an attempt. The fingertips' penetration into the object is read per control
step for the contact measure (`contact.py`). With depth on, a kept attempt is replayed state by
state through a depth camera in the same scene (`depth.py`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from lerobot_hop.retarget.depth import CameraPose, DepthRenderer
from lerobot_hop.robot import (
    Box,
    SceneConfig,
    actuator_indices,
    control_substeps,
    joint_dof_indices,
    joint_qpos_indices,
    robot_geom_ids,
    scene_geom_ids,
    scene_spec,
    site_name,
)

OBJECT_BODY = "object"
DEPTH_CAMERA = "depth_camera"  # moved per attempt (DepthRenderer.place)
TIP_PENETRATION_RANGE = 0.05  # m: mj_geomDistance search radius (only depths matter here)


@dataclass
class SimConfig:
    """Scene additions and what counts as a forbidden contact.

    forbidden: scene geoms the robot must never touch ("wall" matches every wall_<i>).
    feedforward: velocity feed-forward through the position target, u = a + c·T·ȧ with T the
    servo's lag (damping / kp: 0.1 s for this arm and hand). A PD servo chasing a moving target
    trails it by T·velocity, 0.2 rad at 2 rad/s, which alone would break the 3 cm tracking
    threshold; c = 1 cancels it, c = 0 sends the Eq. 1 solution as is (the paper's setting).
    hull_vertices: cap on the object's convex collision hull (MuJoCo maxhullvert): ~30% cheaper
    contact-rich steps than an uncapped hull, and human-clip objects are only known that well.
    timestep: physics step of the retargeting scene (None: the MJCF's 2.5 ms). 5 ms (10 steps per
    control step) keeps tracking, contacts and penetration as at 2.5 ms on the synthetic clips at
    half the cost; 1/120 s loosens the 5 ms contact time constant (MuJoCo keeps it ≥ 2 steps)
    and loses attempts to tracking.
    """

    walls: tuple[Box, ...] = field(default_factory=tuple)
    feedforward: float = 1.0
    forbidden: tuple[str, ...] = ("table", "table_base", "floor", "wall")
    hull_vertices: int = 64
    object_friction: float = 1.0
    timestep: float | None = 0.005


def rotation_to_quat(rotation: np.ndarray) -> np.ndarray:
    """3x3 rotation -> MuJoCo (w, x, y, z) quaternion."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).reshape(9))
    return quat


class RetargetScene:
    """One compiled scene per clip (its object hull); each attempt moves the table and resets."""

    def __init__(
        self,
        object_vertices: np.ndarray,
        robot_keypoints: tuple[str, ...],
        scene: SceneConfig,
        config: SimConfig,
        tips: tuple[str, ...] = (),
    ):
        self.config = config
        spec = scene_spec(replace(scene, walls=tuple(scene.walls) + tuple(config.walls)))
        mesh = spec.add_mesh(name="object_hull")
        mesh.uservert = np.asarray(object_vertices, dtype=np.float32).reshape(-1)
        mesh.maxhullvert = config.hull_vertices
        body = spec.worldbody.add_body(name=OBJECT_BODY, mocap=True)
        body.add_geom(
            name="object",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="object_hull",
            contype=1,
            conaffinity=3,
            friction=[config.object_friction, 0.01, 0.001],
            rgba=[0.8, 0.3, 0.2, 1],
        )
        spec.worldbody.add_camera(name=DEPTH_CAMERA)
        if config.timestep is not None:
            spec.option.timestep = config.timestep
        self.model = spec.compile()
        self._depth: DepthRenderer | None = None  # created at first use: an OpenGL context
        self.data = mujoco.MjData(self.model)
        self.substeps = control_substeps(self.model)
        self.qpos_idx = joint_qpos_indices(self.model)
        self.act_idx = actuator_indices(self.model)
        # Position servo: force = kp (u - q) - kv q̇, plus passive joint damping d q̇.
        kp = self.model.actuator_gainprm[self.act_idx, 0]
        kv = -self.model.actuator_biasprm[self.act_idx, 2]
        self.servo_lag = (self.model.dof_damping[joint_dof_indices(self.model)] + kv) / kp
        self.ctrl_range = self.model.actuator_ctrlrange[self.act_idx]
        self.mocap_id = int(self.model.body(OBJECT_BODY).mocapid[0])
        self.site_ids = np.array([self.model.site(site_name(k)).id for k in robot_keypoints])
        # Fingertip sites and their collision capsules (geoms named like the tip keypoints).
        self.tip_site_ids = np.array([self.model.site(site_name(k)).id for k in tips], dtype=int)
        self.tip_geom_ids = [self.model.geom(k).id for k in tips]
        self.object_geom = self.model.geom("object").id
        self._fromto = np.zeros(6)
        self.robot_geoms = robot_geom_ids(self.model)
        named = scene_geom_ids(self.model)
        self.forbidden = {
            gid: name
            for name, gid in named.items()
            if name in config.forbidden or any(name.startswith(f + "_") for f in config.forbidden)
        }
        # Per geom: 1 robot, 2 forbidden, 0 other; a contact pair summing to 3 is a forbidden touch
        # (robot geoms never collide with each other, static scene geoms neither).
        self._geom_code = np.zeros(self.model.ngeom, dtype=np.int8)
        self._geom_code[self.robot_geoms] = 1
        self._geom_code[list(self.forbidden)] = 2
        self._table_geoms = {n: named[n] for n in ("table", "table_base")}
        self._table_z = {n: float(self.model.geom_pos[g][2]) for n, g in self._table_geoms.items()}
        # The table was compiled unrotated, so MuJoCo would take its orientation from the world body
        # (geom_sameframe) and ignore the yaw that reset() writes into geom_quat.
        self.model.geom_sameframe[list(self._table_geoms.values())] = 0

    def reset(self, q0: np.ndarray, table_xy: tuple[float, float], table_yaw: float, object_pose: np.ndarray):
        """Place the table, the object and the robot (at rest at q0, servos holding q0)."""
        for name, gid in self._table_geoms.items():
            self.model.geom_pos[gid] = [table_xy[0], table_xy[1], self._table_z[name]]
            self.model.geom_quat[gid] = [np.cos(table_yaw / 2), 0.0, 0.0, np.sin(table_yaw / 2)]
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_idx] = q0
        self.data.ctrl[self.act_idx] = q0
        self._place_object(object_pose)
        mujoco.mj_forward(self.model, self.data)

    def _place_object(self, pose: np.ndarray) -> None:
        self.data.mocap_pos[self.mocap_id] = pose[:3, 3]
        self.data.mocap_quat[self.mocap_id] = rotation_to_quat(pose[:3, :3])

    def command(self, action: np.ndarray, previous_action: np.ndarray, dt: float) -> np.ndarray:
        """The servo targets that make the joints follow `action` (see SimConfig.feedforward)."""
        lead = self.config.feedforward * self.servo_lag * (action - previous_action) / dt
        return np.clip(action + lead, self.ctrl_range[:, 0], self.ctrl_range[:, 1])

    def step(self, command: np.ndarray, object_pose: np.ndarray) -> set[str]:
        """Run one control step with servo targets `command` and the object at `object_pose`;
        return the names of forbidden geoms the robot touched during it."""
        self._place_object(object_pose)
        self.data.ctrl[self.act_idx] = command
        touched: set[str] = set()
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
            if self.data.ncon:
                touched |= self.forbidden_contacts()
        mujoco.mj_kinematics(self.model, self.data)
        return touched

    def forbidden_contacts(self) -> set[str]:
        """Names of forbidden geoms in contact with the robot in the current contact list."""
        geoms = self.data.contact.geom[: self.data.ncon]
        hits = self._geom_code[geoms].sum(axis=1) == 3
        if not hits.any():
            return set()
        return {self.forbidden[int(g)] for pair in geoms[hits] for g in pair if int(g) in self.forbidden}

    def depth_images(self, states: np.ndarray, poses: np.ndarray, camera: CameraPose) -> np.ndarray:
        """(T, S, S) uint8 depth from `camera` with the robot at states[k] and the object at
        poses[k] (geometry only: kinematics, no physics). Leaves the scene at the last state."""
        if self._depth is None:
            self._depth = DepthRenderer(self.model, DEPTH_CAMERA)
        self._depth.place(camera)
        images = []
        for state, pose in zip(states, poses, strict=True):
            self.data.qpos[self.qpos_idx] = state
            self._place_object(pose)
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)
            images.append(self._depth.render(self.data))
        return np.stack(images)

    def close(self) -> None:
        """Free the depth renderer's OpenGL context, if one was made."""
        if self._depth is not None:
            self._depth.close()
            self._depth = None

    @property
    def joint_state(self) -> np.ndarray:
        return self.data.qpos[self.qpos_idx].copy()

    @property
    def tip_positions(self) -> np.ndarray:
        """(F, 3) fingertip site positions in the current state."""
        return self.data.site_xpos[self.tip_site_ids].copy()

    def tip_penetration(self) -> np.ndarray:
        """(F,) depth of each fingertip's collision capsule inside the object hull (0 outside),
        MuJoCo's signed geom distance in the current state."""
        m, d, obj, fromto = self.model, self.data, self.object_geom, self._fromto
        dist = [
            mujoco.mj_geomDistance(m, d, g, obj, TIP_PENETRATION_RANGE, fromto) for g in self.tip_geom_ids
        ]
        return np.maximum(0.0, -np.array(dist))

    @property
    def keypoints(self) -> np.ndarray:
        """(K, 3) robot keypoint positions in the current state (valid after reset/step)."""
        return self.data.site_xpos[self.site_ids].copy()
