"""Keypoint forward kinematics and Jacobians with pinocchio (the retargeting optimiser's f(a)).

One `computeJointJacobians` pass gives every keypoint's position and translational Jacobian, so
an objective over K keypoints costs one FK plus K frame lookups.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from lerobot_hop.robot.keypoints import ROBOT_KEYPOINTS, site_name
from lerobot_hop.robot.model import NUM_JOINTS, load_pinocchio_model


class RobotKinematics:
    """FK of named robot keypoints, in the robot base frame (= world frame of the MJCF)."""

    def __init__(self, keypoints: Sequence[str] = ROBOT_KEYPOINTS):
        self.model = load_pinocchio_model()
        self.data = self.model.createData()
        self.keypoints = tuple(keypoints)
        missing = [k for k in self.keypoints if not self.model.existFrame(site_name(k))]
        if missing:
            raise KeyError(f"unknown robot keypoints {missing}; known: {ROBOT_KEYPOINTS}")
        self.frame_ids = [self.model.getFrameId(site_name(k)) for k in self.keypoints]

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(K, 3) keypoint positions for joint vector q (23,)."""
        pin.framesForwardKinematics(self.model, self.data, self._check(q))
        return np.array([self.data.oMf[f].translation for f in self.frame_ids])

    def positions_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) positions and (K, 3, 23) d position / d q."""
        q = self._check(q)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        positions = np.array([self.data.oMf[f].translation for f in self.frame_ids])
        jacobians = np.array(
            [
                pin.getFrameJacobian(self.model, self.data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                for f in self.frame_ids
            ]
        )
        return positions, jacobians

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """4x4 world-from-frame transform of any pinocchio frame (body or keypoint site)."""
        pin.framesForwardKinematics(self.model, self.data, self._check(q))
        return self.data.oMf[self.model.getFrameId(frame)].homogeneous.copy()

    @staticmethod
    def _check(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (NUM_JOINTS,):
            raise ValueError(f"expected a ({NUM_JOINTS},) joint vector, got shape {q.shape}")
        return q
