"""The data contract shared by the retargeting export, the task demos, the envs and the policy.

Every LeRobotDataset this project writes has these features, so a prior pretrained on retargeted
human clips finetunes on task demos without any remapping, and the envs' observations arrive in
`lerobot-eval` under the same keys.
"""

from __future__ import annotations

from lerobot_hop.robot.model import JOINT_NAMES, NUM_JOINTS, ROBOT_TYPE

NUM_POINTS = 100  # object-surface points per frame (HOP: 100, raw xyz in the robot base frame)
CONTEXT_STEPS = 16  # HOP's history length

STATE = "observation.state"
ACTION = "action"
POINTCLOUD = "observation.pointcloud"
# Flattened point cloud: LeRobot's diffusion policy needs a 1-D environment_state (or an image).
ENVIRONMENT_STATE = "observation.environment_state"
# The task envs' depth image (`pixels`, obs_type=pointcloud_pixels) as lerobot-eval names it; the
# retargeting export stores its depth images under the same key, as 1-channel 8-bit PNG frames.
DEPTH_IMAGE = "observation.image"

# Env observation keys, as lerobot-eval maps them: agent_pos -> observation.state,
# environment_state -> observation.environment_state, any other array key k -> observation.k.
ENV_AGENT_POS = "agent_pos"
ENV_POINTCLOUD = "pointcloud"
ENV_ENVIRONMENT_STATE = "environment_state"


def dataset_features(
    num_points: int = NUM_POINTS, with_environment_state: bool = True, depth_size: int | None = None
) -> dict[str, dict]:
    """`features` argument of `LeRobotDataset.create` for robot data of this project (with a
    `depth_size`² depth image when given)."""
    features = {
        STATE: {"dtype": "float32", "shape": (NUM_JOINTS,), "names": list(JOINT_NAMES)},
        ACTION: {"dtype": "float32", "shape": (NUM_JOINTS,), "names": list(JOINT_NAMES)},
        POINTCLOUD: {"dtype": "float32", "shape": (num_points, 3), "names": ["point", "xyz"]},
    }
    if with_environment_state:
        features[ENVIRONMENT_STATE] = {"dtype": "float32", "shape": (num_points * 3,), "names": None}
    if depth_size is not None:
        shape = (depth_size, depth_size, 1)
        features[DEPTH_IMAGE] = {"dtype": "image", "shape": shape, "names": ["height", "width", "channels"]}
    return features


__all__ = [
    "ACTION",
    "CONTEXT_STEPS",
    "DEPTH_IMAGE",
    "ENVIRONMENT_STATE",
    "ENV_AGENT_POS",
    "ENV_ENVIRONMENT_STATE",
    "ENV_POINTCLOUD",
    "NUM_POINTS",
    "POINTCLOUD",
    "ROBOT_TYPE",
    "STATE",
    "dataset_features",
]
