"""Small hand-object clips with known geometry, for tests of the clip model and the loaders."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_hop.datasets.hand_model import HandShape, local_keypoints

OPEN_HAND = np.concatenate([np.tile([0.0, 0.2, 0.2, 0.1], 4), [0.8, 0.5, 0.0, 0.1, 0.2, 0.2]])


def random_transform(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    out[:3, 3] = rng.normal(0.0, scale, size=3)
    return out


def hand_trajectory(
    t: int, start=(0.5, 0.0, 0.12), velocity=(0.0, 0.1, 0.05), fps: float = 30.0
) -> np.ndarray:
    """A real-sized open hand translating at constant velocity, palm down: (t, 21, 3) metres."""
    local = local_keypoints(HandShape.mean(), OPEN_HAND)
    flip = np.diag([1.0, -1.0, -1.0])  # palm down: hand z (dorsal) up
    times = np.arange(t) / fps
    return (local @ flip.T)[None] + np.asarray(start) + times[:, None, None] * np.asarray(velocity)


def object_trajectory(t: int, start=(0.55, 0.0, 0.05), spin: float = 1.0, fps: float = 30.0) -> np.ndarray:
    """An object turning about z at ``spin`` rad/s while rising 1 cm/s: (t, 4, 4)."""
    times = np.arange(t) / fps
    pose = np.tile(np.eye(4), (t, 1, 1))
    pose[:, :3, :3] = Rotation.from_rotvec(times[:, None] * [0.0, 0.0, spin]).as_matrix()
    pose[:, :3, 3] = np.asarray(start) + times[:, None] * [0.0, 0.0, 0.01]
    return pose


def box_points(n: int = 300, half=(0.03, 0.03, 0.05), seed: int = 0) -> np.ndarray:
    """Points on a box's surface, centred at the origin."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(n, 3))
    axis = rng.integers(0, 3, size=n)
    pts[np.arange(n), axis] = np.sign(pts[np.arange(n), axis])
    return pts * np.asarray(half)
