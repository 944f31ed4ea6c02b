"""Filling frames a source could not observe (no hand detected, dropped video frames).

Interpolating across short gaps is what video pipelines do; frames before the first or after the
last observation take the nearest observed value.
"""

from __future__ import annotations

import numpy as np

from lerobot_hop.datasets.clip import slerp_rotations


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
