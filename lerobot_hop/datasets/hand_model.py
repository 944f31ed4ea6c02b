"""A kinematic 21-keypoint human hand (right hand) for the synthetic generator.

Hand frame: origin at the wrist, +x distal (towards the middle knuckle), +y radial (thumb side),
+z dorsal (back of the hand); the palm faces -z. Each finger is a planar chain from its knuckle
(MCP): abduction turns the chain's plane about z, flexions curl it towards the palm. The thumb is
a planar chain from its CMC keypoint whose plane can point anywhere (opposition). Bone lengths are
fixed per hand, so every pose of one hand has the same bone lengths exactly.

Posture vector (22 values): for index, middle, ring, little [abduction, mcp, pip, dip] (16), then
thumb [yaw, pitch, roll, cmc, mcp, ip] (6): yaw/pitch aim the thumb metacarpal (yaw from +x to +y
in the palm plane, pitch towards the palm), roll turns its flexion plane about that direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POSTURE_SIZE = 22
FINGER_SLICES = {
    name: slice(4 * i, 4 * i + 4) for i, name in enumerate(("index", "middle", "ring", "little"))
}
THUMB = slice(16, POSTURE_SIZE)
FINGER_KEYPOINTS = {
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "little": (17, 18, 19, 20),
}
THUMB_KEYPOINTS = (1, 2, 3, 4)

# Mean adult hand (hand length ~0.19 m), metres; from anthropometric MANO-like proportions.
_KNUCKLES = np.array(
    [[0.094, 0.026, 0.0], [0.096, 0.004, 0.0], [0.089, -0.015, -0.002], [0.080, -0.032, -0.005]]
)
_SPLAY = np.array([0.10, 0.0, -0.09, -0.20])  # rest direction of each finger about z, rad
_PHALANGES = np.array(
    [[0.041, 0.025, 0.022], [0.046, 0.029, 0.024], [0.043, 0.028, 0.023], [0.034, 0.021, 0.021]]
)
_THUMB_BASE = np.array([0.032, 0.022, -0.012])
_THUMB_BONES = np.array([0.040, 0.032, 0.029])


@dataclass(frozen=True)
class HandShape:
    """Bone geometry of one hand: a global size and small per-bone variation."""

    knuckles: np.ndarray  # (4, 3) MCP positions in the hand frame
    phalanges: np.ndarray  # (4, 3) proximal, middle, distal lengths of index..little
    thumb_base: np.ndarray  # (3,)
    thumb_bones: np.ndarray  # (3,)
    scale: float

    @classmethod
    def sample(cls, rng: np.random.Generator, scale_range: tuple[float, float] = (0.85, 1.15)) -> HandShape:
        s = float(rng.uniform(*scale_range))
        jitter = lambda shape: 1.0 + rng.uniform(-0.04, 0.04, size=shape)  # noqa: E731
        return cls(
            knuckles=_KNUCKLES * s * jitter((4, 1)),
            phalanges=_PHALANGES * s * jitter((4, 3)),
            thumb_base=_THUMB_BASE * s,
            thumb_bones=_THUMB_BONES * s * jitter(3),
            scale=s,
        )

    @classmethod
    def mean(cls) -> HandShape:
        return cls(_KNUCKLES.copy(), _PHALANGES.copy(), _THUMB_BASE.copy(), _THUMB_BONES.copy(), 1.0)


def _planar_chain(base: np.ndarray, d: np.ndarray, w: np.ndarray, lengths: np.ndarray, angles: np.ndarray):
    """Joints of a chain starting at base, bending in the plane (d, w): (..., len(lengths), 3)."""
    cumulative = np.cumsum(angles, axis=-1)
    steps = lengths[:, None] * (
        np.cos(cumulative)[..., None] * d[..., None, :] + np.sin(cumulative)[..., None] * w[..., None, :]
    )
    return base[..., None, :] + np.cumsum(steps, axis=-2)


def thumb_frame(posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thumb metacarpal direction d and in-plane bending direction w for postures (..., 22)."""
    yaw, pitch, roll = posture[..., 16], posture[..., 17], posture[..., 18]
    d = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)
    # roll 0: bend towards the palm side, within the plane through d and -z
    u = np.stack([np.sin(pitch) * np.cos(yaw), np.sin(pitch) * np.sin(yaw), np.cos(pitch)], axis=-1)
    u = -u  # perpendicular to d, pointing palmwards
    v = np.cross(d, u)
    w = np.cos(roll)[..., None] * u + np.sin(roll)[..., None] * v
    return d, w


def local_keypoints(shape: HandShape, posture: np.ndarray) -> np.ndarray:
    """Keypoints (..., 21, 3) in the hand frame for postures (..., 22)."""
    posture = np.asarray(posture, dtype=np.float64)
    out = np.zeros((*posture.shape[:-1], 21, 3))
    z = np.array([0.0, 0.0, 1.0])
    for i, (name, sl) in enumerate(FINGER_SLICES.items()):
        q = posture[..., sl]
        yaw = _SPLAY[i] + q[..., 0]
        d = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
        w = np.broadcast_to(-z, d.shape)
        base = np.broadcast_to(shape.knuckles[i], d.shape)
        ids = FINGER_KEYPOINTS[name]
        out[..., ids[0], :] = base
        out[..., ids[1] : ids[3] + 1, :] = _planar_chain(base, d, w, shape.phalanges[i], q[..., 1:4])
    d, w = thumb_frame(posture)
    base = np.broadcast_to(shape.thumb_base, d.shape)
    out[..., 1, :] = base
    out[..., 2:5, :] = _planar_chain(base, d, w, shape.thumb_bones, posture[..., 19:22])
    return out


def world_keypoints(
    shape: HandShape, posture: np.ndarray, rotation: np.ndarray, position: np.ndarray
) -> np.ndarray:
    """World keypoints (..., 21, 3): postures (..., 22), wrist rotations (..., 3, 3), positions (..., 3)."""
    local = local_keypoints(shape, posture)
    return np.einsum("...ij,...kj->...ki", rotation, local) + position[..., None, :]


def thumb_roll_towards(posture: np.ndarray, shape: HandShape, target: np.ndarray) -> float:
    """Roll angle that puts a hand-frame target point in the thumb's bending plane (bending towards it)."""
    d, _ = thumb_frame(posture)
    u_roll0 = thumb_frame(np.concatenate([posture[:18], [0.0], posture[19:]]))[1]
    v = np.cross(d, u_roll0)
    rel = target - shape.thumb_base
    rel = rel - rel.dot(d) * d
    return float(np.arctan2(rel.dot(v), rel.dot(u_roll0)))
