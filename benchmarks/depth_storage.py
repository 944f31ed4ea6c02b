"""What storing the retargeting export's depth images costs: PNG frames vs video, in one run.

    MUJOCO_GL=egl .venv/bin/python benchmarks/depth_storage.py [--clips 3] [--windows 60] [--json out.json]

Real depth sequences (the kept attempts of synthetic clips generate_clip(0, i), one attempt each,
`RetargetConfig(depth=True)`) are written as LeRobotDatasets that differ only in how the depth
image is stored, then read back with LeRobot's reader:
- `png`: the export's format, a 1-channel 8-bit image feature (PNG bytes in the parquet files);
- `video`: the same levels as LeRobot's default video (its RGB encoder; 8-bit grey as RGB);
- `depth_map_mm`: LeRobot's metric depth-map feature (`is_depth_map`, uint16 mm TIFF frames), for
  scale: exact to 1 mm but not the tasks' encoding.
Per format: bytes per frame on disk, 16-step windows/s and frames/s read (one process, 0 workers),
and for the 8-bit formats the round-trip error in levels (max, mean, share of pixels off by more
than one level, and the share of pixels next to a depth edge that are off).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.datasets.synthetic import generate_clip
from lerobot_hop.envs.base import DEPTH_RANGE
from lerobot_hop.features import DEPTH_IMAGE, STATE
from lerobot_hop.retarget.attempt import ClipRetargeter, RetargetConfig, prepare_clip
from lerobot_hop.retarget.randomize import attempt_seed

FEATURE = {"names": ["height", "width", "channels"]}


def depth_sequences(num_clips: int) -> list[np.ndarray]:
    config = RetargetConfig(depth=True)
    sequences = []
    for index in range(num_clips):
        retargeter = ClipRetargeter(prepare_clip(generate_clip(0, index), config), config)
        for attempt in range(4):  # the first kept attempt of the clip
            result = retargeter.run(retargeter.setup(attempt_seed(0, index, attempt)))
            if result.depth is not None:
                sequences.append(result.depth)
                break
        retargeter.scene.close()
    return sequences


def write(root: Path, sequences: list[np.ndarray], kind: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from PIL import Image

    size = sequences[0].shape[-1]
    channels = 3 if kind == "video" else 1
    feature = {**FEATURE, "dtype": "video" if kind == "video" else "image", "shape": (size, size, channels)}
    if kind == "depth_map_mm":
        feature["info"] = {"is_depth_map": True}
    features = {DEPTH_IMAGE: feature, STATE: {"dtype": "float32", "shape": (1,), "names": None}}
    dataset = LeRobotDataset.create(
        "local/depth_bench", CONTROL_FPS, features, root=root, use_videos=kind == "video"
    )
    near, far = DEPTH_RANGE
    for levels in sequences:
        for level in levels:
            if kind == "png":
                image = Image.fromarray(level, mode="L")
            elif kind == "video":
                image = np.repeat(level[..., None], 3, axis=-1)
            else:  # the level's depth in mm
                metres = near + level[..., None] / 255 * (far - near)
                image = np.rint(1000 * metres).astype(np.uint16)
            dataset.add_frame({DEPTH_IMAGE: image, STATE: np.zeros(1, np.float32), "task": "depth"})
        dataset.save_episode()
    dataset.finalize()


def edges(levels: np.ndarray) -> np.ndarray:
    """Pixels with a neighbour more than 4 levels (3.5 cm) away: depth discontinuities."""
    padded = np.pad(levels.astype(int), ((0, 0), (1, 1), (1, 1)), mode="edge")
    centre = padded[:, 1:-1, 1:-1]
    shifts = (padded[:, :-2, 1:-1], padded[:, 2:, 1:-1], padded[:, 1:-1, :-2], padded[:, 1:-1, 2:])
    return np.max([np.abs(centre - s) for s in shifts], axis=0) > 4


def measure(root: Path, sequences: list[np.ndarray], kind: str, windows: int) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    bytes_on_disk = sum(p.stat().st_size for p in root.rglob("*") if p.is_file() and "meta" not in p.parts)
    frames = sum(len(s) for s in sequences)
    rng = np.random.default_rng(0)
    single = LeRobotDataset("local/depth_bench", root=root)
    picks = rng.integers(0, frames, windows * 4)
    start = time.perf_counter()
    for i in picks:
        single[int(i)]
    frames_per_s = len(picks) / (time.perf_counter() - start)
    window = [k / CONTROL_FPS for k in range(-15, 1)]
    windowed = LeRobotDataset("local/depth_bench", root=root, delta_timestamps={DEPTH_IMAGE: window})
    start = time.perf_counter()
    for i in rng.integers(0, frames, windows):
        windowed[int(i)]
    out = {
        "bytes_per_frame": bytes_on_disk / frames,
        "frames": frames,
        "frames_per_s": frames_per_s,
        "windows_per_s": windows / (time.perf_counter() - start),
    }
    if kind == "depth_map_mm":
        return out
    stored = np.concatenate(sequences).astype(int)
    read = np.stack([single[i][DEPTH_IMAGE][0].numpy() for i in range(frames)])
    error = np.abs(np.rint(read * 255).astype(int) - stored)
    edge = edges(np.concatenate(sequences))
    out["error_levels"] = {
        "max": int(error.max()),
        "mean": float(error.mean()),
        "share_off_by_more_than_1": float(np.mean(error > 1)),
        "share_of_edge_pixels_off_by_more_than_1": float(np.mean(error[edge] > 1)),
        "edge_pixel_share": float(edge.mean()),
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=3)
    parser.add_argument("--windows", type=int, default=60)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    sequences = depth_sequences(args.clips)
    results = {}
    with tempfile.TemporaryDirectory(prefix="hop_depth_bench_") as tmp:
        for kind in ("png", "video", "depth_map_mm"):
            root = Path(tmp) / kind
            write(root, sequences, kind)
            results[kind] = measure(root, sequences, kind, args.windows)
    print(f"{'format':14s} {'bytes/frame':>12s} {'frames/s':>9s} {'windows/s':>10s}  error (levels)")
    for kind, r in results.items():
        error = r.get("error_levels")
        text = (
            "exact to 1 mm (metric, not the tasks' encoding)"
            if error is None
            else f"max {error['max']}, mean {error['mean']:.3f}, >1: {error['share_off_by_more_than_1']:.2%} "
            f"of pixels, {error['share_of_edge_pixels_off_by_more_than_1']:.1%} of edge pixels"
        )
        speed = f"{r['frames_per_s']:9.0f} {r['windows_per_s']:10.1f}"
        print(f"{kind:14s} {r['bytes_per_frame']:12.0f} {speed}  {text}")
    print(json.dumps(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
