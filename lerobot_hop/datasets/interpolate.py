"""Filling frames a source could not observe (no hand detected, no object pose, dropped frames).

Interpolating across short gaps is what video pipelines do; ``fill_gaps`` holds the nearest
observed value before the first or after the last observation, so callers that must not invent
data trim those frames first (``observed_span``) and keep the observation mask with the result.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def slerp_rotations(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation between batches of rotation matrices (K,3,3) at weights w (K,)."""
    q0 = Rotation.from_matrix(r0).as_quat()
    q1 = Rotation.from_matrix(r1).as_quat()
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    small = theta < 1e-6
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1 - w, np.sin((1 - w) * theta) / sin)
    b = np.where(small, w, np.sin(w * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    return Rotation.from_quat(q / np.linalg.norm(q, axis=-1, keepdims=True)).as_matrix()


def _brackets(valid: np.ndarray, times: np.ndarray):
    known = np.flatnonzero(valid)
    if len(known) == 0:
        raise ValueError("no observed frame to interpolate from")
    right = np.clip(np.searchsorted(known, np.arange(len(valid))), 0, len(known) - 1)
    left = np.clip(right - 1, 0, len(known) - 1)
    right = np.where(valid, np.arange(len(valid)), known[right])
    left = np.where(valid, np.arange(len(valid)), known[left])
    span = times[right] - times[left]
    w = np.where(span > 0, (times - times[left]) / np.where(span > 0, span, 1.0), 0.0)
    return left, right, np.clip(w, 0.0, 1.0)


def fill_gaps(values: np.ndarray, valid: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """Linear interpolation over time of the frames where ``valid`` is False; values (T, ...)."""
    valid = np.asarray(valid, dtype=bool)
    times = np.arange(len(valid), dtype=float) if times is None else np.asarray(times, dtype=float)
    left, right, w = _brackets(valid, times)
    w = w.reshape(-1, *([1] * (values.ndim - 1)))
    return values[left] * (1 - w) + values[right] * w


def fill_pose_gaps(poses: np.ndarray, valid: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """Like fill_gaps for (T, 4, 4) rigid poses: translations linearly, rotations by slerp."""
    valid = np.asarray(valid, dtype=bool)
    times = np.arange(len(valid), dtype=float) if times is None else np.asarray(times, dtype=float)
    left, right, w = _brackets(valid, times)
    out = np.tile(np.eye(4), (len(valid), 1, 1))
    out[:, :3, 3] = poses[left, :3, 3] * (1 - w)[:, None] + poses[right, :3, 3] * w[:, None]
    out[:, :3, :3] = slerp_rotations(poses[left, :3, :3], poses[right, :3, :3], w)
    return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs of True in a 1-D mask as (start, stop) frame ranges, stop exclusive."""
    edges = np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def observed_span(*masks: np.ndarray) -> tuple[int, int] | None:
    """(first, stop) of the frames from the first to the last one observed in every mask, or None."""
    both = np.logical_and.reduce([np.asarray(m, dtype=bool) for m in masks])
    seen = np.flatnonzero(both)
    return None if len(seen) == 0 else (int(seen[0]), int(seen[-1]) + 1)


def frame_ranges(spans: list[tuple[int, int]], offset: int = 0) -> str:
    """Frame ranges for notes and errors: "3, 10-12" (inclusive, shifted by ``offset``)."""
    return ", ".join(f"{a + offset}" if b - a == 1 else f"{a + offset}-{b - 1 + offset}" for a, b in spans)
