"""Names and rates the whole package shares, each defined once (imports nothing of ours)."""

# The robot's control rate: clips are resampled to it, the tasks step at it, every dataset records it.
CONTROL_FPS = 20
CONTROL_DT = 1.0 / CONTROL_FPS

# The Allegro hand's fingertip keypoints (first, middle, ring finger, thumb), named as the robot
# MJCF's sites (a human hand's are indices of its 21 keypoints: `lerobot_hop.robot.keypoints`).
ROBOT_FINGERTIPS = ("ff_tip", "mf_tip", "rf_tip", "th_tip")
