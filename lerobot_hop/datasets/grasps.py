"""Grasps shaped to an object for the synthetic generator: approach until contact, close until contact.

As in GraspIt-style planners, a grasp type fixes a hand orientation relative to the object, a
pre-shape and a closing direction per digit. The hand slides along its approach direction until
its pre-shape would touch the object (or reaches the target depth), then each digit curls until it
touches the object or the table. A grasp is kept only if the thumb and another digit end in contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_hop.datasets.hand_model import (
    FINGER_KEYPOINTS,
    FINGER_SLICES,
    THUMB,
    THUMB_KEYPOINTS,
    HandShape,
    local_keypoints,
    thumb_roll_towards,
)
from lerobot_hop.datasets.objects import ObjectModel

GRASP_TYPES = ("power", "precision", "lateral", "spherical")
CLEARANCE = 0.010  # keypoints are joint centres: the skin is ~1 cm out
TABLE_CLEARANCE = 0.012
CONTACT_RANGE = 0.02
UP = np.array([0.0, 0.0, 1.0])
# Palm-surface samples (hand frame, mean hand) so the palm cannot pass through thin objects.
_PALM = np.array([[0.05, 0.0, -0.008], [0.07, 0.02, -0.008], [0.07, -0.02, -0.008], [0.03, 0.0, -0.008]])


@dataclass
class Grasp:
    kind: str
    rotation: np.ndarray  # (3, 3) world-from-hand at the grasp
    position: np.ndarray  # (3,) wrist position at the grasp
    approach: np.ndarray  # (3,) unit direction the hand travels into the grasp
    preshape: np.ndarray  # (22,)
    posture: np.ndarray  # (22,) closed on the object


def _finger_posture(mcp: float, pip: float, dip: float, spread: float = 0.0) -> np.ndarray:
    q = np.zeros(16)
    for i, sl in enumerate(FINGER_SLICES.values()):
        q[sl] = [spread * (1.5 - i) / 1.5, mcp, pip, dip]
    return q


def _thumb(yaw: float, pitch: float, cmc: float, mcp: float, ip: float) -> np.ndarray:
    return np.array([yaw, pitch, 0.0, cmc, mcp, ip])


def relaxed_posture(rng: np.random.Generator) -> np.ndarray:
    """A loosely open hand, as at the start and end of a reach."""
    q = np.concatenate([_finger_posture(0.25, 0.3, 0.15, 0.08), _thumb(0.7, 0.45, 0.1, 0.2, 0.15)])
    return q + rng.normal(0.0, 0.04, size=q.shape)


def frame_from_axes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation whose columns are x, y orthogonalised against x, and their cross product."""
    x = x / np.linalg.norm(x)
    y = y - y.dot(x) * x
    y = y / np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def _align(src_a: np.ndarray, src_b: np.ndarray, dst_a: np.ndarray, dst_b: np.ndarray) -> np.ndarray:
    """Rotation taking direction src_a onto dst_a, and src_b as close as possible to dst_b."""
    return frame_from_axes(dst_a, dst_b) @ frame_from_axes(src_a, src_b).T


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about ``axis`` by ``angle`` (Rodrigues)."""
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


class Scene:
    """Signed distances of world points to the object and the table top."""

    def __init__(self, obj: ObjectModel, pose: np.ndarray, table_height: float):
        self.obj, self.pose, self.table_height = obj, pose, table_height

    def object_sd(self, world: np.ndarray) -> np.ndarray:
        local = (world - self.pose[:3, 3]) @ self.pose[:3, :3]
        return self.obj.signed_distance(local)

    def free(self, world: np.ndarray, clearance: float = CLEARANCE) -> np.ndarray:
        """Per leading index: all points clear of object and table (world: (..., P, 3))."""
        ok_obj = self.object_sd(world) >= clearance
        ok_table = world[..., 2] >= self.table_height + TABLE_CLEARANCE
        return np.all(ok_obj & ok_table, axis=-1)


def _with_bone_midpoints(points: np.ndarray, chain: tuple[int, ...]) -> np.ndarray:
    sel = points[..., list(chain), :]
    mids = (sel[..., 1:, :] + sel[..., :-1, :]) / 2
    return np.concatenate([sel, mids], axis=-2)


def _hand_points(shape: HandShape, posture: np.ndarray) -> np.ndarray:
    """Keypoints plus bone midpoints and palm samples (hand frame), for collision checks."""
    kp = local_keypoints(shape, posture)
    chains = [(0, *THUMB_KEYPOINTS), *[(0, *ids) for ids in FINGER_KEYPOINTS.values()]]
    parts = [_with_bone_midpoints(kp, c) for c in chains]
    return np.concatenate([*parts, np.broadcast_to(_PALM * shape.scale, (*kp.shape[:-2], 4, 3))], axis=-2)


def approach_until_contact(
    scene: Scene, shape: HandShape, rot: np.ndarray, posture: np.ndarray, anchor_h: np.ndarray,
    target_w: np.ndarray, approach: np.ndarray,
) -> np.ndarray | None:  # fmt: skip
    """Wrist position after sliding along ``approach`` until the pre-shape would touch, stopping
    when the hand anchor point reaches the target (None if the start is already blocked)."""
    steps = np.linspace(-0.25, 0.0, 84)  # signed distance of the anchor from the target along approach
    positions = target_w - rot @ anchor_h + steps[:, None] * approach
    pts = _hand_points(shape, posture) @ rot.T
    free = scene.free(pts[None] + positions[:, None, :])
    if not free[0]:
        return None
    last = int(np.argmin(free)) - 1 if not free.all() else len(steps) - 1
    return positions[last]


def _close(
    scene: Scene, shape: HandShape, rot: np.ndarray, pos: np.ndarray, pre: np.ndarray, closed: np.ndarray
) -> np.ndarray:
    """Curl each digit from ``pre`` towards ``closed`` until it touches the object or the table."""
    c = np.linspace(0.0, 1.0, 25)
    posture = pre.copy()
    digits = [(THUMB, THUMB_KEYPOINTS), *zip(FINGER_SLICES.values(), FINGER_KEYPOINTS.values(), strict=True)]
    for sl, chain in digits:
        sweep = np.repeat(posture[None], len(c), axis=0)
        sweep[:, sl] = pre[sl] + c[:, None] * (closed[sl] - pre[sl])
        kp = local_keypoints(shape, sweep) @ rot.T + pos
        pts = _with_bone_midpoints(kp, chain)
        free = scene.free(pts)
        stop = len(c) - 1 if free.all() else max(int(np.argmin(free)) - 1, 0)
        posture[sl] = sweep[stop, sl]
    return posture


def in_contact(scene_sd: np.ndarray, kind: str) -> bool:
    """Thumb and another digit touch: scene_sd is (21,) keypoint distances to the object surface.

    Precision grasps touch with the fingertips; power and lateral grasps also with the last
    phalanges (thumb IP joint, finger DIP and PIP joints).
    """
    if kind in ("power", "lateral"):
        thumb, others = (3, 4), (6, 7, 8, 10, 11, 12, 14, 15, 16, 18, 19, 20)
    else:
        thumb, others = (4,), (7, 8, 11, 12)
    return bool(
        np.min(scene_sd[list(thumb)]) < CONTACT_RANGE and np.min(scene_sd[list(others)]) < CONTACT_RANGE
    )


def plan_grasp(
    obj: ObjectModel,
    pose: np.ndarray,
    shape: HandShape,
    kind: str,
    rng: np.random.Generator,
    table_height: float,
) -> Grasp | None:
    """A grasp of the given type on the object resting at ``pose``, or None when it does not fit."""
    scene = Scene(obj, pose, table_height)
    center = pose[:3, :3] @ obj.center + pose[:3, 3]
    top = center[2] + obj.height / 2
    radial = np.array([center[0], center[1], 0.0])
    radial /= np.linalg.norm(radial)
    minor = pose[:3, :3] @ np.array([*obj.minor_axis, 0.0])
    s = shape.scale
    down = -UP

    if kind == "power":
        if obj.height < 0.08 or obj.minor_width > 0.11:
            return None
        approach = axis_angle(UP, rng.uniform(0.8, 1.7)) @ radial  # palm faces the object, thumb up
        y = axis_angle(approach, rng.uniform(-0.25, 0.25)) @ UP
        rot = frame_from_axes(np.cross(y, -approach), y)
        pre = np.concatenate([_finger_posture(0.1, 0.15, 0.1, 0.05), _thumb(1.4, 0.2, 0.0, 0.1, 0.1)])
        closed = np.concatenate([_finger_posture(1.5, 1.7, 1.1), _thumb(0.6, 1.0, 0.6, 0.9, 0.9)])  # opposes
        anchor = np.array([0.085 * s, -0.005 * s, 0.0])
        z = max(center[2] - obj.height / 2 + obj.height * rng.uniform(0.35, 0.6), table_height + 0.055 * s)
        target = np.array([center[0], center[1], min(z, top - 0.02)])
    elif kind in ("precision", "spherical"):
        if kind == "precision" and obj.minor_width > 0.095:
            return None
        if kind == "spherical" and (max(obj.major_width, obj.height) > 0.11 or obj.height < 0.04):
            return None
        approach = down
        if kind == "precision":
            pre = np.concatenate([_finger_posture(0.45, 0.3, 0.2), _thumb(1.0, 0.9, 0.0, 0.1, 0.1)])
            low = obj.height < 0.05  # low objects: only index and thumb reach down, the rest fold away
            tucked = 4 if low else 8
            fold = _finger_posture(1.4, 1.6, 1.0) if low else _finger_posture(0.8, 1.0, 0.7)
            pre[tucked:16] = fold[tucked:16]  # ring and little (and middle)
            closed = np.concatenate([_finger_posture(1.3, 1.1, 0.7), _thumb(1.0, 0.9, 0.8, 0.8, 0.6)])
            closed[tucked:16] = pre[tucked:16]
            pre[18] = thumb_roll_towards(pre, shape, local_keypoints(shape, pre)[8])
        else:
            pre = np.concatenate([_finger_posture(0.3, 0.35, 0.2, 0.25), _thumb(1.1, 1.0, 0.0, 0.1, 0.1)])
            closed = np.concatenate([_finger_posture(1.3, 1.5, 1.0, 0.25), _thumb(1.1, 1.0, 0.8, 0.9, 0.7)])
            pre[18] = thumb_roll_towards(pre, shape, np.array([0.09 * s, 0, -0.06]))
        closed[18] = pre[18]
        kp = local_keypoints(shape, pre)
        if kind == "precision":  # thumb-index line across the object's narrow axis, palm down
            axis = minor if np.cross(minor, UP).dot(radial) > 0 else -minor
            rot = _align(kp[4] - kp[8], np.array([0.0, 0.0, -1.0]), axis, down)
            anchor = (kp[4] + kp[8]) / 2
        else:
            axis = axis_angle(UP, rng.uniform(-0.7, 0.7)) @ np.cross(UP, radial)
            rot = _align(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0]), axis, down)
            anchor = np.array([0.07 * s, 0.0, kp[8, 2]])
        rot = axis_angle(axis, rng.uniform(0.0, 0.4)) @ rot  # tilt about the pinch line: it stays level
        depth = min(0.025, 0.45 * obj.height) if kind == "precision" else 0.5 * obj.height
        target = np.array([center[0], center[1], max(top - depth, table_height + TABLE_CLEARANCE)])
    elif kind == "lateral":
        if obj.minor_width > 0.055 or obj.height < 0.05:
            return None
        approach = down
        pre = np.concatenate([_finger_posture(0.9, 1.3, 0.7), _thumb(0.35, 0.15, 0.0, 0.0, 0.0)])
        kp = local_keypoints(shape, pre)
        anvil = kp[7] + np.array([0.0, 0.009, 0.0])
        pre[18] = thumb_roll_towards(pre, shape, anvil)
        closed = pre.copy()
        closed[19:22] = [0.6, 0.8, 0.5]
        kp = local_keypoints(shape, pre)
        axis = minor if np.cross(minor, UP).dot(radial) > 0 else -minor
        forward = np.cross(axis, UP)
        fingers = axis_angle(axis, rng.uniform(0.6, 1.0)) @ forward  # pointing down and away
        rot = _align(kp[4] - anvil, np.array([1.0, 0.0, 0.0]), axis, fingers)
        anchor = anvil + (kp[4] - anvil) / np.linalg.norm(kp[4] - anvil) * (obj.minor_width / 2 + 0.004)
        target = np.array([center[0], center[1], top - 0.02])
    else:
        raise ValueError(f"unknown grasp type {kind!r}")

    if kind == "power":
        pre[18] = thumb_roll_towards(pre, shape, anchor + np.array([0.0, 0.0, -0.05]))
        closed[18] = pre[18]
    position = approach_until_contact(scene, shape, rot, pre, anchor, target, approach)
    if position is None:
        return None
    if kind != "lateral":  # now that the object is in reach, the thumb turns its sweep through it
        closed[18] = thumb_roll_towards(closed, shape, rot.T @ (target - position))
    posture = _close(scene, shape, rot, position, pre, closed)
    kp_world = local_keypoints(shape, posture) @ rot.T + position
    if not in_contact(scene.object_sd(kp_world), kind):
        return None
    return Grasp(kind, rot, position, approach, pre, posture)
