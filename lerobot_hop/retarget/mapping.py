"""Human hand keypoints -> robot keypoint targets x_h[k] of Eq. 1.

The Allegro hand is not a scaled human hand: its knuckles are 4.35 cm apart (a human's ~2 cm),
its fingers 1.5-1.8x longer and its thumb has different bone proportions. No robot pose puts
every keypoint on the human's, so the mapping decides what must match and what may give:

* fingertips (`fingertips="human"`, default): the robot tips target the human fingertips
  themselves (the contact term in `contact.py` refines them while the human touches), with
  weight 1; they carry the interaction with the object;
* the rest of the hand, as softer terms (weight 0.05): the human palm frame (origin at the
  centroid of the index/middle/ring knuckles, axes from the knuckles and the wrist) carries the
  robot's own palm template (wrist, knuckles, thumb base as they sit on the robot), each finger
  bone keeps the human bone's direction with the robot bone's length (times ``bone_scale``), and
  this robot-proportioned hand is moved back as a whole until its fingertips' centroid is the
  human's: the bigger hand's palm sits farther back, and the arm absorbs it. These terms keep
  the palm orientation and the finger directions human-like without pulling the tips off;
* forearm: the arm's joint-6 housing (`kp_forearm`) targets a point `forearm_height` above the
  wrist target (weight 0.05). The arm is redundant about the hand; without this the housing may
  hang below the hand of a low grasp and hit the table.

`fingertips="robot_hand"` is the earlier mapping: the robot-proportioned hand anchored at the
human knuckles, its tips wherever the longer fingers reach (26-44 mm from the human's).
Scaling the human hand up about the wrist does not work either: it moves the tips off the object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from lerobot_hop.retarget.contact import HUMAN_TIPS
from lerobot_hop.robot import HUMAN_TO_ROBOT, RobotKinematics, home_qpos

# Human keypoints that define the palm frame (MANO order): wrist, index, middle, ring knuckles.
WRIST, INDEX_MCP, MIDDLE_MCP, RING_MCP = 0, 5, 9, 13
KNUCKLES = (INDEX_MCP, MIDDLE_MCP, RING_MCP)
# Keypoints placed rigidly with the palm (wrist, knuckles, thumb base); the rest follow bones.
PALM_KEYPOINTS = (0, 1, 5, 9, 13)
# (parent, child) bones of the mapped fingers, in chain order.
FINGER_BONES = (
    (1, 2), (2, 3), (3, 4),
    (5, 6), (6, 7), (7, 8),
    (9, 10), (10, 11), (11, 12),
    (13, 14), (14, 15), (15, 16),
)  # fmt: skip
HUMAN_KEYPOINTS = tuple(sorted(HUMAN_TO_ROBOT))  # the 17 mapped human keypoints
FOREARM = "forearm"  # robot keypoint without a human counterpart
FINGERTIP_MODES = ("human", "robot_hand")


def _default_weights() -> dict[int, float]:
    weights = dict.fromkeys(HUMAN_KEYPOINTS, 0.05)  # palm orientation and finger directions
    weights.update(dict.fromkeys(HUMAN_TIPS, 1.0))  # fingertips carry the contacts
    return weights


def robot_hand_weights() -> dict[int, float]:
    """The weights of the earlier `fingertips="robot_hand"` mapping."""
    weights = dict.fromkeys(HUMAN_KEYPOINTS, 1.0)
    weights.update(dict.fromkeys(HUMAN_TIPS, 2.0))
    weights.update({1: 0.5})  # the robot's thumb base moves with thj0; the human's barely does
    return weights


@dataclass
class MappingConfig:
    """How human keypoints become robot targets, and how much each target matters.

    weights: per human keypoint index (MANO order) -> weight in Eq. 1; 0 drops a keypoint.
    fingertips: "human" (the robot tips target the human tips, the robot hand sits back) or
    "robot_hand" (the earlier mapping, anchored at the human knuckles).
    forearm_weight, forearm_height: the forearm keypoint's weight (0 drops it) and how far above
    the wrist target its target is (m).
    bone_scale: robot finger bone lengths are multiplied by this (1 = the robot's own lengths).
    smoothing: σ in frames of a zero-phase Gaussian filter over time applied to the keypoints first.
    Video keypoint jitter of ~2 mm on knuckles 4 cm apart tilts the palm frame by ~0.05 rad per
    frame, i.e. >1 rad/s of phantom wrist rotation that the arm would chase; σ = 2 at 20 Hz
    (0.1 s) removes most of it while keeping motion below ~2 Hz.
    """

    weights: dict[int, float] = field(default_factory=_default_weights)
    fingertips: str = "human"
    forearm_weight: float = 0.05
    forearm_height: float = 0.1
    bone_scale: float = 1.0
    smoothing: float = 2.0


def palm_frames(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Palm frames of (..., 21 or more, 3) keypoints: rotations (..., 3, 3) and origins (..., 3).

    x: knuckle centroid -> wrist reversed (along the fingers); y: across the knuckles (ring ->
    index), made orthogonal; z = x × y (the palm normal). Only wrist and the 3 knuckles are used.
    """
    origin = keypoints[..., KNUCKLES, :].mean(axis=-2)
    x = origin - keypoints[..., WRIST, :]
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    across = keypoints[..., INDEX_MCP, :] - keypoints[..., RING_MCP, :]
    y = across - np.sum(across * x, axis=-1, keepdims=True) * x
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1), origin


class HandMapping:
    """Maps (T, 21, 3) human keypoints to (T, K, 3) targets for the robot keypoints `robot_keypoints`."""

    def __init__(self, config: MappingConfig | None = None):
        self.config = config or MappingConfig()
        unknown = set(self.config.weights) - set(HUMAN_KEYPOINTS)
        if unknown:
            raise ValueError(f"weights for unmapped keypoints {sorted(unknown)}; mapped: {HUMAN_KEYPOINTS}")
        if self.config.fingertips not in FINGERTIP_MODES:
            raise ValueError(f"fingertips must be one of {FINGERTIP_MODES}, got {self.config.fingertips!r}")
        self.human = tuple(h for h in HUMAN_KEYPOINTS if self.config.weights.get(h, 0.0) > 0)
        if not set(HUMAN_TIPS) <= set(self.human):
            raise ValueError(f"the fingertips {HUMAN_TIPS} need weights > 0: they carry the contacts")
        self.forearm = self.config.forearm_weight > 0
        self.robot_keypoints = tuple(HUMAN_TO_ROBOT[h] for h in self.human) + (FOREARM,) * self.forearm
        self.weights = np.array(
            [self.config.weights[h] for h in self.human] + [self.config.forearm_weight] * self.forearm
        )
        self.tip_columns = [self.human.index(h) for h in HUMAN_TIPS]  # target columns, HUMAN_TIPS order
        # The robot's own hand at its home pose gives the palm template and the bone lengths.
        robot = np.zeros((21, 3))
        kinematics = RobotKinematics(tuple(HUMAN_TO_ROBOT[h] for h in HUMAN_KEYPOINTS))
        robot[list(HUMAN_KEYPOINTS)] = kinematics.positions(home_qpos())
        rot, origin = palm_frames(robot)
        self.palm_template = {h: rot.T @ (robot[h] - origin) for h in PALM_KEYPOINTS}
        lengths = {(p, c): float(np.linalg.norm(robot[c] - robot[p])) for p, c in FINGER_BONES}
        self.bone_lengths = {bone: self.config.bone_scale * length for bone, length in lengths.items()}

    def targets(self, keypoints: np.ndarray) -> np.ndarray:
        """(T, 21, 3) human keypoints -> (T, K, 3) robot targets, K = len(self.robot_keypoints)
        (the forearm target last, when it is used)."""
        keypoints = np.asarray(keypoints, dtype=np.float64)
        if self.config.smoothing > 0:
            keypoints = gaussian_filter1d(keypoints, self.config.smoothing, axis=0, mode="nearest")
        rot, origin = palm_frames(keypoints)
        out = np.zeros_like(keypoints)
        for h, local in self.palm_template.items():
            out[..., h, :] = origin + rot @ local
        for p, c in FINGER_BONES:
            bone = keypoints[..., c, :] - keypoints[..., p, :]
            direction = bone / np.maximum(np.linalg.norm(bone, axis=-1, keepdims=True), 1e-9)
            out[..., c, :] = out[..., p, :] + self.bone_lengths[(p, c)] * direction
        if self.config.fingertips == "human":
            tips = list(HUMAN_TIPS)
            out += (keypoints[..., tips, :] - out[..., tips, :]).mean(axis=-2, keepdims=True)
            out[..., tips, :] = keypoints[..., tips, :]
        targets = out[..., list(self.human), :]
        if not self.forearm:
            return targets
        forearm = out[..., WRIST, :] + np.array([0.0, 0.0, self.config.forearm_height])
        return np.concatenate([targets, forearm[..., None, :]], axis=-2)


def humanize(robot_keypoints: np.ndarray, palm_scale: float = 0.8, bone_scale: float = 0.6) -> np.ndarray:
    """A human-sized hand whose mapping is exactly `robot_keypoints`: the inverse of HandMapping.

    robot_keypoints: (T, 17, 3) in HUMAN_KEYPOINTS order (FK of a robot trajectory). The palm is
    shrunk about the knuckle centroid (same frame and origin), bones shortened along their own
    direction, and a little finger added beside the ring finger. Used to build test clips whose
    retargeting has a known, reachable answer (with the `fingertips="robot_hand"` mapping).
    """
    robot = np.zeros((*robot_keypoints.shape[:-2], 21, 3))
    robot[..., list(HUMAN_KEYPOINTS), :] = robot_keypoints
    _, origin = palm_frames(robot)
    human = np.zeros_like(robot)
    for h in PALM_KEYPOINTS:
        human[..., h, :] = origin + palm_scale * (robot[..., h, :] - origin)
    for p, c in FINGER_BONES:
        human[..., c, :] = human[..., p, :] + bone_scale * (robot[..., c, :] - robot[..., p, :])
    offset = robot[..., RING_MCP, :] - robot[..., MIDDLE_MCP, :]
    human[..., 17:21, :] = human[..., 13:17, :] + palm_scale * offset[..., None, :]
    return human
