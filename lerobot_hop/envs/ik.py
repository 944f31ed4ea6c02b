"""Arm inverse kinematics for the scripted experts: damped least squares on a hand frame's pose.

The pinocchio model is parsed from the same MJCF MuJoCo simulates, so a solved joint vector puts
the simulated hand where the expert planned it. Only the 7 arm joints move; the hand joints are
carried through because the palm frame does not depend on them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from lerobot_hop.robot import ARM_JOINTS, PALM_BODY, joint_limits, load_pinocchio_model

NUM_ARM = len(ARM_JOINTS)


class ArmIK:
    """Solves q_arm so that `frame` reaches a 4x4 world pose; warm-started from the previous answer."""

    def __init__(
        self,
        frame: str = PALM_BODY,
        damping: float = 1e-3,
        rotation_weight: float = 0.3,
        rest: np.ndarray | None = None,
        rest_gain: float = 0.05,
    ):
        self.model = load_pinocchio_model()
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(frame)
        self.damping = damping
        self.weights = np.array([1.0, 1.0, 1.0, rotation_weight, rotation_weight, rotation_weight])
        self.limits = joint_limits()[:NUM_ARM]
        # Redundancy (7 joints, 6 constraints) is resolved toward a rest posture, which keeps
        # consecutive solutions on one smooth branch instead of wandering through the null space.
        self.rest = None if rest is None else np.asarray(rest, dtype=np.float64)[:NUM_ARM]
        self.rest_gain = rest_gain

    def pose(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame].homogeneous.copy()

    def solve(
        self, q: np.ndarray, target: np.ndarray, iterations: int = 30, tolerance: float = 1e-4
    ) -> np.ndarray:
        """Joint vector (23,) equal to q except for the arm joints, which reach `target`."""
        q = np.array(q, dtype=np.float64)
        goal = pin.SE3(
            np.asarray(target[:3, :3], dtype=np.float64), np.asarray(target[:3, 3], dtype=np.float64)
        )
        for _ in range(iterations):
            pin.framesForwardKinematics(self.model, self.data, q)
            current = self.data.oMf[self.frame]
            # world-aligned error at the frame origin: translation, then rotation vector
            rotation = current.rotation
            error = np.concatenate(
                [goal.translation - current.translation, rotation @ pin.log3(rotation.T @ goal.rotation)]
            )
            error *= self.weights
            if np.linalg.norm(error) < tolerance:
                break
            jacobian = (
                pin.computeFrameJacobian(
                    self.model, self.data, q, self.frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                )[:, :NUM_ARM]
                * self.weights[:, None]
            )
            pseudo_inverse = jacobian.T @ np.linalg.inv(jacobian @ jacobian.T + self.damping * np.eye(6))
            step = pseudo_inverse @ error
            if self.rest is not None:
                step += (np.eye(NUM_ARM) - pseudo_inverse @ jacobian) @ (
                    self.rest_gain * (self.rest - q[:NUM_ARM])
                )
            q[:NUM_ARM] = np.clip(
                q[:NUM_ARM] + np.clip(step, -0.2, 0.2), self.limits[:, 0], self.limits[:, 1]
            )
        return q

    def pose_error(self, q: np.ndarray, target: np.ndarray) -> float:
        """Weighted pose error (m, with rotation_weight m/rad) of q's frame from `target`."""
        pose = self.pose(q)
        turn = pin.log3(pose[:3, :3].T @ np.asarray(target[:3, :3], dtype=np.float64))
        return float(np.linalg.norm(np.concatenate([target[:3, 3] - pose[:3, 3], self.weights[3] * turn])))

    def nearest_turn(self, solution: np.ndarray, q: np.ndarray) -> np.ndarray:
        """`solution` with each arm joint moved by whole turns (2 pi: the same pose) to the value nearest
        q within its limits: the xArm's roll joints span two turns, and a solution a turn away would
        spin the wrist around once on the way."""
        solution = np.array(solution, dtype=np.float64)
        arm, low, high = solution[:NUM_ARM], self.limits[:, 0], self.limits[:, 1]
        nearest = arm - 2 * np.pi * np.round((arm - np.asarray(q, dtype=np.float64)[:NUM_ARM]) / (2 * np.pi))
        solution[:NUM_ARM] = np.where((nearest >= low) & (nearest <= high), nearest, arm)
        return solution

    def reach(self, q: np.ndarray, target: np.ndarray, iterations: int = 300) -> np.ndarray:
        """A far pose's solution, solved from q and from q with a wrist roll joint (5 or 7) turned by
        +-1 rad, the best kept (the nearest to q among equally good ones): descending from q alone can
        slide joint 6 into its limit short of a hand turned over, where a nearby start finds the
        solution on the same branch."""
        starts = [np.array(q, dtype=np.float64)]
        for joint in (4, 6):
            for turn in (-1.0, 1.0):
                start = starts[0].copy()
                start[joint] += turn
                starts.append(start)
        solutions = [self.solve(start, target, iterations=iterations) for start in starts]
        solutions = [self.nearest_turn(solution, q) for solution in solutions]
        return min(
            solutions,
            key=lambda s: (round(self.pose_error(s, target), 3), float(np.abs(s - q)[:NUM_ARM].sum())),
        )
