"""Look at clips: hand skeleton and object points drawn with matplotlib, to check a clip by eye.

    hop-render-clips                                    # 6 synthetic clips: outputs/clips/synthetic.png
    hop-render-clips --clips='[clip.npz,other.npz]'     # saved clips
    hop-render-clips --mp4=true                         # also an animation (needs ffmpeg)

(= `python -m lerobot_hop.datasets.render`).
Each panel shows the clip at a few instants (darker = later), the object points at the same
instants, the table outline, and the wrist path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lerobot_hop.datasets.clip import HAND_BONES, HandObjectClip

FINGER_COLOURS = ("#444444", "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e")


def _bone_colour(child: int) -> str:
    return FINGER_COLOURS[1 + (child - 1) // 4]


def draw_clip(ax, clip: HandObjectClip, frames: list[int] | None = None, max_points: int = 200) -> None:
    """Draw one clip into a 3-D axes at the given frames (default: five spread over the clip)."""
    if frames is None:
        frames = list(np.linspace(0, clip.num_frames - 1, 5).round().astype(int))
    instants = len(frames)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(clip.object_points), size=min(max_points, len(clip.object_points)), replace=False)
    for k, t in enumerate(frames):
        alpha = 0.25 + 0.75 * k / max(1, instants - 1)
        kp = clip.keypoints[t]
        for parent, child in HAND_BONES:
            ax.plot(*kp[[parent, child]].T, color=_bone_colour(child), alpha=alpha, lw=1.5)
        pts = clip.object_points_world(t)[pick]
        ax.scatter(*pts.T, s=1.5, color="#8c564b", alpha=alpha * 0.6)
    ax.plot(*clip.keypoints[:, 0].T, color="k", lw=0.6, ls=":")
    if clip.table is not None:
        (cx, cy), (sx, sy), z = clip.table.center_xy, clip.table.size_xy, clip.table.height
        xs = [cx - sx / 2, cx + sx / 2, cx + sx / 2, cx - sx / 2, cx - sx / 2]
        ys = [cy - sy / 2, cy - sy / 2, cy + sy / 2, cy + sy / 2, cy - sy / 2]
        ax.plot(xs, ys, [z] * 5, color="#bbbbbb", lw=0.8)
    everything = np.concatenate([clip.keypoints.reshape(-1, 3), clip.object_points_world(frames[0])])
    centre, half = everything.mean(axis=0), np.ptp(everything, axis=0).max() / 2 + 0.02
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(
        max(centre[2] - half, -0.02 if clip.table is None else clip.table.height - 0.02), centre[2] + half
    )
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(f"{clip.clip_id}\n{clip.source.object_name} {clip.source.notes}"[:90], fontsize=7)
    ax.tick_params(labelsize=5)


def render_png(clips: list[HandObjectClip], path: str | Path, columns: int = 3) -> Path:
    """A grid of clip panels written to ``path``."""
    rows = -(-len(clips) // columns)
    fig = plt.figure(figsize=(4.2 * columns, 4.2 * rows), dpi=110)
    for i, clip in enumerate(clips):
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        ax.view_init(elev=22, azim=-120 + 25 * (i % 2))
        draw_clip(ax, clip)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def render_mp4(clip: HandObjectClip, path: str | Path, fps: float = 20.0) -> Path | None:
    """An animation of one clip, or None when matplotlib has no ffmpeg writer here."""
    from matplotlib import animation

    if not animation.writers.is_available("ffmpeg"):
        return None
    fig = plt.figure(figsize=(5, 5), dpi=100)
    ax = fig.add_subplot(projection="3d")

    resampled = clip.resample(fps)

    def frame(t: int):
        ax.cla()
        draw_clip(ax, resampled, frames=[t])

    anim = animation.FuncAnimation(fig, frame, frames=resampled.num_frames)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=animation.FFMpegWriter(fps=fps))
    plt.close(fig)
    return path


@dataclass
class RenderClipsConfig:
    clips: list[Path] = field(default_factory=list)  # clip .npz files (none: synthetic clips)
    num: int = 6  # synthetic clips to draw when no files are given
    seed: int = 0  # the synthetic clips' seed
    output: Path = Path("outputs/clips/synthetic.png")  # the PNG (the MP4 beside it)
    mp4: bool = False  # also write an MP4 of the first clip

    def __post_init__(self) -> None:
        if not self.clips and self.num < 1:
            raise ValueError(f"num must be >= 1 when no clips are given, got {self.num}")


def main(argv: list[str] | None = None) -> None:
    cfg = draccus.parse(RenderClipsConfig, args=argv)
    if cfg.clips:
        clips = [HandObjectClip.load(p) for p in cfg.clips]
    else:
        from lerobot_hop.datasets.synthetic import generate_clips

        clips = list(generate_clips(cfg.num, seed=cfg.seed))
    print(f"wrote {render_png(clips, cfg.output)}")
    if cfg.mp4:
        video = render_mp4(clips[0], cfg.output.with_suffix(".mp4"))
        print(f"wrote {video}" if video else "no ffmpeg writer available: skipped the MP4")


if __name__ == "__main__":
    main()
