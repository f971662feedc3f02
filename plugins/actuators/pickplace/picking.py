"""Putting one seen object in the bin: a closer look, a top grasp across its narrow side, lift, carry, let go.

Toys are 3-6 cm and stand apart enough on the table for a top-down parallel
gripper: the jaws close across the footprint's minor axis (the segment's
``yaw`` is its major axis, and :func:`~groundling.robot.kinematics.top_down`
closes the fingers across its heading), at half the object's height, where a
ball is widest and a prism still has two faces to hold. Before going down the
hand may have stopped with the palm camera above the object (a closer look,
see :mod:`.closer_look`, whose footprint comes as ``view``): the shoulder's slanted view puts a prism's heading 5-20
degrees off, and jaws that far off pinch two corners and turn it out. The
jaws open a little wider than the object's minor extent (than its diagonal,
for a nearly square footprint seen only from the shoulder, whose axes are a
guess), so a neighbour touching its long side is not pushed, and close with
a gentle force. Whether the grasp held is read from the gripper
(``holding``), as a real gripper reports it; the object is let go with its
bottom just over the bin's rim. After each object the arm folds out of the
camera's view, so the next look sees the whole table.

Everything here comes from the segment (perception) and the arm's own state;
the world is never read.

The module holds :class:`PickSettings`, :class:`PickOutcome`, :class:`Seen` and :func:`put_in_bin`.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.robot.kinematics import IKError, top_down

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["PickOutcome", "PickSettings", "Seen", "put_in_bin"]


class _Seen(typing.Protocol):
    @property
    def centroid(self) -> np.ndarray: ...
    @property
    def top_z(self) -> float: ...
    @property
    def yaw(self) -> float: ...
    @property
    def extent(self) -> tuple[float, float]: ...


@dataclasses.dataclass
class PickSettings:
    """Heights and widths of the pick, metres; ``speed`` is the joint-speed fraction of the moves.

    ``grip_force_n`` holds a 60 g toy many times over; squeezing harder only
    sinks the fingers into the contact and turns a prism out of the jaws.
    """

    above_m: float = 0.10
    grasp_fraction: float = 0.5
    min_grasp_z: float = 0.012
    open_margin_m: float = 0.02
    max_open_m: float = 0.08
    carry_height_m: float = 0.25
    grip_force_n: float = 20.0
    speed: float = 0.6
    timeout_s: float = 30.0
    gripper_timeout_s: float = 15.0  # the jaws settle in well under a second; a simulator slowed by a loaded machine takes longer

    def __post_init__(self) -> None:
        if not 0.0 < self.grasp_fraction < 1.0:
            raise ValueError("grasp_fraction must be between 0 and 1")
        if self.max_open_m <= 0 or self.above_m <= 0:
            raise ValueError("max_open_m and above_m must be positive")


@dataclasses.dataclass(frozen=True)
class PickOutcome:
    """``ok`` when the object was let go over the bin; otherwise ``cause`` (unreachable, grasp, dropped, arm) and why."""

    ok: bool
    cause: str = ""
    detail: str = ""


def _grasp_yaw(major_axis: float) -> float:
    """The tool heading along the major axis, folded into (-pi/2, pi/2] so the wrist turns the short way."""
    yaw = math.atan2(math.sin(major_axis), math.cos(major_axis))
    if yaw > math.pi / 2:
        yaw -= math.pi
    elif yaw <= -math.pi / 2:
        yaw += math.pi
    return yaw


def _tool_yaw(pose: np.ndarray) -> float:
    """The heading of the tool's x axis (what :func:`top_down` turns) in a tool pose."""
    return math.atan2(float(pose[1, 0]), float(pose[0, 0]))


def _headings_near(major_axis: float, current: float, *, square: bool) -> list[float]:
    """The tool headings that grasp the same footprint (every half turn; every quarter for a square one), nearest ``current`` first."""
    step = math.pi / 2 if square else math.pi
    base = current + ((major_axis - current + step / 2) % step - step / 2)
    return sorted((base + k * step for k in range(-2, 3)), key=lambda y: abs(y - current))[:2]


def _opening(seen: _Seen, s: PickSettings, *, seen_from_above: bool = False) -> float:
    """How wide to open: past the minor extent, and past the diagonal of a nearly square footprint.

    A square footprint's axes, from the shoulder's slanted view, are a guess
    between its two pairs of faces (or its diagonals, on a rotated cube): the
    jaws must clear its corners whichever way they come down, or a fingertip
    lands on one and the grasp pinches an edge. Seen from straight above, the
    sides are known, and the narrower opening keeps the fingers off neighbours.
    """
    length, width = (float(e) for e in seen.extent)
    clear = width
    if width > 0.8 * length and not seen_from_above:
        clear = math.hypot(length, width)
    elif width > 0.87 * length:  # seen from above, a square one may be taken across either pair of faces
        clear = length
    return min(s.max_open_m, clear + s.open_margin_m)


class _View(typing.Protocol):
    xy: np.ndarray
    yaw: float
    extent: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Seen:
    """What a pick needs of an object: its centre at mid height, top, heading of its long side and footprint size."""

    centroid: np.ndarray
    top_z: float
    yaw: float
    extent: tuple[float, float]


def put_in_bin(arm: Arm, seen: _Seen, drop_xyz: typing.Sequence[float], settings: PickSettings | None = None, *, view: _View | None = None) -> PickOutcome:
    """Pick ``seen`` from the table and let it go with its bottom at ``drop_xyz`` (base frame: just over the bin's rim).

    The hand is lowered as far as the object hangs below it, so a small toy
    falls no further than a large one and does not bounce out.

    ``view`` is the object's footprint from the palm camera straight above it
    (a closer look, which leaves the hand there); its centre, heading and size
    then replace the shoulder's.
    """
    s = settings or PickSettings()
    if view is not None:
        z = float(seen.centroid[2])
        # from above, a ball's or a prism's sides project short onto the plane of its top: open for the larger size
        extent = (max(view.extent[0], seen.extent[0]), max(view.extent[1], seen.extent[1]))
        seen = Seen(np.array([view.xy[0], view.xy[1], z]), float(seen.top_z), float(view.yaw), extent)
    centre = np.asarray(seen.centroid, dtype=float)
    grasp = np.array([centre[0], centre[1], max(s.min_grasp_z, s.grasp_fraction * float(seen.top_z))])
    opening = _opening(seen, s, seen_from_above=view is not None)
    above = grasp + [0.0, 0.0, max(s.above_m, float(seen.top_z) - grasp[2] + 0.05)]
    table_z = 2.0 * centre[2] - float(seen.top_z)  # the centroid is at mid height
    bin_above = np.asarray(drop_xyz, dtype=float) + [0.0, 0.0, grasp[2] - table_z]
    headings = [_grasp_yaw(float(seen.yaw))]
    if view is not None:  # the hand is above the object already: the grasp nearest its heading turns the wrist least
        headings = _headings_near(float(seen.yaw), _tool_yaw(arm.pose()), square=seen.extent[1] > 0.87 * seen.extent[0]) + headings
    orientation, problem = None, ""
    for yaw in headings:
        try:
            for point in (np.array([grasp[0], grasp[1], s.carry_height_m]), above, grasp):
                arm.solve(point, top_down(yaw))
        except IKError as exc:
            problem = str(exc)
            continue
        orientation = top_down(yaw)
        break
    if orientation is None:
        return PickOutcome(False, "unreachable", f"no arm pose reaches the object at {np.round(grasp, 3).tolist()}: {problem}")
    if not arm.start_gripper("width", opening, timeout=s.gripper_timeout_s).wait():
        return PickOutcome(False, "arm", "the gripper did not open")
    # joint-space moves are not straight lines: from the folded parking pose (or anywhere low) a direct one
    # sweeps the hand through the toys; the ready pose, then a point high over the object, keep it above them
    high = np.array([grasp[0], grasp[1], s.carry_height_m])
    if view is None:  # after a closer look the hand is already above the toys, a few centimetres away
        if arm.pose()[2, 3] < s.carry_height_m - 0.02 and not arm.home(speed=s.speed, timeout=s.timeout_s):
            return PickOutcome(False, "arm", "did not reach the ready pose")
        if not arm.move_pose(high, orientation, speed=s.speed, timeout=s.timeout_s):
            return PickOutcome(False, "arm", "did not reach the pose high over the object")
    if not arm.start_linear(above, orientation, timeout=s.timeout_s).wait():
        return PickOutcome(False, "arm", "did not reach the pose above the object")
    if not arm.start_linear(grasp, orientation, timeout=s.timeout_s).wait():
        return PickOutcome(False, "arm", "did not reach the grasp")
    held = arm.close_gripper(force=s.grip_force_n, timeout=s.gripper_timeout_s)
    closed_mm = arm.state().gripper_width * 1000
    lift = np.array([grasp[0], grasp[1], s.carry_height_m])
    if not arm.start_linear(lift, orientation, timeout=s.timeout_s).wait():
        return PickOutcome(False, "arm", "could not lift")
    # the gripper's word after the lift is the one that counts: a close that settled slowly may read "nothing"
    # a moment before the jaws report the grasp, and a grasp can be lost as the object leaves the table
    if not arm.state().holding:
        arm.open_gripper(timeout=s.gripper_timeout_s)
        what = "closed on nothing" if not held else "lost it on the lift"
        return PickOutcome(False, "grasp", f"the jaws {what} ({closed_mm:.0f} mm apart when closed)")
    # over the bin at carrying height first, then straight down: a joint-space move to the low drop pose
    # could swing the object through the bin's wall
    over_bin = np.array([bin_above[0], bin_above[1], max(s.carry_height_m, bin_above[2])])
    try:
        carried = arm.move_pose(over_bin, orientation, speed=s.speed, timeout=s.timeout_s)
    except IKError as exc:
        return PickOutcome(False, "unreachable", f"the bin is out of reach: {exc}")
    if carried:
        carried = arm.start_linear(bin_above, orientation, timeout=s.timeout_s).wait()
    if not carried:
        arm.open_gripper(timeout=s.gripper_timeout_s)
        return PickOutcome(False, "arm", "did not reach the bin")
    still = arm.state().holding
    arm.open_gripper(timeout=s.gripper_timeout_s)
    # straight up out of the bin before going anywhere: a toy that leans on a finger as the jaws open is left
    # behind in the bin, not carried off sideways
    arm.start_linear(over_bin, orientation, timeout=s.timeout_s).wait()
    if not still:
        return PickOutcome(False, "dropped", "the object slipped out on the way to the bin")
    return PickOutcome(True)
