"""Retargeting human hand-object clips onto the xArm7 + Allegro hand (HOP §3.2, Eq. 1).

mapping (human keypoints -> robot targets), contact (the contact term and the interaction-fidelity
measure), optimizer (Eq. 1: Levenberg-Marquardt, NLopt L-BFGS as the reference), sim (MuJoCo
scene, object as a mocap body, forbidden contacts, fingertip penetration), randomize (per-attempt
setups), attempt (one attempt, pruning), clips / backends / results / summary / run (the resumable
`hop-retarget` job).
"""

from lerobot_hop.retarget.attempt import AttemptResult, ClipRetargeter, RetargetConfig, prepare_clip

__all__ = ["AttemptResult", "ClipRetargeter", "RetargetConfig", "prepare_clip"]
