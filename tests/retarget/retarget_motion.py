"""Known-answer clips: a smooth robot joint trajectory, its FK keypoints turned into a human-sized
hand by the inverse of the mapping (`humanize`), and a small ball the hand reaches over.

With the `fingertips="robot_hand"` mapping (`test_engine.ROBOT_HAND`) the targets are exactly the
robot's own keypoints along the trajectory, so any tracking error is the optimiser's or the
simulator's.
"""

from __future__ import annotations

import numpy as np

from lerobot_hop.datasets import ClipSource, HandObjectClip, Table
from lerobot_hop.retarget.mapping import HUMAN_KEYPOINTS, humanize
from lerobot_hop.robot import HUMAN_TO_ROBOT, RobotKinematics, home_qpos

ARM_DELTA = np.array([0.25, 0.45, 0.0, 0.25, 0.1, -0.1, 0.2])


def robot_motion(num_frames: int = 60, reach: float = 1.0, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """(T, 23) smooth joints: the arm reaches forward and down, fingers close; thj0 stays put."""
    s = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, num_frames))[:, None]
    q = np.tile(home_qpos(), (num_frames, 1))
    q[:, :7] += reach * s * ARM_DELTA
    fingers = [8, 9, 10, 12, 13, 14, 16, 17, 18, 20, 21, 22]
    q[:, fingers] += 0.5 * s
    rng = np.random.default_rng(seed)
    q[:, :7] += rng.normal(0.0, noise, (num_frames, 7))
    return q


def ball_points(radius: float = 0.03, n: int = 400, seed: int = 0) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def motion_clip(
    q: np.ndarray,
    name: str = "motion",
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    drift: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ball_gap: float = 0.02,
    keypoint_noise: float = 0.0,
    seed: int = 0,
) -> HandObjectClip:
    """A 20 fps clip whose hand follows FK(q) (+ `offset`, + `drift` growing linearly from 0) to a
    still ball that ends up beside the robot's ring finger, `ball_gap` clear of it (and within
    reach of the human little finger)."""
    kin = RobotKinematics(tuple(HUMAN_TO_ROBOT[h] for h in HUMAN_KEYPOINTS))
    ramp = np.linspace(0.0, 1.0, len(q))[:, None, None] * np.asarray(drift)
    robot = np.array([kin.positions(qk) for qk in q]) + np.asarray(offset) + ramp
    human = humanize(robot)
    human += np.random.default_rng(seed).normal(0.0, keypoint_noise, human.shape)
    final = dict(zip(HUMAN_KEYPOINTS, robot[-1], strict=True))
    lateral = (final[13] - final[9]) / np.linalg.norm(final[13] - final[9])
    radius = 0.03
    pose = np.tile(np.eye(4), (len(q), 1, 1))
    pose[:, :3, 3] = final[14] + lateral * (0.014 + ball_gap + radius)
    return HandObjectClip(
        keypoints=human,
        timestamps=np.arange(len(q)) / 20.0,
        object_points=ball_points(radius, seed=seed),
        object_pose=pose,
        source=ClipSource(dataset="motion", sequence_id=name, object_name="ball"),
        table=Table(),
    )
