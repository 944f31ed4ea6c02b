"""Interaction fidelity: does the robot touch the object where and when the human did?

The measure needs nothing but the clip and the robot's fingertip positions. Per finger and frame:

* a human contact frame: the human fingertip keypoint within `human_threshold` (1 cm) of the
  object's surface points at that frame's pose (keypoints sit ~8 mm inside a touching finger);
* preserved: the robot's tip site within `robot_threshold` (1.5 cm) of the same points (the
  Allegro's tip sites sit 6-12 mm inside its 12 mm-radius fingertips);
* penetration: how deep the robot fingertip's collision geometry is inside the object (measured
  by the simulator, see `RetargetScene.tip_penetration`), 0 when it is outside;
* tip error: robot tip site to the raw human fingertip keypoint, in every frame.

Fingers are in `FINGERS` order (thumb, index, middle, ring); the human little finger has no
robot counterpart and is not counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

FINGERS = ("thumb", "index", "middle", "ring")
HUMAN_TIPS = (4, 8, 12, 16)  # MANO order
ROBOT_TIPS = ("th_tip", "ff_tip", "mf_tip", "rf_tip")  # the robot keypoints of the same fingers


@dataclass
class ContactConfig:
    """Thresholds of the measure, and the contact term of the objective (`contact_targets`):
    while a human tip is within `target_within` of the surface, its robot tip's target is the
    nearest surface point `target_offset` out (None: the robot tip targets the human tip)."""

    human_threshold: float = 0.01  # m: a human tip this close to the surface points touches
    robot_threshold: float = 0.015  # m: the robot tip site this close keeps the contact
    target_within: float = 0.01
    target_offset: float | None = 0.002


class SurfaceDistance:
    """Distance from points to an object's surface points, at the object's pose per frame."""

    def __init__(self, object_points: np.ndarray):
        self.tree = cKDTree(np.asarray(object_points, dtype=np.float64))

    def __call__(self, points: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """points (T, N, 3) in the world, poses (T, 4, 4) world-from-object -> (T, N) distances."""
        return self.tree.query(self._local(points, poses).reshape(-1, 3))[0].reshape(points.shape[:2])

    def at(self, points: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """(N,) distances of world points (N, 3) to the surface at one pose (4, 4)."""
        return self.tree.query((points - pose[:3, 3]) @ pose[:3, :3])[0]

    def nearest(self, points: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, N) distances and (T, N, 3) the nearest surface points, in the world."""
        distance, index = self.tree.query(self._local(points, poses).reshape(-1, 3))
        nearest = self.tree.data[index].reshape(points.shape)
        rot, trans = poses[:, :3, :3], poses[:, :3, 3]
        return distance.reshape(points.shape[:2]), np.einsum("tij,tnj->tni", rot, nearest) + trans[:, None]

    @staticmethod
    def _local(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
        return np.einsum("tji,tnj->tni", poses[:, :3, :3], points - poses[:, None, :3, 3])  # R^T (p - t)


def contact_targets(
    surface: SurfaceDistance, tips: np.ndarray, poses: np.ndarray, threshold: float, offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """Fingertip targets that keep the human's contacts: where a human tip (T, F, 3) is within
    `threshold` of the surface, the target is its nearest surface point moved `offset` out
    along the point-to-tip direction (the local outward normal), elsewhere the tip itself.
    An offset below the robot fingertip's radius asks the simulated finger to press on the
    object, which its collision geometry stops at the surface. Returns targets and the (T, F)
    contact mask."""
    distance, nearest = surface.nearest(tips, poses)
    touching = distance < threshold
    normal = (tips - nearest) / np.maximum(distance, 1e-9)[..., None]
    return np.where(touching[..., None], nearest + offset * normal, tips), touching


@dataclass
class ContactTrace:
    """Per frame and finger (T, 4): human and robot tip distances to the surface points, the
    fingertip penetration depth and the robot-to-human tip error."""

    human_distance: np.ndarray
    robot_distance: np.ndarray
    penetration: np.ndarray
    tip_error: np.ndarray

    @classmethod
    def measure(
        cls,
        surface: SurfaceDistance,
        human_tips: np.ndarray,
        robot_tips: np.ndarray,
        poses: np.ndarray,
        penetration: np.ndarray,
    ) -> ContactTrace:
        """human_tips, robot_tips (T, 4, 3) world; poses (T, 4, 4); penetration (T, 4) m."""
        return cls(
            surface(human_tips, poses),
            surface(robot_tips, poses),
            np.asarray(penetration, dtype=np.float64),
            np.linalg.norm(robot_tips - human_tips, axis=-1),
        )

    def arrays(self) -> np.ndarray:
        """(T, 4, 4) float32 stack [human_distance, robot_distance, penetration, tip_error]."""
        return np.stack(
            [self.human_distance, self.robot_distance, self.penetration, self.tip_error], -1
        ).astype(np.float32)

    @classmethod
    def from_arrays(cls, stacked: np.ndarray) -> ContactTrace:
        return cls(*np.moveaxis(np.asarray(stacked, dtype=np.float64), -1, 0))

    @classmethod
    def concatenate(cls, traces: list[ContactTrace]) -> ContactTrace:
        fields = ("human_distance", "robot_distance", "penetration", "tip_error")
        empty = np.zeros((0, len(FINGERS)))
        return cls(*(np.concatenate([getattr(t, f) for t in traces] or [empty]) for f in fields))


def contact_metrics(trace: ContactTrace, config: ContactConfig) -> dict:
    """Flat metrics of one trace (an attempt, or all kept attempts concatenated).

    contact_preserved[_<finger>]: share of human contact frames with the robot tip near the
    surface (None where the human never touched with that finger); contact_frames[_<finger>]:
    how many human contact frames there were; contact_distance_*_m and penetration_p95_m over
    the human contact frames of all fingers; tip_error_*_m over every frame and finger.
    """
    touching = trace.human_distance < config.human_threshold
    kept = touching & (trace.robot_distance < config.robot_threshold)
    out: dict = {"contact_frames": int(touching.sum())}
    out["contact_preserved"] = float(kept.sum() / touching.sum()) if touching.any() else None
    for f, finger in enumerate(FINGERS):
        n = int(touching[:, f].sum())
        out[f"contact_frames_{finger}"] = n
        out[f"contact_preserved_{finger}"] = float(kept[:, f].sum() / n) if n else None
    during = trace.robot_distance[touching]
    depth = trace.penetration[touching]
    out["contact_distance_median_m"] = float(np.median(during)) if during.size else None
    out["contact_distance_p90_m"] = float(np.percentile(during, 90)) if during.size else None
    out["penetration_p95_m"] = float(np.percentile(depth, 95)) if depth.size else None
    errors = trace.tip_error.reshape(-1)
    out["tip_error_mean_m"] = float(errors.mean()) if errors.size else None
    out["tip_error_p95_m"] = float(np.percentile(errors, 95)) if errors.size else None
    return out


def contact_summary(trace: ContactTrace, config: ContactConfig) -> dict:
    """The nested form summary.json carries (issue #9 names), from `contact_metrics`."""
    m = contact_metrics(trace, config)
    return {
        "contact_preserved": {"overall": m["contact_preserved"]}
        | {finger: m[f"contact_preserved_{finger}"] for finger in FINGERS},
        "contact_frames": {"overall": m["contact_frames"]}
        | {finger: m[f"contact_frames_{finger}"] for finger in FINGERS},
        "contact_distance_m": {"median": m["contact_distance_median_m"], "p90": m["contact_distance_p90_m"]},
        "penetration_p95_m": m["penetration_p95_m"],
        "tip_error_vs_human_m": {"mean": m["tip_error_mean_m"], "p95": m["tip_error_p95_m"]},
        "human_threshold_m": config.human_threshold,
        "robot_threshold_m": config.robot_threshold,
    }


def describe(summary: dict) -> str:
    """One sentence of `contact_summary` for a dataset card."""
    preserved = summary["contact_preserved"]
    if preserved["overall"] is None:
        return "No human fingertip touched the object in the exported episodes."

    def pct(x):
        return "n/a" if x is None else f"{100 * x:.0f}%"

    def mm(x):
        return "n/a" if x is None else f"{1000 * x:.1f} mm"

    fingers = ", ".join(f"{f} {pct(preserved[f])}" for f in FINGERS)
    distance, error = summary["contact_distance_m"], summary["tip_error_vs_human_m"]
    return (
        f"Interaction fidelity: {pct(preserved['overall'])} of the human fingertip contact frames "
        f"({summary['contact_frames']['overall']}) keep the robot fingertip within "
        f"{summary['robot_threshold_m'] * 100:.1f} cm of the object ({fingers}); robot tip distance "
        f"during contact median {mm(distance['median'])}, p90 {mm(distance['p90'])}; fingertip "
        f"penetration p95 {mm(summary['penetration_p95_m'])}; fingertip error vs the human tips "
        f"mean {mm(error['mean'])}, p95 {mm(error['p95'])}."
    )
