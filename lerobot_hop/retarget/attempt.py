"""One retargeting attempt: Eq. 1 per control step with the simulator in the loop, then pruning.

The targets of Eq. 1 are the mapping's (`mapping.py`), with the fingertips moved onto the object
while the human touches it (the contact term, `contact.py`) and kept clear of the table.
Step 0 solves the first frame from the randomised initial joint state, first anchored to it (Eq. 1
with φ = that state), then without the smoothness term (restarts from different initial states
land in nearby inverse-kinematics solutions, in the initial state's branch), and places the robot
there at rest. Each later step k solves Eq. 1 with φ = the simulated joint state after
step k-1, executes the solution for one control step and measures how far the simulated keypoints
are from the targets and where the fingertips are relative to the object. An attempt is pruned at
the first step that touches a forbidden geom or misses a target by more than its limit (with
`early_stop` the rest of the clip is not simulated), or at the end when it kept too few of the
human's contact frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lerobot_hop.constants import CONTROL_DT, CONTROL_FPS
from lerobot_hop.datasets import HandObjectClip, Table
from lerobot_hop.features import NUM_POINTS
from lerobot_hop.retarget.contact import (
    HUMAN_TIPS,
    ROBOT_TIPS,
    ContactConfig,
    ContactTrace,
    SurfaceDistance,
    contact_metrics,
    contact_targets,
)
from lerobot_hop.retarget.depth import DepthCameraConfig, sample_camera
from lerobot_hop.retarget.mapping import HandMapping, MappingConfig
from lerobot_hop.retarget.optimizer import OptimizerConfig, make_optimizer
from lerobot_hop.retarget.randomize import AttemptSetup, RandomizationConfig, sample_setup
from lerobot_hop.retarget.sim import RetargetScene, SimConfig
from lerobot_hop.robot import SceneConfig


@dataclass
class PruneConfig:
    """When an attempt is dropped, besides touching a forbidden geom ("contact:<geom>").

    max_error: "tracking" when a fingertip is farther than this from its target at any step (m);
    max_hand_error: the same for the other human-mapped keypoints, whose targets are softer
    terms of Eq. 1 that the robot's different proportions cannot all meet (the forearm keypoint
    is a preference and is not checked);
    min_contact_preserved: "contact_lost" when the attempt keeps a smaller share of the human's
    contact frames (`contact.py`; None: off), decided at the step from which that share can no
    longer be reached (the human's contact frames are known from the clip);
    early_stop: stop simulating an attempt once it is pruned.
    """

    max_error: float = 0.03
    max_hand_error: float = 0.06
    min_contact_preserved: float | None = 0.8
    early_stop: bool = True


@dataclass
class RetargetConfig:
    """Everything that decides an attempt's outcome (the job adds clips, workers and output).

    time_scale: slow-motion factor. The clip is resampled at 20·s frames per second of its own
    time and replayed at 20 Hz. At s = 1 (real time) the hand servos (torque-limited to ~4.7 rad/s)
    keep up with human grasps; s = 2 helps a robot model with slower fingers or very fast clips.
    table_clearance: fingertip targets are kept at least this far above the clip's table top.
    Human fingertip keypoints sit ~1 cm above a table they touch; the robot's 1.2 cm-radius
    fingertips would press into it and every such attempt would be pruned for a contact the
    human made on purpose.
    palm_clearance: in frames where another hand target is below the table top + this, those
    targets are raised together until none is (a rigid lift keeps the hand's shape).
    depth: also render a depth image of every step of a kept attempt, from the tasks' depth camera
    carried to the attempt's table and jittered within `camera` (`depth.py`); the camera pose goes
    into the attempt's metrics. Rendering replays the kept states, so it changes no outcome.
    """

    mapping: MappingConfig = field(default_factory=MappingConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    prune: PruneConfig = field(default_factory=PruneConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    num_points: int = NUM_POINTS
    time_scale: float = 1.0
    table_clearance: float = 0.02
    palm_clearance: float = 0.04
    depth: bool = False
    camera: DepthCameraConfig = field(default_factory=DepthCameraConfig)


def prepare_clip(clip: HandObjectClip, config: RetargetConfig) -> HandObjectClip:
    """Mirror a left hand, resample for `time_scale` and validate (raises ClipError)."""
    return clip.prepare(fps=CONTROL_FPS * config.time_scale, mirror_left=True)


@dataclass
class AttemptResult:
    """Metrics of every attempt; trajectories only for kept ones.

    Arrays are per control step k = 0..T-1: states[k] = φ[k] (simulated joint state after step k),
    actions[k] = the servo targets sent at step k (the Eq. 1 solution plus feed-forward),
    errors[k] = fingertip distances (4,) to their targets after step k (thumb, index, middle, ring),
    pointclouds[k] = object points in the base frame at frame k,
    contacts[k] = the (4, 4) `ContactTrace.arrays()` row of frame k (fingers x measures),
    depth[k] = the (S, S) uint8 depth image of the state after step k (with `RetargetConfig.depth`).
    """

    metrics: dict
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    errors: np.ndarray | None = None
    pointclouds: np.ndarray | None = None
    contacts: np.ndarray | None = None
    depth: np.ndarray | None = None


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


@dataclass
class Rollout:
    """One attempt as the simulator executed it: per-frame arrays (valid up to `done`) and the verdict."""

    poses: np.ndarray  # (T, 4, 4) object poses in the scene
    placement: np.ndarray  # (4, 4) the clip's placement on the table
    states: np.ndarray  # (T, 23) joint positions reached
    actions: np.ndarray  # (T, 23) joint targets commanded
    errors: np.ndarray  # (T, K) keypoint distances to their targets
    tips: np.ndarray  # (T, 4, 3) robot fingertip positions
    depths: np.ndarray  # (T, 4) fingertip penetration of the object
    evaluations: int  # the solver's objective evaluations for this attempt
    reason: str = ""  # why it was pruned ("" if kept)
    fail_step: int = -1
    done: int = 0  # frames simulated
    trace: ContactTrace | None = None


class ClipRetargeter:
    """Holds a prepared clip's targets, the optimiser and the scene, and runs attempts on it."""

    def __init__(self, clip: HandObjectClip, config: RetargetConfig):
        self.config = config
        self.clip = clip
        self.mapping = HandMapping(config.mapping)
        self.human_tips = clip.keypoints[:, list(HUMAN_TIPS)]  # raw, for the contact term and measure
        self.surface = SurfaceDistance(clip.object_points)
        self.human_contact = self.surface(self.human_tips, clip.object_pose) < config.contact.human_threshold
        table = clip.table or Table()
        self.targets = self._targets(clip, table.height)  # (T, K, 3), clip frame
        # Tracking limit per keypoint: fingertips, the other human keypoints, the forearm (none).
        limits = [config.prune.max_hand_error] * len(self.mapping.human) + [np.inf] * self.mapping.forearm
        self.error_limits = np.array(limits)
        self.error_limits[self.mapping.tip_columns] = config.prune.max_error
        self.optimizer = make_optimizer(self.mapping.robot_keypoints, self.mapping.weights, config.optimizer)
        self.table_xy, self.table_height = table.center_xy, table.height
        hull = clip.object_vertices if clip.object_vertices is not None else clip.object_points
        scene = SceneConfig(
            table_center_xy=table.center_xy,
            table_height=table.height,
            table_half_size=(table.size_xy[0] / 2, table.size_xy[1] / 2),
        )
        self.scene = RetargetScene(hull, self.mapping.robot_keypoints, scene, config.sim, ROBOT_TIPS)
        self.cloud_points = clip.object_points[farthest_points(clip.object_points, config.num_points)]
        self.pivot_xy = clip.object_pose[0, :2, 3].copy()

    def _targets(self, clip: HandObjectClip, table_height: float) -> np.ndarray:
        """Eq. 1's targets: the mapping, the contact term on the fingertips, the table rules."""
        cfg, tips = self.config, self.mapping.tip_columns
        targets = self.mapping.targets(clip.keypoints)
        if cfg.contact.target_offset is not None:
            targets[:, tips] = contact_targets(
                self.surface,
                self.human_tips,
                clip.object_pose,
                cfg.contact.target_within,
                cfg.contact.target_offset,
            )[0]
        hand = np.delete(targets, tips, axis=1)
        hand[..., 2] += np.maximum(table_height + cfg.palm_clearance - hand[..., 2].min(axis=1), 0.0)[:, None]
        others = np.setdiff1d(np.arange(targets.shape[1]), tips)
        targets[:, others] = hand
        targets[:, tips, 2] = np.maximum(targets[:, tips, 2], table_height + cfg.table_clearance)
        return targets

    def setup(self, seed: int) -> AttemptSetup:
        return sample_setup(seed, self.table_xy, self.pivot_xy, self.config.randomization)

    def run(self, setup: AttemptSetup) -> AttemptResult:
        """Execute the clip in the simulator from `setup`, then judge the rollout: its metrics always,
        its trajectory (and depth images) only when every prune rule let it through."""
        rollout = self._simulate(setup)
        metrics = {**setup.metrics(), **self._metrics(rollout)}
        if rollout.reason:
            return AttemptResult(metrics)
        return self._result(setup, rollout, metrics)

    def _simulate(self, setup: AttemptSetup) -> Rollout:
        """The step loop: solve Eq. 1 per frame (warm-started), command the simulator, record what it
        reached, and apply the prune rules as it goes (stopping at the first with `early_stop`)."""
        cfg, scene, opt = self.config, self.scene, self.optimizer
        rot, trans = setup.placement[:3, :3], setup.placement[:3, 3]
        targets = self.targets @ rot.T + trans
        poses = setup.placement @ self.clip.object_pose
        n = len(targets)
        rollout = Rollout(
            poses=poses,
            placement=setup.placement,
            states=np.zeros((n, 23)),
            actions=np.zeros((n, 23)),
            errors=np.zeros((n, targets.shape[1])),
            tips=np.zeros((n, len(ROBOT_TIPS), 3)),
            depths=np.zeros((n, len(ROBOT_TIPS))),
            evaluations=opt.evaluations,
        )
        start, anchor = setup.q_init, cfg.optimizer.init_smoothness
        if anchor > 0:
            start = opt.solve(targets[0], start, start, smoothness=anchor, initial=True)
        action = solution = previous = opt.solve(targets[0], start, start, smoothness=0.0, initial=True)
        scene.reset(action, setup.table_xy, setup.table_yaw, poses[0])
        touched = scene.forbidden_contacts()
        floor = cfg.prune.min_contact_preserved
        may_lose = np.inf if floor is None else (1.0 - floor) * self.human_contact.sum()
        lost = 0
        for k in range(n):
            if k > 0:
                # warm start: the previous solution moved on at its own velocity
                previous, solution = (
                    solution,
                    opt.solve(targets[k], rollout.states[k - 1], 2 * solution - previous),
                )
                action = scene.command(solution, previous, CONTROL_DT)
                touched = scene.step(action, poses[k])
            rollout.states[k], rollout.actions[k] = scene.joint_state, action
            rollout.errors[k] = np.linalg.norm(scene.keypoints - targets[k], axis=1)
            rollout.tips[k], rollout.depths[k] = scene.tip_positions, scene.tip_penetration()
            if self.human_contact[k].any() and np.isfinite(may_lose):
                near = self.surface.at(rollout.tips[k], poses[k]) < cfg.contact.robot_threshold
                lost += int(np.sum(self.human_contact[k] & ~near))
            if not rollout.reason:
                rollout.reason = self._prune_reason(touched, rollout.errors[k], lost > may_lose)
                rollout.fail_step = k if rollout.reason else -1
            if rollout.reason and cfg.prune.early_stop:
                break
        rollout.done = k + 1
        rollout.evaluations = opt.evaluations - rollout.evaluations
        return rollout

    def _prune_reason(self, touched: set[str], errors: np.ndarray, contact_lost: bool) -> str:
        """Why a step prunes the attempt ("" if it does not): the robot touched the table or floor,
        a keypoint left its error limit, or more of the human's contact frames were lost than allowed."""
        if touched:
            return "contact:" + "+".join(sorted(touched))
        if np.any(errors > self.error_limits):
            return "tracking"
        return "contact_lost" if contact_lost else ""

    def _metrics(self, rollout: Rollout) -> dict:
        """Tracking and contact fidelity of the simulated steps (what `summary.json` aggregates)."""
        done, errors = rollout.done, rollout.errors
        tip_errors = errors[:done, self.mapping.tip_columns]
        hand = np.setdiff1d(np.flatnonzero(np.isfinite(self.error_limits)), self.mapping.tip_columns)
        worst = int((errors[:done] / self.error_limits).max(axis=0).argmax())
        rot, trans = rollout.placement[:3, :3], rollout.placement[:3, 3]
        human_tips = self.human_tips[:done] @ rot.T + trans
        rollout.trace = ContactTrace.measure(
            self.surface, human_tips, rollout.tips[:done], rollout.poses[:done], rollout.depths[:done]
        )
        return {
            "kept": not rollout.reason,
            "reason": rollout.reason or "kept",
            "fail_step": rollout.fail_step,
            "steps_simulated": done,
            "num_frames": len(errors),
            "max_error": float(tip_errors.max()),
            "mean_error": float(tip_errors.max(axis=1).mean()),
            "max_hand_error": float(errors[:done, hand].max()) if hand.size else 0.0,
            "worst_keypoint": self.mapping.robot_keypoints[worst],
            "optimizer_evals": rollout.evaluations,
            **contact_metrics(rollout.trace, self.config.contact),
        }

    def _result(self, setup: AttemptSetup, rollout: Rollout, metrics: dict) -> AttemptResult:
        """A kept attempt's trajectory: object clouds, fingertip errors and (with `depth`) depth images."""
        poses = rollout.poses
        clouds = np.einsum("tij,pj->tpi", poses[:, :3, :3], self.cloud_points) + poses[:, None, :3, 3]
        depth = None
        if self.config.depth:
            camera = sample_camera(
                setup.seed, setup.table_xy, setup.table_yaw, self.table_height, self.config.camera
            )
            depth = self.scene.depth_images(rollout.states, poses, camera)
            metrics.update(camera.metrics())
        tip_errors = rollout.errors[:, self.mapping.tip_columns]
        clouds = clouds.astype(np.float32)
        return AttemptResult(
            metrics, rollout.states, rollout.actions, tip_errors, clouds, rollout.trace.arrays(), depth
        )
