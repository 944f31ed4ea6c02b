"""The per-step retargeting problem (HOP Eq. 1) and two solvers for it.

    min_a  ½ Σ_i w_i ‖x_i − f_i(a)‖²  +  λ ‖a − φ‖²        subject to joint limits
           (keypoint term)               (smoothness term)

with f_i the forward kinematics of robot keypoint i and φ the joint state the simulator reached at
the previous step. Eq. 1 is a bound-constrained least-squares problem, so:

* `lm` (default): projected Levenberg-Marquardt on the residuals [√w (f(a) − x); √λ (a − φ)].
  f and its (K, 3, 23) Jacobian come from one MuJoCo kinematics pass over the same MJCF: for a
  hinge, ∂p/∂a_j = axis_j × (p − anchor_j), vectorised over keypoints and joints, so an iteration
  is a handful of numpy calls. Warm-started at the previous solution it converges in 1-3 steps.
* `nlopt`: NLopt low-storage BFGS (the paper's solver) with pinocchio gradients, kept as the
  reference: it needs ~40 objective evaluations per step for the same objective.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import mujoco
import nlopt
import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from lerobot_hop.robot import (
    NUM_JOINTS,
    RobotKinematics,
    joint_limits,
    joint_qpos_indices,
    load_mujoco_model,
    site_name,
)

SOLVERS = ("lm", "nlopt")


@dataclass
class OptimizerConfig:
    """λ is per rad² against ½ Σ w ‖·‖² in m²: λ = 1e-3 trades 1 cm² of weighted error against
    (0.22 rad)² of joint motion per step. `init_*` govern the first frame, solved from the
    randomised initial joint state in two stages: with `init_smoothness` as λ toward that state
    (so the solution stays in the initial state's inverse-kinematics branch instead of jumping, in
    near-undamped Gauss-Newton steps, to any branch, up to a full turn away), then with no
    smoothness term from there (0: the second stage alone, from the initial state).

    lm: stop after `max_iterations` steps, when the Gauss-Newton model predicts (before a trial
    point is evaluated) or a step achieves a decrease below `ftol_rel` of the objective, or when a
    step moves no joint by more than `xtol_abs`; `damping` is the initial Levenberg damping μ
    (raised ×10 on a rejected step, lowered ×0.3 on an accepted one). With 1e-5 the objective is
    on average at or below NLopt's 40-evaluation result.
    nlopt: at most `max_evals` objective evaluations per step, `nlopt_ftol_rel` and `xtol_abs`
    (with these it stops on the evaluation cap).
    """

    solver: str = "lm"
    smoothness: float = 1e-3  # λ
    init_smoothness: float = 1e-3
    ftol_rel: float = 1e-5
    xtol_abs: float = 1e-6
    max_iterations: int = 20
    init_max_iterations: int = 300
    damping: float = 1e-6
    max_evals: int = 40
    init_max_evals: int = 600
    nlopt_ftol_rel: float = 1e-6


class KeypointJacobian:
    """Robot keypoint positions f(a) (K, 3) and ∂f/∂a (K, 3, 23) from MuJoCo's kinematics of the
    robot alone (its qpos is the project's 23-joint vector)."""

    def __init__(self, robot_keypoints: tuple[str, ...]):
        self.model = load_mujoco_model()
        self.data = mujoco.MjData(self.model)
        if not np.array_equal(joint_qpos_indices(self.model), np.arange(NUM_JOINTS)):
            raise RuntimeError("the robot model's qpos is not the project's joint vector")
        self.sites = np.array([self.model.site(site_name(k)).id for k in robot_keypoints])
        self._jacobian = np.zeros((len(self.sites), 3, NUM_JOINTS))
        self._rows = list(zip(self._jacobian, self.sites.tolist(), strict=True))  # mj_jacSite fills these

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(K, 3) positions at q; `jacobian()` then refers to this q."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.sites]

    def jacobian(self) -> np.ndarray:
        """(K, 3, 23) at the q of the last `positions` call (a view, overwritten by the next call)."""
        m, d = self.model, self.data
        mujoco.mj_comPos(m, d)  # the joint axes mj_jacSite reads
        for rows, site in self._rows:
            mujoco.mj_jacSite(m, d, rows, None, site)
        return self._jacobian

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.positions(q), self.jacobian()


def eq1_objective(
    positions: np.ndarray, targets: np.ndarray, weights: np.ndarray, delta: np.ndarray, lam: float
):
    """Eq. 1's value for keypoint positions f(a), targets x, weights w and a − φ."""
    residual = positions - targets
    return 0.5 * float(np.sum(weights[:, None] * residual * residual)) + lam * float(delta @ delta)


@runtime_checkable
class Eq1Solver(Protocol):
    """What the retargeting loop needs of a solver (`make_optimizer` returns one of the two)."""

    evaluations: int  # objective evaluations so far (kinematics passes): the solver's cost

    def solve(
        self,
        targets: np.ndarray,
        previous: np.ndarray,
        warm_start: np.ndarray,
        smoothness: float | None = None,
        initial: bool = False,
        weights: np.ndarray | None = None,
    ) -> np.ndarray:
        """argmin_a of Eq. 1 for keypoint targets (K, 3) with φ = `previous`, from `warm_start`, within
        the joint limits; `smoothness` replaces λ, `initial` gives the first frame its larger budget,
        `weights` (K,) replace the configured ones for this step (e.g. contact-dependent)."""
        ...


class LevenbergMarquardt:
    """Eq. 1 by projected Levenberg-Marquardt: joints at a bound that the step would push out are
    held there, the rest take the damped Gauss-Newton step (a Cholesky solve), clipped to the
    limits; a step that does not lower the objective is retried with 10x the damping. Trial
    points cost one kinematics pass; the Jacobian is formed only where the next step starts."""

    def __init__(self, robot_keypoints: tuple[str, ...], weights: np.ndarray, config: OptimizerConfig):
        self.config = config
        self.kinematics = KeypointJacobian(robot_keypoints)
        self.weights = np.asarray(weights, dtype=np.float64)
        self.limits = joint_limits()
        self.evaluations = 0

    def _cost(self, a, targets, sw3, previous, lam) -> tuple[float, np.ndarray]:
        """Objective and √w-weighted flat residuals (3K,) at a."""
        self.evaluations += 1
        residual = sw3 * (self.kinematics.positions(a) - targets).reshape(-1)
        delta = a - previous
        return 0.5 * float(residual @ residual) + lam * float(delta @ delta), residual

    def solve(
        self,
        targets: np.ndarray,
        previous: np.ndarray,
        warm_start: np.ndarray,
        smoothness: float | None = None,
        initial: bool = False,
        weights: np.ndarray | None = None,
    ) -> np.ndarray:
        """`Eq1Solver.solve`."""
        cfg = self.config
        lam = cfg.smoothness if smoothness is None else smoothness
        sw3 = np.repeat(
            np.sqrt(self.weights if weights is None else np.asarray(weights, dtype=np.float64)), 3
        )
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        a = np.clip(warm_start, lo, hi)
        cost, residual = self._cost(a, targets, sw3, previous, lam)
        mu = cfg.damping
        for _ in range(cfg.init_max_iterations if initial else cfg.max_iterations):
            jac = self.kinematics.jacobian().reshape(-1, NUM_JOINTS) * sw3[:, None]  # at a
            grad = jac.T @ residual + 2.0 * lam * (a - previous)
            hess = jac.T @ jac
            free = ~(((a <= lo) & (grad > 0)) | ((a >= hi) & (grad < 0)))
            if not free.all():
                hess, grad = hess[np.ix_(free, free)], grad[free]
            hess.flat[:: len(grad) + 1] += 2.0 * lam
            while True:
                damped = hess.copy()
                damped.flat[:: len(grad) + 1] += mu
                _, step, info = dposv(damped, -grad)
                # the model's predicted decrease: too small to be worth a trial point, a is converged
                if info == 0 and -(grad @ step + 0.5 * step @ hess @ step) <= cfg.ftol_rel * cost:
                    return a
                candidate = a.copy()
                candidate[free] += step
                np.clip(candidate, lo, hi, out=candidate)
                new_cost, new_residual = self._cost(candidate, targets, sw3, previous, lam)
                if (info == 0 and new_cost <= cost) or mu > 1e3:
                    break
                mu *= 10.0
            if new_cost > cost:
                break
            moved, decrease = float(np.abs(candidate - a).max()), cost - new_cost
            a, cost, residual, mu = candidate, new_cost, new_residual, max(0.3 * mu, 1e-12)
            if decrease <= cfg.ftol_rel * cost or moved <= cfg.xtol_abs:
                break
        return a


class KeypointObjective:
    """Objective and gradient of the weighted keypoint term with pinocchio (the NLopt solver's f).

    The gradient comes from one `computeJointJacobians` pass: for a point p on joint chain S,
    ∂p/∂a_j = v_j + ω_j × p (world-frame joint twists), so it contracts residuals against the
    twists without ever forming the (K, 3, 23) Jacobian.
    """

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

    def value_and_grad(
        self, q: np.ndarray, targets: np.ndarray, weights: np.ndarray | None = None
    ) -> tuple[float, np.ndarray]:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        oMf = self.data.oMf
        p = np.array([oMf[f].translation for f in self.kinematics.frame_ids])
        d = p - targets
        r = (self.weights if weights is None else weights[:, None]) * d  # weighted residuals (K, 3)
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


class NloptLBFGS:
    """Eq. 1 with NLopt L-BFGS and a fixed evaluation budget (the paper's solver; the reference)."""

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
        opt.set_ftol_rel(self.config.nlopt_ftol_rel)
        opt.set_xtol_abs(self.config.xtol_abs)
        return opt

    def solve(
        self,
        targets: np.ndarray,
        previous: np.ndarray,
        warm_start: np.ndarray,
        smoothness: float | None = None,
        initial: bool = False,
        weights: np.ndarray | None = None,
    ) -> np.ndarray:
        """`Eq1Solver.solve`."""
        lam = self.config.smoothness if smoothness is None else smoothness
        opt = self._opts[self.config.init_max_evals if initial else self.config.max_evals]
        best = [np.inf, np.clip(warm_start, self.limits[:, 0], self.limits[:, 1])]

        def f(a: np.ndarray, grad: np.ndarray) -> float:
            self.evaluations += 1
            value, g = self.objective.value_and_grad(a, targets, weights)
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


def make_optimizer(
    robot_keypoints: tuple[str, ...], weights: np.ndarray, config: OptimizerConfig
) -> Eq1Solver:
    if config.solver not in SOLVERS:
        raise ValueError(f"optimizer.solver must be one of {SOLVERS}, got {config.solver!r}")
    solver = LevenbergMarquardt if config.solver == "lm" else NloptLBFGS
    return solver(robot_keypoints, weights, config)
