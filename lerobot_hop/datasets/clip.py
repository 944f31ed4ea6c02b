"""The one data model every hand-object source produces and retargeting consumes.

A ``HandObjectClip`` is a human hand trajectory (21 MANO-order keypoints, metres, z-up world frame
with the robot base at the origin) plus the manipulated object as surface points in its own frame
and its world pose per frame. Constructing a clip checks its structure (shapes, finite values,
increasing timestamps, rigid poses), so every method can trust its arrays; ``validate`` adds the
checks that decide whether a clip is usable for retargeting (units, length, contact, hand side).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

CONTROL_FPS = 20.0
MIN_FRAMES = 16
NUM_KEYPOINTS = 21
KEYPOINT_NAMES = (
    "wrist",
    "thumb_mcp", "thumb_pip", "thumb_dip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "little_mcp", "little_pip", "little_dip", "little_tip",
)  # fmt: skip
# Parent of each keypoint in the hand skeleton (wrist has none); bones are (parent, child) pairs.
KEYPOINT_PARENTS = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)
HAND_BONES = tuple((p, c) for c, p in enumerate(KEYPOINT_PARENTS) if p >= 0)
FINGERTIPS = (4, 8, 12, 16, 20)

# A human hand spans ~0.15-0.22 m from wrist to the farthest keypoint; far outside means wrong units.
MAX_HAND_SPAN = 0.3
MIN_HAND_SPAN = 0.05
# Keypoints are joint centres, ~1 cm inside the skin: a hand touching the object comes this close.
NEAR_OBJECT_DISTANCE = 0.05
SCHEMA = "hop-clip/1"
SIDES = ("right", "left")
_MIRROR = np.diag([1.0, -1.0, 1.0])  # reflection through the world x-z plane
_MIRROR4 = np.diag([1.0, -1.0, 1.0, 1.0])


class ClipError(ValueError):
    """A clip that is malformed or unusable; names the clip and the problem."""

    def __init__(self, clip_id: str, message: str):
        super().__init__(f"clip {clip_id!r}: {message}")
        self.clip_id = clip_id
        self.message = message


@dataclass(frozen=True)
class ClipSource:
    """Where a clip came from, carried into exported datasets for provenance and licensing."""

    dataset: str = "unknown"
    sequence_id: str = "unknown"
    object_name: str = "unknown"
    licence: str = "unknown"
    notes: str = ""


@dataclass(frozen=True)
class Table:
    """The support surface under the object: horizontal plane z = height, a rectangle in x-y.

    Retargeting needs it to place its table model where the human's table was (and to randomise
    around it); ``None`` on a clip means the source did not observe one. The defaults are the
    project's scene convention (lerobot_hop/robot/scene.py): table top at z = 0, centre 0.65 m
    ahead of the robot base on +x, 0.6 m deep and 1.0 m wide.
    """

    height: float = 0.0
    center_xy: tuple[float, float] = (0.65, 0.0)
    size_xy: tuple[float, float] = (0.6, 1.0)


@dataclass(eq=False)  # arrays have no single truth value: clips compare by identity
class HandObjectClip:
    """A human hand-object interaction: see the module docstring for frames and units.

    keypoints: (T, 21, 3) world positions, MANO/OpenPose order. timestamps: (T,) seconds,
    strictly increasing. object_points: (N, 3) surface points in the object frame.
    object_pose: (T, 4, 4) world-from-object. object_vertices/object_faces: optional mesh in the
    object frame (faces index vertices).
    """

    keypoints: np.ndarray
    timestamps: np.ndarray
    object_points: np.ndarray
    object_pose: np.ndarray
    side: str = "right"
    source: ClipSource = field(default_factory=ClipSource)
    object_vertices: np.ndarray | None = None
    object_faces: np.ndarray | None = None
    table: Table | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.source, ClipSource):
            raise ClipError("unknown", f"source must be a ClipSource, got {type(self.source).__name__}")
        self.keypoints = self._array("keypoints", self.keypoints, (None, NUM_KEYPOINTS, 3))
        t = self.keypoints.shape[0]
        if t < 2:
            raise ClipError(self.clip_id, f"needs at least 2 frames, got {t}")
        self.timestamps = self._array("timestamps", self.timestamps, (t,))
        if np.any(np.diff(self.timestamps) <= 0):
            bad = int(np.argmax(np.diff(self.timestamps) <= 0))
            raise ClipError(self.clip_id, f"timestamps must strictly increase (frame {bad} -> {bad + 1})")
        self.object_points = self._array("object_points", self.object_points, (None, 3))
        if len(self.object_points) == 0:
            raise ClipError(self.clip_id, "object_points is empty")
        self.object_pose = self._array("object_pose", self.object_pose, (t, 4, 4))
        self._check_rigid()
        if self.side not in SIDES:
            raise ClipError(self.clip_id, f"side must be one of {SIDES}, got {self.side!r}")
        if (self.object_vertices is None) != (self.object_faces is None):
            raise ClipError(self.clip_id, "object_vertices and object_faces come together or not at all")
        if self.object_vertices is not None:
            self.object_vertices = self._array("object_vertices", self.object_vertices, (None, 3))
            faces = self._array("object_faces", self.object_faces, (None, 3))
            if (
                np.any(faces != np.round(faces))
                or np.any(faces < 0)
                or np.any(faces >= len(self.object_vertices))
            ):
                raise ClipError(self.clip_id, "object_faces must be integer indices into object_vertices")
            self.object_faces = faces.astype(np.int64)
        if self.table is not None and not isinstance(self.table, Table):
            raise ClipError(self.clip_id, f"table must be a Table or None, got {type(self.table).__name__}")

    def _array(self, name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as error:
            raise ClipError(self.clip_id, f"{name} is not an array: {error}") from None
        if raw.dtype.kind not in "iuf":
            raise ClipError(self.clip_id, f"{name} must be numeric, got dtype {raw.dtype}")
        expected = (
            "(" + ", ".join("*" if s is None else str(s) for s in shape) + ("," * (len(shape) == 1)) + ")"
        )
        if raw.ndim != len(shape) or any(
            s is not None and s != n for s, n in zip(shape, raw.shape, strict=True)
        ):
            raise ClipError(self.clip_id, f"{name} must have shape {expected}, got {raw.shape}")
        array = raw.astype(np.float64)
        if not np.all(np.isfinite(array)):
            raise ClipError(self.clip_id, f"{name} has NaN or inf values")
        return array

    def _check_rigid(self) -> None:
        pose = self.object_pose
        if np.abs(pose[:, 3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-6:
            raise ClipError(self.clip_id, "object_pose bottom rows must be [0, 0, 0, 1]")
        rot = pose[:, :3, :3]
        orth = np.abs(np.einsum("tji,tjk->tik", rot, rot) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(rot)
        bad = np.flatnonzero((orth > 1e-3) | (det < 0))
        if len(bad):
            raise ClipError(self.clip_id, f"object_pose rotation is not a rotation at frame {bad[0]}")

    # --- views -----------------------------------------------------------------------------------

    @property
    def clip_id(self) -> str:
        return f"{self.source.dataset}/{self.source.sequence_id}"

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])

    @property
    def duration(self) -> float:
        return float(self.timestamps[-1] - self.timestamps[0])

    @property
    def fps(self) -> float:
        """Nominal frame rate: the inverse of the median frame interval."""
        return float(1.0 / np.median(np.diff(self.timestamps)))

    def object_points_world(self, t: int | None = None) -> np.ndarray:
        """Object surface points in the world at frame t, (N, 3); all frames (T, N, 3) if t is None."""
        pose = self.object_pose if t is None else self.object_pose[t]
        return self.object_points @ np.swapaxes(pose[..., :3, :3], -1, -2) + pose[..., None, :3, 3]

    def hand_object_distance(self) -> np.ndarray:
        """Per frame, the smallest keypoint-to-object-point distance (T,), in metres."""
        tree = cKDTree(self.object_points)
        rot, trans = self.object_pose[:, :3, :3], self.object_pose[:, :3, 3]
        local = np.einsum("tji,tkj->tki", rot, self.keypoints - trans[:, None, :])  # R^T (p - t)
        dist, _ = tree.query(local.reshape(-1, 3))
        return dist.reshape(self.num_frames, NUM_KEYPOINTS).min(axis=1)

    # --- checks and transforms -------------------------------------------------------------------

    def validate(self, *, fps: float = CONTROL_FPS, min_frames: int = MIN_FRAMES) -> HandObjectClip:
        """Raise ClipError unless the clip is usable for retargeting; return self for chaining."""
        span = np.linalg.norm(self.keypoints - self.keypoints[:, :1], axis=-1).max(axis=1)
        median_span = float(np.median(span))
        if median_span > MAX_HAND_SPAN:
            hint = " (keypoints look like millimetres: divide by 1000)" if median_span > 30 else ""
            raise ClipError(self.clip_id, f"hand span {median_span:.3g} m exceeds {MAX_HAND_SPAN} m{hint}")
        if median_span < MIN_HAND_SPAN:
            raise ClipError(self.clip_id, f"hand span {median_span:.3g} m is below {MIN_HAND_SPAN} m")
        frames = int(np.floor(self.duration * fps + 1e-6)) + 1
        if frames < min_frames:
            raise ClipError(self.clip_id, f"{frames} frames at {fps:g} Hz, fewer than {min_frames}")
        nearest = float(self.hand_object_distance().min())
        if nearest > NEAR_OBJECT_DISTANCE:
            raise ClipError(
                self.clip_id,
                f"object never comes near the hand (closest {nearest:.3f} m > {NEAR_OBJECT_DISTANCE} m)",
            )
        if self.side != "right":
            raise ClipError(
                self.clip_id, "left hand: the robot hand is a right hand; mirror it with mirror_to_right()"
            )
        return self

    def prepare(self, *, fps: float = CONTROL_FPS, mirror_left: bool = False) -> HandObjectClip:
        """The standard path to retargeting: mirror a left hand if asked, resample, validate."""
        clip = self.mirror_to_right() if mirror_left and self.side == "left" else self
        clip.validate(fps=fps)
        return clip.resample(fps).validate(fps=fps)

    def resample(self, fps: float = CONTROL_FPS) -> HandObjectClip:
        """Uniform frames at ``fps`` from the first timestamp: keypoints and translations linearly,
        object rotations by slerp."""
        if not np.isfinite(fps) or fps <= 0:
            raise ClipError(self.clip_id, f"fps must be positive, got {fps}")
        n = int(np.floor(self.duration * fps + 1e-6)) + 1
        if n < 2:
            raise ClipError(self.clip_id, f"{self.duration:.3f} s is too short to resample at {fps:g} Hz")
        times = self.timestamps[0] + np.arange(n) / fps
        idx = np.clip(np.searchsorted(self.timestamps, times, side="right") - 1, 0, self.num_frames - 2)
        t0, t1 = self.timestamps[idx], self.timestamps[idx + 1]
        w = np.clip((times - t0) / (t1 - t0), 0.0, 1.0)
        kp = self.keypoints[idx] * (1 - w)[:, None, None] + self.keypoints[idx + 1] * w[:, None, None]
        pose = np.tile(np.eye(4), (n, 1, 1))
        pose[:, :3, 3] = (
            self.object_pose[idx, :3, 3] * (1 - w)[:, None] + self.object_pose[idx + 1, :3, 3] * w[:, None]
        )
        pose[:, :3, :3] = slerp_rotations(self.object_pose[idx, :3, :3], self.object_pose[idx + 1, :3, :3], w)
        return replace(self, keypoints=kp, timestamps=times, object_pose=pose)

    def mirror_to_right(self) -> HandObjectClip:
        """Reflect the whole scene through the world x-z plane (y -> -y), turning a left hand into a
        right hand; the object (points, mesh, pose) is reflected with it so contacts are kept."""
        if self.side == "right":
            return self
        pose = _MIRROR4 @ self.object_pose @ _MIRROR4
        vertices, faces = self.object_vertices, self.object_faces
        if vertices is not None:
            vertices, faces = vertices @ _MIRROR, faces[:, ::-1].copy()  # reflection flips winding
        table = self.table
        if table is not None:
            table = replace(table, center_xy=(table.center_xy[0], -table.center_xy[1]))
        return replace(
            self,
            keypoints=self.keypoints @ _MIRROR,
            object_points=self.object_points @ _MIRROR,
            object_pose=pose,
            object_vertices=vertices,
            object_faces=faces,
            side="right",
            table=table,
            source=replace(self.source, notes=(self.source.notes + " mirrored from a left hand").strip()),
        )

    # --- storage ---------------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write the clip to a compressed .npz (schema ``hop-clip/1``, documented in the README)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {
            "schema": np.array(SCHEMA),
            "keypoints": self.keypoints.astype(np.float32),
            "timestamps": self.timestamps,
            "side": np.array(self.side),
            "object_points": self.object_points.astype(np.float32),
            "object_pose": self.object_pose,
            "dataset": np.array(self.source.dataset),
            "sequence_id": np.array(self.source.sequence_id),
            "object_name": np.array(self.source.object_name),
            "licence": np.array(self.source.licence),
            "notes": np.array(self.source.notes),
        }
        if self.object_vertices is not None:
            arrays["object_vertices"] = self.object_vertices.astype(np.float32)
            arrays["object_faces"] = self.object_faces.astype(np.int32)
        if self.table is not None:
            arrays["table_height"] = np.array(self.table.height)
            arrays["table_center_xy"] = np.array(self.table.center_xy)
            arrays["table_size_xy"] = np.array(self.table.size_xy)
        with path.open("wb") as f:
            np.savez_compressed(f, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> HandObjectClip:
        """Read a clip written by ``save``; raises ClipError naming the file when it is not one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                d = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError) as error:
            raise ClipError(str(path), f"cannot read clip file: {error}") from None
        if str(d.get("schema", "")) != SCHEMA:
            raise ClipError(str(path), f"not a {SCHEMA} file (schema {d.get('schema')!s})")
        missing = [k for k in ("keypoints", "timestamps", "object_points", "object_pose") if k not in d]
        if missing:
            raise ClipError(str(path), f"missing arrays {missing}")
        table = None
        if "table_height" in d:
            table = Table(
                height=float(d["table_height"]),
                center_xy=tuple(float(v) for v in d["table_center_xy"]),
                size_xy=tuple(float(v) for v in d["table_size_xy"]),
            )
        source = ClipSource(
            **{k: str(d[k]) for k in ("dataset", "sequence_id", "object_name", "licence", "notes") if k in d}
        )
        return cls(
            keypoints=d["keypoints"],
            timestamps=d["timestamps"],
            object_points=d["object_points"],
            object_pose=d["object_pose"],
            side=str(d.get("side", "right")),
            source=source,
            object_vertices=d.get("object_vertices"),
            object_faces=d.get("object_faces"),
            table=table,
        )


def slerp_rotations(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation between batches of rotation matrices (K,3,3) at weights w (K,)."""
    from scipy.spatial.transform import Rotation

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
