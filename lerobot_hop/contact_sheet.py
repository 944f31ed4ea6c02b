"""A contact sheet: rollouts side by side, one row each, at evenly spaced instants (a PNG).

Shared by the task renderer (`lerobot_hop.envs.render`) and the retargeting renderer
(`lerobot_hop.retarget.render`), so videos can be judged at a glance.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lerobot_hop.constants import CONTROL_FPS


def contact_sheet(rows: dict[str, list[np.ndarray]], path: Path, instants: int = 5) -> None:
    """One row per entry of `rows` (label -> RGB frames at the control rate), `instants` columns."""
    fig, axes = plt.subplots(len(rows), instants, figsize=(2.2 * instants, 2.4 * len(rows)), squeeze=False)
    for row, (label, frames) in zip(axes, rows.items(), strict=True):
        steps = np.linspace(0, len(frames) - 1, instants).round().astype(int)
        for ax, step in zip(row, steps, strict=True):
            ax.imshow(frames[step])
            ax.set_title(f"t = {step / CONTROL_FPS:.1f} s", fontsize=7)
            ax.axis("off")
        row[0].text(-0.05, 0.5, label, transform=row[0].transAxes, ha="right", va="center", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
