"""Look at retargeted episodes: the robot replaying `observation.state` at its episode's table, with
the recorded object point cloud drawn as dots, as one MP4 per episode and a contact sheet.

    hop-render-retarget --dataset_root=outputs/demo/retarget/dataset                # episodes 0-3
    hop-render-retarget --dataset_root=DATASET --episodes='[0,7,12]' --output_dir=outputs/retarget_views

(= `python -m lerobot_hop.retarget.render`). This is what the data engine hands the policy (joint
states and object points), so it is the view to check a dataset by eye; a dataset exported with
depth also gets a row of its depth images per episode in the contact sheet. Needs offscreen OpenGL
(`MUJOCO_GL=egl` or `osmesa`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus
import mujoco
import numpy as np
import pandas as pd
from lerobot.utils.io_utils import write_video

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.contact_sheet import contact_sheet
from lerobot_hop.datasets.export import load_provenance
from lerobot_hop.features import DEPTH_IMAGE, POINTCLOUD, STATE
from lerobot_hop.robot import SceneConfig, joint_qpos_indices, load_scene_model

# an oblique free camera from the robot's front right, framing the robot and the table
CAMERA_LOOKAT, CAMERA_DISTANCE, CAMERA_AZIMUTH, CAMERA_ELEVATION = (0.45, 0.0, 0.12), 1.1, 145.0, -30.0
POINT_RADIUS = 0.005
POINT_RGBA = np.array([0.85, 0.3, 0.15, 1.0], dtype=np.float32)


def open_dataset(root: Path):
    """The LeRobotDataset at `root` (read from disk; the repo id is only a label)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"local/{root.name}", root=root)


def episode_arrays(dataset, episode: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, 23) joint states and (T, P, 3) object points of one episode."""
    if not 0 <= episode < dataset.num_episodes:
        raise ValueError(f"{dataset.root}: no episode {episode} (the dataset has {dataset.num_episodes})")
    meta = dataset.meta.episodes[episode]
    rows = dataset.hf_dataset.select(range(meta["dataset_from_index"], meta["dataset_to_index"]))
    rows = rows.with_format("numpy")
    return np.asarray(rows[STATE]), np.asarray(rows[POINTCLOUD])


def episode_depth(dataset, episode: int) -> list[np.ndarray] | None:
    """The episode's depth images as grey RGB frames, or None when the dataset has none."""
    if DEPTH_IMAGE not in dataset.features:
        return None
    meta = dataset.meta.episodes[episode]
    rows = dataset.hf_dataset.select(range(meta["dataset_from_index"], meta["dataset_to_index"]))
    images = np.asarray(rows.with_format("numpy")[DEPTH_IMAGE]).reshape(
        len(rows), *dataset.features[DEPTH_IMAGE]["shape"][:2]
    )
    return list(np.repeat(images[..., None], 3, axis=-1))


def render_episode(
    states: np.ndarray, points: np.ndarray, scene: SceneConfig, size: tuple[int, int] = (360, 480)
) -> list[np.ndarray]:
    """RGB frames of the robot at each state with that frame's object points."""
    model = load_scene_model(scene)
    data = mujoco.MjData(model)
    qpos = joint_qpos_indices(model)
    renderer = mujoco.Renderer(model, *size)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = CAMERA_LOOKAT
    camera.distance, camera.azimuth, camera.elevation = CAMERA_DISTANCE, CAMERA_AZIMUTH, CAMERA_ELEVATION
    frames = []
    try:
        for state, cloud in zip(states, points, strict=True):
            data.qpos[qpos] = state
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera=camera)
            _add_points(renderer.scene, cloud)
            frames.append(renderer.render())
    finally:
        renderer.close()
    return frames


def _add_points(scene: mujoco.MjvScene, cloud: np.ndarray) -> None:
    size = np.array([POINT_RADIUS, 0.0, 0.0])
    for point in cloud[: scene.maxgeom - scene.ngeom]:
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, size, point, np.eye(3).ravel(), POINT_RGBA
        )
        scene.ngeom += 1


def episode_scene(provenance: pd.Series) -> SceneConfig:
    """The table of the attempt that produced an episode (each attempt moved it)."""
    return SceneConfig(
        table_center_xy=(float(provenance.table_x), float(provenance.table_y)),
        table_yaw=float(provenance.table_yaw),
    )


@dataclass
class RenderRetargetConfig:
    dataset_root: Path  # a hop-retarget dataset directory (OUTPUT_DIR/dataset)
    episodes: list[int] = field(default_factory=lambda: [0, 1, 2, 3])  # one MP4 and one row each
    frames: int = 5  # instants per episode in the PNG
    output_dir: Path = Path("outputs/retarget_views")  # episode_<index>.mp4 per episode and episodes.png

    def __post_init__(self) -> None:
        if not self.episodes:
            raise ValueError("episodes is empty: give at least one episode index")
        if self.frames < 1:
            raise ValueError(f"frames must be >= 1, got {self.frames}")


def main(argv: list[str] | None = None) -> None:
    cfg = draccus.parse(RenderRetargetConfig, args=argv)
    dataset = open_dataset(cfg.dataset_root)
    provenance = load_provenance(cfg.dataset_root).set_index("episode_index")
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    rows = {}
    for episode in cfg.episodes:
        states, points = episode_arrays(dataset, episode)
        info = provenance.loc[episode]
        frames = render_episode(states, points, episode_scene(info))
        video = cfg.output_dir / f"episode_{episode:06d}.mp4"
        write_video(video, frames, CONTROL_FPS)
        print(f"episode {episode}: {info.clip_id} attempt {info.attempt}, {len(frames)} frames -> {video}")
        rows[f"episode {episode}\n{info.clip_id}\n{info.source_object_name}"] = frames
        depth = episode_depth(dataset, episode)
        if depth is not None:
            rows[f"episode {episode}\ndepth ({DEPTH_IMAGE})"] = depth
    sheet = cfg.output_dir / "episodes.png"
    contact_sheet(rows, sheet, cfg.frames)
    print(f"contact sheet -> {sheet}")


if __name__ == "__main__":
    main()
