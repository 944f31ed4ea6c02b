"""What differs between the attempts on one clip: table pose, initial joint state, clip placement.

Each attempt draws its setup from its own seed, so any attempt can be replayed alone and the result
does not depend on which worker ran it or in what order (the Ray and local backends agree).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_hop.robot import ARM_JOINTS, home_qpos, joint_limits, ready_qpos

INIT_POSES = {"ready": ready_qpos, "home": home_qpos}


@dataclass
class RandomizationConfig:
    """Uniform ranges (±) around the nominal setup. The clip is placed by a yaw about the vertical
    through the object's first position plus an x-y shift; the table moves on its own, so the same
    motion meets the table edge at different places.

    init_pose: the joint state the initial states are drawn around: "ready", the tasks' start
    keyframe (so the corpus's arm works in the tasks' inverse-kinematics branch: wrist joint 5 near
    π), or "home" (the xArm's, wrist joint 5 at 0; its solutions sit in other branches)."""

    table_xy: float = 0.05
    table_yaw: float = 0.1
    placement_xy: float = 0.05
    placement_yaw: float = 0.2
    init_arm_noise: float = 0.3
    init_hand_noise: float = 0.1
    init_pose: str = "ready"

    def __post_init__(self) -> None:
        if self.init_pose not in INIT_POSES:
            raise ValueError(f"init_pose must be one of {sorted(INIT_POSES)}, got {self.init_pose!r}")


@dataclass
class AttemptSetup:
    seed: int
    table_xy: tuple[float, float]
    table_yaw: float
    placement: np.ndarray  # (4, 4) world-from-clip transform applied to hand and object
    q_init: np.ndarray  # (23,) joint state the first frame's solve starts from

    def metrics(self) -> dict:
        yaw = float(np.arctan2(self.placement[1, 0], self.placement[0, 0]))
        return {
            "seed": self.seed,
            "table_x": self.table_xy[0],
            "table_y": self.table_xy[1],
            "table_yaw": self.table_yaw,
            "placement_x": float(self.placement[0, 3]),
            "placement_y": float(self.placement[1, 3]),
            "placement_yaw": yaw,
        }


def attempt_seed(job_seed: int, clip_index: int, attempt: int) -> int:
    """A well-mixed 32-bit seed per (job, clip, attempt)."""
    return int(np.random.SeedSequence([job_seed, clip_index, attempt]).generate_state(1)[0])


def sample_setup(
    seed: int, table_xy: tuple[float, float], pivot_xy: np.ndarray, config: RandomizationConfig
) -> AttemptSetup:
    rng = np.random.default_rng(seed)
    table = (
        float(table_xy[0] + rng.uniform(-config.table_xy, config.table_xy)),
        float(table_xy[1] + rng.uniform(-config.table_xy, config.table_xy)),
    )
    table_yaw = float(rng.uniform(-config.table_yaw, config.table_yaw))
    yaw = rng.uniform(-config.placement_yaw, config.placement_yaw)
    shift = rng.uniform(-config.placement_xy, config.placement_xy, size=2)
    c, s = np.cos(yaw), np.sin(yaw)
    placement = np.eye(4)
    placement[:2, :2] = [[c, -s], [s, c]]
    placement[:2, 3] = pivot_xy - placement[:2, :2] @ pivot_xy + shift
    pose = INIT_POSES[config.init_pose]()
    noise = np.full(len(pose), config.init_hand_noise)
    noise[: len(ARM_JOINTS)] = config.init_arm_noise
    limits = joint_limits()
    q_init = np.clip(pose + rng.uniform(-noise, noise), limits[:, 0], limits[:, 1])
    return AttemptSetup(seed, table, table_yaw, placement, q_init)
