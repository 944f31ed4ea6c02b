"""One retargeting attempt: Eq. 1 per control step with the simulator in the loop, then pruning.

Step 0 solves the first frame from the randomised initial joint state without the smoothness term
(restarts from different initial states land in different inverse-kinematics branches) and places
the robot there at rest. Each later step k solves Eq. 1 with φ = the simulated joint state after
step k-1, executes the solution for one control step and measures how far the simulated keypoints
are from the targets. An attempt is pruned at the first step that touches a forbidden geom or
misses a target by more than `max_error`; with `early_stop` the rest of the clip is not simulated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lerobot_hop.datasets import HandObjectClip, Table
from lerobot_hop.features import NUM_POINTS
from lerobot_hop.retarget.mapping import HandMapping, MappingConfig
from lerobot_hop.retarget.optimizer import OptimizerConfig, StepOptimizer
from lerobot_hop.retarget.randomize import AttemptSetup, RandomizationConfig, sample_setup
from lerobot_hop.retarget.sim import RetargetScene, SimConfig
from lerobot_hop.robot import CONTROL_DT, CONTROL_FPS, SceneConfig


@dataclass
class PruneConfig:
    max_error: float = 0.03  # m, per keypoint, at every step
    early_stop: bool = True  # stop simulating an attempt once it is pruned


@dataclass
class RetargetConfig:
    """Everything that decides an attempt's outcome (the job adds clips, workers and output).

    time_scale: slow-motion factor. The clip is resampled at 20·s frames per second of its own
    time and replayed at 20 Hz. At s = 1 (real time) the hand servos (torque-limited to ~4.7 rad/s)
    keep up with human grasps; s = 2 helps a robot model with slower fingers or very fast clips.
    table_clearance: in frames where a target is below the clip's table top + this, all the
    frame's targets are raised together until none is (a rigid lift keeps the hand's shape;
    clamping single keypoints distorts it into unreachable poses). Human fingertip keypoints sit
    ~1 cm above a table they touch; the robot's 1.2 cm-radius fingertips would press into it and
    every such attempt would be pruned for a contact the human made on purpose.
    """

    mapping: MappingConfig = field(default_factory=MappingConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    prune: PruneConfig = field(default_factory=PruneConfig)
    num_points: int = NUM_POINTS
    time_scale: float = 1.0
    table_clearance: float = 0.02


def prepare_clip(clip: HandObjectClip, config: RetargetConfig) -> HandObjectClip:
    """Mirror a left hand, resample for `time_scale` and validate (raises ClipError)."""
    return clip.prepare(fps=CONTROL_FPS * config.time_scale, mirror_left=True)


@dataclass
class AttemptResult:
    """Metrics of every attempt; trajectories only for kept ones.

    Arrays are per control step k = 0..T-1: states[k] = φ[k] (simulated joint state after step k),
    actions[k] = the servo targets sent at step k (the Eq. 1 solution plus feed-forward),
    errors[k] = per-keypoint distances (K,) to the targets after step k,
    pointclouds[k] = object points in the base frame at frame k.
    """

    metrics: dict
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    errors: np.ndarray | None = None
    pointclouds: np.ndarray | None = None


def farthest_points(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of n well-spread points (farthest-point sampling from the point nearest the centroid):
    deterministic, and covers thin parts that uniform sampling of a few points can miss."""
    if len(points) <= n:
        return np.resize(np.arange(len(points)), n)
    chosen = [int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)


class ClipRetargeter:
    """Holds a prepared clip's targets, the optimiser and the scene, and runs attempts on it."""

    def __init__(self, clip: HandObjectClip, config: RetargetConfig):
        self.config = config
        self.clip = clip
        self.mapping = HandMapping(config.mapping)
        self.targets = self.mapping.targets(clip.keypoints)  # (T, K, 3), clip frame
        table = clip.table or Table()
        floor = table.height + config.table_clearance
        self.targets[..., 2] += np.maximum(floor - self.targets[..., 2].min(axis=1), 0.0)[:, None]
        self.optimizer = StepOptimizer(self.mapping.robot_keypoints, self.mapping.weights, config.optimizer)
        self.table_xy = table.center_xy
        hull = clip.object_vertices if clip.object_vertices is not None else clip.object_points
        scene = SceneConfig(
            table_center_xy=table.center_xy,
            table_height=table.height,
            table_half_size=(table.size_xy[0] / 2, table.size_xy[1] / 2),
        )
        self.scene = RetargetScene(hull, self.mapping.robot_keypoints, scene, config.sim)
        self.cloud_points = clip.object_points[farthest_points(clip.object_points, config.num_points)]
        self.pivot_xy = clip.object_pose[0, :2, 3].copy()

    def setup(self, seed: int) -> AttemptSetup:
        return sample_setup(seed, self.table_xy, self.pivot_xy, self.config.randomization)

    def run(self, setup: AttemptSetup) -> AttemptResult:
        cfg, scene, opt = self.config, self.scene, self.optimizer
        rot, trans = setup.placement[:3, :3], setup.placement[:3, 3]
        targets = self.targets @ rot.T + trans
        poses = setup.placement @ self.clip.object_pose
        n = len(targets)
        states, actions = np.zeros((n, 23)), np.zeros((n, 23))
        errors = np.zeros((n, targets.shape[1]))
        evaluations = opt.evaluations

        action = solution = opt.solve(
            targets[0], setup.q_init, setup.q_init, smoothness=0.0, max_evals=cfg.optimizer.init_max_evals
        )
        scene.reset(action, setup.table_xy, setup.table_yaw, poses[0])
        touched = scene.forbidden_contacts()
        reason, step = "", 0
        for k in range(n):
            if k > 0:
                previous, solution = solution, opt.solve(targets[k], states[k - 1], solution)
                action = scene.command(solution, previous, CONTROL_DT)
                touched = scene.step(action, poses[k])
            states[k], actions[k] = scene.joint_state, action
            errors[k] = np.linalg.norm(scene.keypoints - targets[k], axis=1)
            if not reason and touched:
                reason, step = "contact:" + "+".join(sorted(touched)), k
            elif not reason and errors[k].max() > cfg.prune.max_error:
                reason, step = "tracking", k
            if reason and cfg.prune.early_stop:
                break
        done = k + 1
        metrics = {
            **setup.metrics(),
            "kept": not reason,
            "reason": reason or "kept",
            "fail_step": step if reason else -1,
            "steps_simulated": done,
            "num_frames": n,
            "max_error": float(errors[:done].max()),
            "worst_keypoint": self.mapping.robot_keypoints[int(errors[:done].max(axis=0).argmax())],
            "mean_error": float(errors[:done].max(axis=1).mean()),
            "optimizer_evals": opt.evaluations - evaluations,
        }
        if reason:
            return AttemptResult(metrics)
        clouds = np.einsum("tij,pj->tpi", poses[:, :3, :3], self.cloud_points) + poses[:, None, :3, 3]
        return AttemptResult(metrics, states, actions, errors, clouds.astype(np.float32))
