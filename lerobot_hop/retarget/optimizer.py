"""The per-step retargeting problem (HOP Eq. 1), solved with NLopt L-BFGS and analytic gradients.

    min_a  ½ Σ_i w_i ‖x_i − f_i(a)‖² + λ ‖a − φ‖²   subject to joint limits,

with f_i the pinocchio FK of robot keypoint i and φ the joint state the simulator reached at the
previous step. The gradient comes from one `computeJointJacobians` pass: for a point p on joint
chain S, ∂p/∂a_j = v_j + ω_j × p (world-frame joint twists), so the gradient contracts residuals
against the twists without ever forming the (K, 3, 23) Jacobian.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import nlopt
import numpy as np
import pinocchio as pin

from lerobot_hop.robot import NUM_JOINTS, RobotKinematics, joint_limits


@dataclass
class OptimizerConfig:
    """λ is per rad² against ½ Σ w ‖·‖² in m²: λ = 1e-3 trades 1 cm² of weighted error against
    (0.22 rad)² of joint motion per step; `init_*` govern the first frame, solved from the
    randomised initial joint state without the smoothness term."""

    smoothness: float = 1e-3  # λ
    max_evals: int = 40
    ftol_rel: float = 1e-6
    xtol_abs: float = 1e-6
    init_max_evals: int = 600


class KeypointObjective:
    """Positions, objective and gradient of the weighted keypoint term for targets x (K, 3)."""

    def __init__(self, robot_keypoints: tuple[str, ...], weights: np.ndarray):
        self.kinematics = RobotKinematics(robot_keypoints)
        self.model, self.data = self.kinematics.model, self.kinematics.data
        self.weights = np.asarray(weights, dtype=np.float64)[:, None]
        # mask[k, j] = 1 when joint j moves keypoint k (j is on the keypoint's kinematic chain).
        self.mask = np.zeros((len(robot_keypoints), self.model.nv))
        for k, frame in enumerate(self.kinematics.frame_ids):
            for joint in self.model.supports[self.model.frames[frame].parentJoint]:
                if joint > 0:
                    self.mask[k, self.model.idx_vs[joint]] = 1.0

    def positions(self, q: np.ndarray) -> np.ndarray:
        return self.kinematics.positions(q)

    def value_and_grad(self, q: np.ndarray, targets: np.ndarray) -> tuple[float, np.ndarray]:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        oMf = self.data.oMf
        p = np.array([oMf[f].translation for f in self.kinematics.frame_ids])
        d = p - targets
        r = self.weights * d  # weighted residuals (K, 3)
        # g_j = Σ_k mask_kj (v_j · r_k + ω_j · (p_k × r_k)): sum over keypoints first, then one
        # (nv, 3) dot per joint. J is (6, nv): linear then angular, world frame at the origin.
        twists = self.data.J
        sums = self.mask.T @ np.hstack([r, _cross(p, r)])  # (nv, 6)
        grad = np.einsum("ij,ji->i", sums, twists)
        return 0.5 * float(np.vdot(r, d)), grad


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b for (K, 3) arrays (np.cross costs several times more at this size)."""
    a0, a1, a2 = a.T
    b0, b1, b2 = b.T
    return np.column_stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class StepOptimizer:
    """Solves Eq. 1 for one control step, warm-started from the previous step's solution."""

    def __init__(self, robot_keypoints: tuple[str, ...], weights: np.ndarray, config: OptimizerConfig):
        self.config = config
        self.objective = KeypointObjective(robot_keypoints, weights)
        self.limits = joint_limits()
        self.evaluations = 0
        self._opts = {budget: self._make(budget) for budget in {config.max_evals, config.init_max_evals}}

    def _make(self, max_evals: int) -> nlopt.opt:
        opt = nlopt.opt(nlopt.LD_LBFGS, NUM_JOINTS)
        opt.set_lower_bounds(self.limits[:, 0])
        opt.set_upper_bounds(self.limits[:, 1])
        opt.set_maxeval(max_evals)
        opt.set_ftol_rel(self.config.ftol_rel)
        opt.set_xtol_abs(self.config.xtol_abs)
        return opt

    def solve(
        self,
        targets: np.ndarray,
        previous: np.ndarray,
        warm_start: np.ndarray,
        smoothness: float | None = None,
        max_evals: int | None = None,
    ) -> np.ndarray:
        """argmin_a of Eq. 1 for targets (K, 3), φ = `previous`, starting the search at `warm_start`."""
        lam = self.config.smoothness if smoothness is None else smoothness
        opt = self._opts[max_evals or self.config.max_evals]
        best = [np.inf, np.clip(warm_start, self.limits[:, 0], self.limits[:, 1])]

        def f(a: np.ndarray, grad: np.ndarray) -> float:
            self.evaluations += 1
            value, g = self.objective.value_and_grad(a, targets)
            delta = a - previous
            value += lam * float(delta @ delta)
            if grad.size:
                grad[:] = g + 2.0 * lam * delta
            if value < best[0]:
                best[0], best[1] = value, a.copy()
            return value

        opt.set_min_objective(f)
        # L-BFGS may stop on round-off near the optimum; the best point seen is kept either way.
        with contextlib.suppress(nlopt.RoundoffLimited):
            opt.optimize(best[1].copy())
        return best[1]
