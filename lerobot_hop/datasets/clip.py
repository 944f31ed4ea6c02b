"""The one data model every hand-object source produces and retargeting consumes.

A ``HandObjectClip`` is a human hand trajectory (21 MANO-order keypoints, metres, z-up world frame
with the robot base at the origin) plus the manipulated object as surface points in its own frame
and its world pose per frame. Constructing a clip checks its structure (shapes, finite values,
increasing timestamps, rigid poses), so every method can trust its arrays; ``validate`` adds the
checks that decide whether a clip is usable for retargeting (units, length, contact, hand side,
unobserved gaps).

Real data has frames where the hand or the object was not seen. A clip says so per frame
(``hand_observed``, ``object_observed``): False marks a frame whose value was interpolated, so
nothing downstream mistakes an invented frame for a measurement. Gaps longer than ``MAX_GAP_S``
are not trusted to interpolation: ``validate`` rejects them and ``split_at_gaps`` cuts them out.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.datasets.interpolate import frame_ranges, observed_span, runs, slerp_rotations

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

# A human hand spans ~0.15-0.22 m from wrist to the farthest keypoint; far outside means wrong units.
MAX_HAND_SPAN = 0.3
MIN_HAND_SPAN = 0.05
# Keypoints are joint centres, ~1 cm inside the skin: a hand touching the object comes this close.
NEAR_OBJECT_DISTANCE = 0.05
# The longest stretch (from the last observed frame before to the first after) that may be filled
# by interpolation: 4 missing frames at 20 Hz, 6 at 30 Hz; a hand reaching at 0.2 m/s moves 5 cm.
MAX_GAP_S = 0.25
SCHEMA = "hop-clip/2"  # /2 added hand_observed and object_observed; /1 files load as fully observed
READABLE_SCHEMAS = ("hop-clip/1", SCHEMA)
SIDES = ("right", "left")
_MIRROR = np.diag([1.0, -1.0, 1.0])  # reflection through the world x-z plane
_MIRROR4 = np.diag([1.0, -1.0, 1.0, 1.0])


class ClipError(ValueError):
    """A clip that is malformed or unusable; names the clip and the problem."""

    def __init__(self, clip_id: str, message: str):
        super().__init__(f"clip {clip_id!r}: {message}")
        self.clip_id = clip_id
        self.message = message


class Gap(NamedTuple):
    """A run of frames where the hand or the object was not observed (its values interpolated)."""

    part: str  # "hand" or "object"
    start: int  # first unobserved frame
    stop: int  # one past the last
    seconds: float  # from the last observed frame before the run to the first one after it


@dataclass(frozen=True)
class ClipSource:
    """Where a clip came from, carried into exported datasets for provenance and licensing."""

    dataset: str = "unknown"
    sequence_id: str = "unknown"
    object_name: str = "unknown"
    licence: str = "unknown"
    notes: str = ""

    def noted(self, *notes: str) -> ClipSource:
        """This source with ``notes`` appended ("; "-separated; empty ones skipped)."""
        return replace(self, notes="; ".join(n for n in (self.notes, *notes) if n))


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
    object frame (faces index vertices). hand_observed/object_observed: (T,) bool, False where the
    source did not see the hand / the object and the value is interpolated (default: all seen).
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
    hand_observed: np.ndarray | None = None
    object_observed: np.ndarray | None = None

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
        self.hand_observed = self._mask("hand_observed", self.hand_observed, t)
        self.object_observed = self._mask("object_observed", self.object_observed, t)

    def _mask(self, name: str, value: object, t: int) -> np.ndarray:
        if value is None:
            return np.ones(t, dtype=bool)
        mask = self._array(name, value, (t,), kinds="biuf")
        if np.any((mask != 0) & (mask != 1)):
            raise ClipError(self.clip_id, f"{name} must hold booleans")
        return mask.astype(bool)

    def _array(
        self, name: str, value: object, shape: tuple[int | None, ...], kinds: str = "iuf"
    ) -> np.ndarray:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as error:
            raise ClipError(self.clip_id, f"{name} is not an array: {error}") from None
        if raw.dtype.kind not in kinds:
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

    @property
    def interpolated_fraction(self) -> float:
        """Share of frames where the hand or the object (or both) is interpolated, not observed."""
        return float(np.mean(~(self.hand_observed & self.object_observed)))

    def gaps(self) -> list[Gap]:
        """Every unobserved run of the hand, then of the object, in frame order."""
        t, last = self.timestamps, self.num_frames - 1
        return [
            Gap(part, a, b, float(t[min(b, last)] - t[max(a - 1, 0)]))
            for part, mask in (("hand", self.hand_observed), ("object", self.object_observed))
            for a, b in runs(~mask)
        ]

    def observation_record(self) -> dict[str, list[bool]]:
        """The observation masks as plain lists, for provenance next to exported episodes."""
        return {
            "hand_observed": self.hand_observed.tolist(),
            "object_observed": self.object_observed.tolist(),
        }

    def hand_object_distance(self) -> np.ndarray:
        """Per frame, the smallest keypoint-to-object-point distance (T,), in metres."""
        tree = cKDTree(self.object_points)
        rot, trans = self.object_pose[:, :3, :3], self.object_pose[:, :3, 3]
        local = np.einsum("tji,tkj->tki", rot, self.keypoints - trans[:, None, :])  # R^T (p - t)
        dist, _ = tree.query(local.reshape(-1, 3))
        return dist.reshape(self.num_frames, NUM_KEYPOINTS).min(axis=1)

    # --- checks and transforms -------------------------------------------------------------------

    def validate(
        self, *, fps: float = CONTROL_FPS, min_frames: int = MIN_FRAMES, max_gap_s: float | None = MAX_GAP_S
    ) -> HandObjectClip:
        """Raise ClipError unless the clip is usable for retargeting; return self for chaining.

        ``max_gap_s``: the longest unobserved stretch accepted as interpolated (None: any).
        """
        median_span = hand_span(self.keypoints)
        if median_span > MAX_HAND_SPAN:
            hint = " (keypoints look like millimetres: divide by 1000)" if median_span > 30 else ""
            raise ClipError(self.clip_id, f"hand span {median_span:.3g} m exceeds {MAX_HAND_SPAN} m{hint}")
        if median_span < MIN_HAND_SPAN:
            raise ClipError(self.clip_id, f"hand span {median_span:.3g} m is below {MIN_HAND_SPAN} m")
        long = self._long_gaps(max_gap_s)
        if long:
            gap, t = long[0], self.timestamps
            more = f" (and {len(long) - 1} more)" if len(long) > 1 else ""
            frames = frame_ranges([(gap.start, gap.stop)])
            raise ClipError(
                self.clip_id,
                f"{gap.part} unobserved for {gap.seconds:.2f} s at clip frames {frames} "
                f"(t = {t[gap.start]:.2f}-{t[gap.stop - 1]:.2f} s){more}, longer than the {max_gap_s:g} s "
                "that may be interpolated: cut such gaps out with split_at_gaps()",
            )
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

    def prepare(
        self, *, fps: float = CONTROL_FPS, mirror_left: bool = False, max_gap_s: float | None = MAX_GAP_S
    ) -> HandObjectClip:
        """The standard path to retargeting: mirror a left hand if asked, resample, validate.

        Gaps are judged on the source frames: resampling marks every new frame that mixes an
        interpolated one, which widens a gap by up to two output frames. Gaps a lone observed
        source frame kept apart can merge when no new frame lands on it, so the resampled clip is
        judged again, allowed those two frames.
        """
        clip = self.mirror_to_right() if mirror_left and self.side == "left" else self
        clip.validate(fps=fps, max_gap_s=max_gap_s)
        widened = None if max_gap_s is None else max_gap_s + 2 / fps
        return clip.resample(fps).validate(fps=fps, max_gap_s=widened)

    def _long_gaps(self, max_gap_s: float | None) -> list[Gap]:
        if max_gap_s is None:
            return []
        return [gap for gap in self.gaps() if gap.seconds > max_gap_s + 1e-9]

    def split_at_gaps(self, max_gap_s: float = MAX_GAP_S) -> list[HandObjectClip]:
        """The parts of the clip between its gaps longer than ``max_gap_s``, each trimmed to start
        and end on a frame where hand and object were both observed; parts shorter than 2 frames
        are dropped. Without long gaps, ``[self]``. Parts are ``<sequence_id>/part<k>``, timestamps
        kept (so they still say where in the source each part lies)."""
        cut = np.zeros(self.num_frames, dtype=bool)
        for gap in self._long_gaps(max_gap_s):
            cut[gap.start : gap.stop] = True
        if not cut.any():
            return [self]
        pieces = []
        for a, b in runs(~cut):
            span = observed_span(self.hand_observed[a:b], self.object_observed[a:b])
            if span is not None and span[1] - span[0] >= 2:
                pieces.append((a + span[0], a + span[1]))
        t = self.timestamps
        return [
            self._frames(
                a,
                b,
                replace(self.source, sequence_id=f"{self.source.sequence_id}/part{k}").noted(
                    f"part {k} of {len(pieces)}: t = {t[a]:.2f}-{t[b - 1]:.2f} s, "
                    f"cut at gaps longer than {max_gap_s:g} s"
                ),
            )
            for k, (a, b) in enumerate(pieces, start=1)
        ]

    def _frames(self, start: int, stop: int, source: ClipSource) -> HandObjectClip:
        keep = slice(start, stop)
        return replace(
            self,
            keypoints=self.keypoints[keep],
            timestamps=self.timestamps[keep],
            object_pose=self.object_pose[keep],
            hand_observed=self.hand_observed[keep],
            object_observed=self.object_observed[keep],
            source=source,
        )

    def resample(self, fps: float = CONTROL_FPS) -> HandObjectClip:
        """Uniform frames at ``fps`` from the first timestamp: keypoints and translations linearly,
        object rotations by slerp. A new frame counts as observed only where every source frame
        it mixes was."""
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

        def carried(mask: np.ndarray) -> np.ndarray:
            return (mask[idx] | (w >= 1 - 1e-9)) & (mask[idx + 1] | (w <= 1e-9))

        return replace(
            self,
            keypoints=kp,
            timestamps=times,
            object_pose=pose,
            hand_observed=carried(self.hand_observed),
            object_observed=carried(self.object_observed),
        )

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
        """Write the clip to a compressed .npz (schema ``hop-clip/2``, documented in the README)."""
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
            "hand_observed": self.hand_observed,
            "object_observed": self.object_observed,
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
        """Read a clip written by ``save`` (``hop-clip/1`` files load as fully observed); raises
        ClipError naming the file when it is not one."""
        path = Path(path)
        d = read_npz(str(path), path)
        if str(d.get("schema", "")) not in READABLE_SCHEMAS:
            raise ClipError(
                str(path),
                f"not a clip file: schema {d.get('schema')!s}, readable {', '.join(READABLE_SCHEMAS)}",
            )
        missing = [k for k in ("keypoints", "timestamps", "object_points", "object_pose") if k not in d]
        if missing:
            raise ClipError(str(path), f"missing arrays {missing}")
        try:
            table = None
            if "table_height" in d:
                table = Table(
                    height=float(d["table_height"]),
                    center_xy=tuple(float(v) for v in d["table_center_xy"]),
                    size_xy=tuple(float(v) for v in d["table_size_xy"]),
                )
        except (KeyError, TypeError, ValueError) as error:
            raise ClipError(str(path), f"bad table fields: {error!r}") from None
        source = ClipSource(
            **{k: str(d[k]) for k in ("dataset", "sequence_id", "object_name", "licence", "notes") if k in d}
        )
        try:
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
                hand_observed=d.get("hand_observed"),
                object_observed=d.get("object_observed"),
            )
        except ClipError as error:  # name the file, not the clip it claims to be
            raise ClipError(str(path), error.message) from None


def hand_span(keypoints: np.ndarray) -> float:
    """Median over frames of the farthest keypoint's distance from the wrist, in the input's units."""
    return float(np.median(np.linalg.norm(keypoints - keypoints[:, :1], axis=-1).max(axis=1)))


def require_file(clip_id: str, path: Path) -> None:
    """ClipError unless ``path`` is a non-empty file."""
    if not path.is_file():
        raise ClipError(clip_id, f"cannot read {path}: no such file")
    if path.stat().st_size == 0:
        raise ClipError(clip_id, f"cannot read {path}: empty file")


def read_npz(clip_id: str, path: Path) -> dict[str, np.ndarray]:
    """Every array of an .npz file, or ClipError naming the file and what is wrong with it.

    Checked as a zip archive first: numpy reads anything else as a pickle and says so, which only
    misleads for a truncated download.
    """
    require_file(clip_id, path)
    if not zipfile.is_zipfile(path):
        raise ClipError(clip_id, f"cannot read {path}: not an .npz (zip) archive; truncated or corrupt?")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as error:  # a damaged member fails in zipfile, zlib or numpy, with many types
        raise ClipError(
            clip_id, f"cannot read {path}: corrupt archive ({type(error).__name__}: {error})"
        ) from None
