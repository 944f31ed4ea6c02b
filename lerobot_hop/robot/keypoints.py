"""Robot keypoint frames and how the 21 human hand keypoints map onto them.

The MJCF carries one site per keypoint (`kp_<name>`); pinocchio sees each as a frame of the same
name. Human keypoints follow MANO/OpenPose order (0 wrist; thumb 1-4; index 5-8; middle 9-12;
ring 13-16; little 17-20). The Allegro hand has three fingers and a thumb, so the little finger
(17-20) has no robot counterpart; the human ring finger drives the Allegro's third finger.

    human        robot site          human        robot site
    0  wrist     kp_wrist            9  middle MCP kp_mf_mcp
    1  thumb CMC kp_th_cmc           10 middle PIP kp_mf_pip
    2  thumb MCP kp_th_mcp           11 middle DIP kp_mf_dip
    3  thumb IP  kp_th_ip            12 middle tip kp_mf_tip
    4  thumb tip kp_th_tip           13 ring MCP   kp_rf_mcp
    5  index MCP kp_ff_mcp           14 ring PIP   kp_rf_pip
    6  index PIP kp_ff_pip           15 ring DIP   kp_rf_dip
    7  index DIP kp_ff_dip           16 ring tip   kp_rf_tip
    8  index tip kp_ff_tip

`kp_palm` (centre of the palm's front face) has no human counterpart; task code uses it.
`kp_forearm` (the arm's joint-6 housing, on link6) has none either; retargeting uses it to keep
the wrist housing above the hand, clear of the table.
The robot hand is about 1.5-1.8x a human hand from knuckle to fingertip, so retargeting matches
the fingertips and lets the bigger palm sit farther back (see lerobot_hop.retarget.mapping).
"""

from __future__ import annotations

HUMAN_TO_ROBOT: dict[int, str] = {
    0: "wrist",
    1: "th_cmc", 2: "th_mcp", 3: "th_ip", 4: "th_tip",
    5: "ff_mcp", 6: "ff_pip", 7: "ff_dip", 8: "ff_tip",
    9: "mf_mcp", 10: "mf_pip", 11: "mf_dip", 12: "mf_tip",
    13: "rf_mcp", 14: "rf_pip", 15: "rf_dip", 16: "rf_tip",
}  # fmt: skip

ROBOT_KEYPOINTS: tuple[str, ...] = ("palm", "forearm", *HUMAN_TO_ROBOT.values())


def site_name(keypoint: str) -> str:
    """MJCF site (and pinocchio frame) name of a robot keypoint."""
    return f"kp_{keypoint}"
