"""Privileged scripted experts: the few-demo data source for BC finetuning.

Each expert reads the simulator state (object pose, handle pose) that a policy never sees, plans a
short sequence of palm waypoints and hand postures, and tracks it with arm IK on the robot's
pinocchio model. Segments are resolved lazily, when they start, so later waypoints can depend on
what happened (e.g. where the object ended up in the hand).
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from lerobot_hop.constants import CONTROL_DT
from lerobot_hop.envs.base import HopTaskEnv
from lerobot_hop.envs.grasp_drop import GraspDropEnv
from lerobot_hop.envs.grasp_lift import GraspLiftEnv
from lerobot_hop.envs.grasp_pour import GraspPourEnv
from lerobot_hop.envs.ik import NUM_ARM, ArmIK
from lerobot_hop.envs.lift_throw import LiftThrowEnv
from lerobot_hop.envs.open_cabinet import OpenCabinetEnv
from lerobot_hop.robot import ready_qpos

# Hand postures (16 joints: ff, mf, rf, th x 4). Grasp postures oppose the thumb under the palm.
# An arm command moves each joint at most the xArm's rated joint speed (180 deg/s) per control step:
# tracking a turn near a singular wrist, the IK can swing two joints against each other by half a
# radian in one step, which the arm could not follow nor a policy predict.
MAX_JOINT_STEP = np.pi * CONTROL_DT
HAND_OPEN = np.array([0.0, 0.3, 0.2, 0.2] * 3 + [1.396, 0.9, 0.3, 0.3])
HAND_GRASP = np.array([0.0, 1.6, 1.0, 0.8] * 3 + [1.396, 0.9, 0.9, 1.0])
# The grasp closed further (the servos squeeze harder against the object): a bottle tipped by its own
# weight needs more grip than one lifted upright.
HAND_SQUEEZE = np.array([0.0, 1.6, 1.4, 1.2] * 3 + [1.396, 1.1, 1.2, 1.4])
# Fingers straight down, thumb swung aside: the rim grasp's and the drawer hook's approach posture.
HAND_FINGERS_DOWN = np.array([0.0, 1.4, 0.1, 0.1] * 3 + [0.6, 0.2, 0.2, 0.2])
# Rim grasp for wide, flat objects (the bowl): fingers down outside the far wall, the opposed thumb
# inside it; closing pinches the wall between them.
HAND_RIM_OPEN = np.array([0.0, 1.4, 0.1, 0.1] * 3 + [1.396, 0.9, 0.3, 0.3])
HAND_RIM_GRASP = np.array([0.0, 1.5, 0.6, 0.9] * 3 + [1.396, 0.9, 0.9, 1.0])
HAND_HOOK = np.array([0.0, 1.5, 1.3, 1.2] * 3 + [0.6, 0.2, 0.2, 0.2])

Target = np.ndarray | Callable[[HopTaskEnv], np.ndarray]


@dataclass
class Segment:
    """Move the palm to `position` (world) and the hand to `hand` over `steps` control steps, turning
    the palm to `rotation` (default: the plan's). With `joint_space`, each step's IK starts from the
    straight joint-space line to the goal's solution (`ArmIK.reach`) instead of the last command: a
    hand turned over that warm-started tracking would drive into a joint limit."""

    position: Target
    hand: np.ndarray
    steps: int
    rotation: Target | None = None
    joint_space: bool = False


def pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The 4x4 homogeneous pose."""
    homogeneous = np.eye(4)
    homogeneous[:3, :3], homogeneous[:3, 3] = rotation, position
    return homogeneous


def palm_down_rotation(forward: np.ndarray) -> np.ndarray:
    """Palm facing down (palm normal x_p = -z), fingers pointing along the horizontal `forward`."""
    z_axis = np.array([forward[0], forward[1], 0.0])
    z_axis /= np.linalg.norm(z_axis)
    x_axis = np.array([0.0, 0.0, -1.0])
    return np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)


def footprint_is_round(vertices: np.ndarray, tolerance: float = 0.1) -> bool:
    """Whether the horizontal footprint is about as wide in every direction (cans, bowls; not boxes)."""
    angles = np.linspace(0.0, np.pi, 16, endpoint=False)
    widths = np.ptp(vertices[:, :2] @ np.stack([np.cos(angles), np.sin(angles)]), axis=0)
    return bool(widths.max() / widths.min() < 1 + tolerance)


class ScriptedExpert(abc.ABC):
    """Tracks a list of segments with IK; holds the last waypoint once the plan is exhausted."""

    def __init__(self):
        self.ik = ArmIK(rest=ready_qpos())

    @abc.abstractmethod
    def plan(self, env: HopTaskEnv) -> tuple[np.ndarray, list[Segment]]:
        """(palm rotation, segments) for the episode that env has just reset into."""

    def reset(self, env: HopTaskEnv) -> None:
        self.rotation, self.segments = self.plan(env)
        self.command = env.joint_positions()
        pose = self.ik.pose(self.command)
        self.position, self.hand = pose[:3, 3].copy(), self.command[7:].copy()
        self.palm_rotation = pose[:3, :3].copy()  # commanded now; turns toward self.rotation per segment
        self.index, self.step_in_segment = 0, 0
        self._start = (self.position, self.hand, self.palm_rotation)
        self._goal: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def replan_needed(self, env: HopTaskEnv, finished: int) -> bool:
        """Called when segment `finished` ends; True restarts the plan from the current state."""
        return False

    def act(self, env: HopTaskEnv) -> np.ndarray:
        seed, iterations = self.command, 10  # warm-started from the last command
        if self.index < len(self.segments):
            segment = self.segments[self.index]
            if self._goal is None:
                target = segment.position(env) if callable(segment.position) else segment.position
                rotation = segment.rotation(env) if callable(segment.rotation) else segment.rotation
                self._start = (self.position, self.hand, self.palm_rotation)
                self._goal = (
                    np.asarray(target),
                    segment.hand,
                    self.rotation if rotation is None else rotation,
                )
                if segment.joint_space:
                    goal_pose = pose(self._goal[2], self._goal[0])
                    self._joint_path = (self.command.copy(), self.ik.reach(self.command, goal_pose))
            self.step_in_segment += 1
            alpha = self.step_in_segment / segment.steps
            self.hand = self._start[1] + alpha * (self._goal[1] - self._start[1])
            self.position = self._start[0] + alpha * (self._goal[0] - self._start[0])
            # slerp the palm too: a rotation commanded at once jumps the wrist joints by radians
            # in one control step, which no policy can tell from the observation that precedes it
            start_rotation = self._start[2]
            turn = pin.log3(start_rotation.T @ self._goal[2])
            self.palm_rotation = start_rotation @ pin.exp3(alpha * turn)
            if segment.joint_space:  # each step's solution descends from the straight joint path
                start, goal = self._joint_path
                seed, iterations = start + alpha * (goal - start), 30
            if self.step_in_segment >= segment.steps:
                self.index, self.step_in_segment, self._goal = self.index + 1, 0, None
                if self.replan_needed(env, self.index - 1):
                    self.rotation, self.segments = self.plan(env)
                    self.index = 0
        solved = self.ik.solve(seed, pose(self.palm_rotation, self.position), iterations=iterations)
        move = np.clip(solved[:NUM_ARM] - self.command[:NUM_ARM], -MAX_JOINT_STEP, MAX_JOINT_STEP)
        solved[:NUM_ARM] = self.command[:NUM_ARM] + move
        self.command = solved
        self.command[7:] = self.hand
        return self.command.astype(np.float32)


class GraspLiftExpert(ScriptedExpert):
    """Top-down grasp, thumb on the near side and fingers on the far side, then lift to the goal.

    Objects wider than the hand's squeeze (the bowl) get a rim grasp instead: fingers outside the
    far wall, thumb inside it.
    """

    clearance = 0.02  # palm face above the object's top
    min_palm_height = 0.13  # the opposed thumb reaches ~0.12 m below the palm origin
    thumb_offset = -0.025  # palm-frame z of the opposed thumb tip's inner surface (-0.033) + 8 mm margin
    max_squeeze_half_width = 0.065
    rim_finger_offset = -0.007  # palm origin to fingers' inner face, minus a 1 cm gap to the rim
    rim_palm_height = 0.15  # fingertips ~1.5 cm above the table
    # the footprint axes a squeeze may span (thumb to fingers along one of them, or its opposite)
    squeeze_axes: tuple[str, ...] = ("minor_axis", "major_axis")

    def grasp_frame(self, env: GraspLiftEnv) -> tuple[np.ndarray, np.ndarray, bool]:
        """Palm rotation and position at the grasp, and whether it is a rim grasp."""
        centre = env.object_centre()
        origin, rotation = env.object_pose()
        hull = env.geometry.hull_vertices @ rotation.T + origin  # exact extents, unlike 100 points
        radial = centre[:2] / np.linalg.norm(centre[:2])
        if footprint_is_round(env.geometry.hull_vertices):
            # a cylinder's yaw is invisible in its point cloud: grasp it radially, whatever the yaw
            forward = np.array([*radial, 0.0])
        else:
            # squeeze across a footprint principal axis (box faces), whichever is closest to radial
            axes = [rotation[:2, :2] @ getattr(env.geometry.model, a)[:2] for a in self.squeeze_axes]
            candidates = [a / np.linalg.norm(a) for a in axes] + [-a / np.linalg.norm(a) for a in axes]
            forward = np.array([*max(candidates, key=lambda a: float(a @ radial)), 0.0])
        along = (hull - centre) @ forward
        rim = float(np.ptp(along)) / 2 > self.max_squeeze_half_width
        if rim:
            position = np.array([centre[0], centre[1], self.rim_palm_height]) + forward * (
                float(along.max()) + self.rim_finger_offset
            )
        else:
            height = max(float(hull[:, 2].max()) + self.clearance, env.support_height + self.min_palm_height)
            # the thumb's inner surface just behind the object's near side
            position = np.array([centre[0], centre[1], height]) + forward * (
                float(along.min()) - self.thumb_offset
            )
        return palm_down_rotation(forward), position, rim

    lift_check_segment = 3  # after the first 3 cm of lift
    max_attempts = 3

    def reset(self, env: GraspLiftEnv) -> None:
        super().reset(env)
        self.attempts = 1

    def replan_needed(self, env: GraspLiftEnv, finished: int) -> bool:
        """Retry the grasp (from above, at the object's new pose) when the lift check shows a miss."""
        if finished != self.lift_check_segment or self.attempts >= self.max_attempts:
            return False
        missed = env.object_centre()[2] - env.initial_centre_z < 0.01
        self.attempts += missed
        return bool(missed)

    def lift_target(self, env: GraspLiftEnv) -> np.ndarray:
        """Palm position that brings the object, where it sits in the hand now, to the goal."""
        return env.goal - (env.object_centre() - env.palm_position())

    def grasp_segments(self, env: GraspLiftEnv) -> tuple[np.ndarray, list[Segment], np.ndarray, np.ndarray]:
        """Palm rotation, the approach-close-raise segments, and the open and closed hand postures."""
        rotation, grasp, rim = self.grasp_frame(env)
        open_hand, closed_hand = (HAND_RIM_OPEN, HAND_RIM_GRASP) if rim else (HAND_OPEN, HAND_GRASP)
        segments = [
            Segment(grasp + np.array([0.0, 0.0, 0.12]), open_hand, 30),
            Segment(grasp, open_hand, 25),
            Segment(grasp, closed_hand, 25),
            Segment(grasp + np.array([0.0, 0.0, 0.03]), closed_hand, 10),  # ends the lift check
        ]
        return rotation, segments, open_hand, closed_hand

    def plan(self, env: GraspLiftEnv) -> tuple[np.ndarray, list[Segment]]:
        rotation, segments, _, closed_hand = self.grasp_segments(env)
        return rotation, [
            *segments,
            Segment(self.lift_target, closed_hand, 50),
            Segment(self.lift_target, closed_hand, 20),
        ]


class LiftThrowExpert(GraspLiftExpert):
    """Grasp & lift, swing toward the bucket and let go on the way so the object flies in."""

    carry_height = 0.30  # object centre height while carrying
    release_lead = 0.10  # open the hand this far (m) before the palm is over the bucket
    retreat_height = 0.15  # raise the open hand this far after the release

    def over_bucket(self, lead: float) -> Callable[[LiftThrowEnv], np.ndarray]:
        """Palm target putting the object `lead` metres short of the point above the bucket."""

        def target(env: LiftThrowEnv) -> np.ndarray:
            in_hand = env.object_centre() - env.palm_position()
            aim = env.bucket_centre + np.array([0.0, 0.0, self.carry_height])
            direction = (aim - env.object_centre()) * np.array([1.0, 1.0, 0.0])
            direction /= max(np.linalg.norm(direction), 1e-6)
            return aim - in_hand - lead * direction

        return target

    def plan(self, env: LiftThrowEnv) -> tuple[np.ndarray, list[Segment]]:
        rotation, segments, open_hand, closed_hand = self.grasp_segments(env)
        return rotation, [
            *segments,
            Segment(self.carry_target, closed_hand, 30),
            Segment(self.over_bucket(self.release_lead), closed_hand, 25),
            # keep moving toward (and 5 cm past) the bucket centre while the hand opens over 1 s:
            # opening faster flicks the object past the bucket
            Segment(self.over_bucket(-0.05), open_hand, 20),
            # then lift the open hand clear, so an object that landed against the fingers rests
            Segment(self.retreat_target, open_hand, 30),
        ]

    def retreat_target(self, env: LiftThrowEnv) -> np.ndarray:
        return env.palm_position() + np.array([0.0, 0.0, self.retreat_height])

    def carry_target(self, env: LiftThrowEnv) -> np.ndarray:
        """Straight up from where the object was grasped, to carry height."""
        centre = env.object_centre()
        return env.palm_position() + np.array([0.0, 0.0, self.carry_height - centre[2]])


class GraspDropExpert(LiftThrowExpert):
    """Grasp the brick off its block, carry it over the bowl, lower it and open the hand."""

    carry_height = 0.20  # brick centre height while carrying (the bowl's rim is at 0.06)
    release_height = 0.11  # brick centre height when the hand opens over the bowl centre

    def over_bowl(self, height: float) -> Callable[[GraspDropEnv], np.ndarray]:
        """Palm target putting the brick's centre `height` above the bowl's centre."""

        def target(env: GraspDropEnv) -> np.ndarray:
            in_hand = env.object_centre() - env.palm_position()
            return env.bucket_centre + np.array([0.0, 0.0, height]) - in_hand

        return target

    def plan(self, env: GraspDropEnv) -> tuple[np.ndarray, list[Segment]]:
        rotation, segments, open_hand, closed_hand = self.grasp_segments(env)
        return rotation, [
            *segments,
            Segment(self.carry_target, closed_hand, 25),
            Segment(self.over_bowl(self.carry_height), closed_hand, 35),
            Segment(self.over_bowl(self.release_height), closed_hand, 20),
            Segment(self.over_bowl(self.release_height), open_hand, 15),
            Segment(self.retreat_target, open_hand, 30),
        ]


class GraspPourExpert(LiftThrowExpert):
    """Grasp the bottle from above, lift it, then tip it about the horizontal axis across the way to
    the bowl while moving the cap above the bowl, and hold it there."""

    carry_height = 0.30  # bottle centre height while carrying
    pour_tilt = 2.0  # rad the palm pitches forward from facing down: the axis ends 25 degrees below
    # the horizontal, within 15 degrees of the line from the cap, this high and this far short of the
    # bowl's centre, to the centre of its opening
    cap_above_rim = 0.05
    cap_short = 0.065
    squeeze_hand = HAND_SQUEEZE
    turn_steps = 50
    lift_check_segment = 4  # after the rise, the approach, the close and 3 cm of lift
    squeeze_axes = ("minor_axis",)  # across the bottle's narrow side: a grip across its wide side
    # lets a tipped bottle slip out

    def pour_pose(self, env: GraspPourEnv) -> tuple[np.ndarray, np.ndarray]:
        """Palm rotation and position that tip the bottle, as it sits in the hand now, into the bowl.

        The fingers turn to point radially through the bowl, and the hand pitches forward about the
        horizontal axis across them: the squeeze (thumb to fingers) lies along the tipping direction,
        so the bottle's weight presses on fingers and thumb instead of pivoting it between them. A
        bottle held askew is turned by the correction that points its axis where a square-held one's
        (against the palm normal) would."""
        forward = np.array([*env.bucket_centre[:2], 0.0])
        forward /= np.linalg.norm(forward)
        rotation = pin.exp3(self.pour_tilt * np.cross([0.0, 0.0, 1.0], forward)) @ palm_down_rotation(forward)
        held = rotation @ env.palm_rotation().T @ env.bottle_axis()
        square = rotation @ np.array([-1.0, 0.0, 0.0])
        turn = np.cross(held, square)
        if np.linalg.norm(turn) > 1e-6:
            angle = np.arctan2(np.linalg.norm(turn), held @ square)
            rotation = pin.exp3(angle * turn / np.linalg.norm(turn)) @ rotation
        cap_in_palm = env.palm_rotation().T @ (env.cap_position() - env.palm_position())
        cap = env.bucket_centre - self.cap_short * forward
        cap[2] = env.config.bucket_height + self.cap_above_rim
        return rotation, cap - rotation @ cap_in_palm

    def plan(self, env: GraspPourEnv) -> tuple[np.ndarray, list[Segment]]:
        rotation, segments, _, closed_hand = self.grasp_segments(env)
        above_grasp = segments[0].position

        def rise(env: GraspPourEnv) -> np.ndarray:
            # straight up first, the hand as it is (turning or opening it beside the bottle can knock
            # it over): from a start the joint noise put low, the way over would sweep the fingers
            # through the standing bottle
            return np.array([*env.palm_position()[:2], max(above_grasp[2], env.palm_position()[2])])

        turn, settle = PourTarget(self), PourTarget(self)
        squeeze = self.squeeze_hand if np.array_equal(closed_hand, HAND_GRASP) else closed_hand
        return rotation, [
            Segment(rise, env.joint_positions()[7:].copy(), 15, rotation=env.palm_rotation()),
            *segments,
            Segment(self.carry_target, squeeze, 30),
            Segment(turn.position, squeeze, self.turn_steps, rotation=turn.rotation, joint_space=True),
            # aimed again from where the bottle sits in the hand after the turn (it slips a little)
            Segment(settle.position, squeeze, 40, rotation=settle.rotation),
        ]


class PourTarget:
    """A segment's pour pose, computed from the bottle in the hand when the segment starts."""

    def __init__(self, expert: GraspPourExpert):
        self.expert = expert
        self.pose: tuple[np.ndarray, np.ndarray] | None = None

    def rotation(self, env: GraspPourEnv) -> np.ndarray:
        return self._resolve(env)[0]

    def position(self, env: GraspPourEnv) -> np.ndarray:
        return self._resolve(env)[1]

    def _resolve(self, env: GraspPourEnv) -> tuple[np.ndarray, np.ndarray]:
        if self.pose is None:
            self.pose = self.expert.pour_pose(env)
        return self.pose


class OpenCabinetExpert(ScriptedExpert):
    """Fingers down behind the handle bar, curl into a hook, pull the drawer out."""

    finger_offset = 0.027  # palm-frame z of the straight-down fingers' centre line
    # palm origin above the bar: the fingers reach ~6 cm below it, so curled they wrap under it. At
    # 0.107 (the tips 1 mm below the bar) 5 mrad of arm-joint noise failed 3/8 openings: the tips
    # caught on the bar instead; at 0.035-0.075 none did, and at 0.065 none at 20 mrad either.
    hook_depth = 0.065
    pull_fraction = 0.95

    def plan(self, env: OpenCabinetEnv) -> tuple[np.ndarray, list[Segment]]:
        cfg = env.config
        forward = np.array([1.0, 0.0, 0.0])
        handle = env.handle_position()
        gap_centre = handle + forward * (cfg.handle_standoff + cfg.handle_radius) / 2
        hook = gap_centre - forward * self.finger_offset + np.array([0.0, 0.0, self.hook_depth])
        pulled = hook - forward * (cfg.travel * self.pull_fraction)
        return palm_down_rotation(forward), [
            Segment(hook + np.array([0.0, 0.0, 0.12]), HAND_FINGERS_DOWN, 30),
            Segment(hook, HAND_FINGERS_DOWN, 25),
            Segment(hook, HAND_HOOK, 15),
            Segment(pulled, HAND_HOOK, 80),
            Segment(pulled, HAND_HOOK, 20),
        ]
