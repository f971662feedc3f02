"""Picking and placing chess pieces with a parallel-jaw gripper, from what the robot has perceived.

:class:`Manipulator` turns "move the piece standing at this point to that
point" into arm motions over the bus, through the learner's
:class:`~groundling.robot.client.Arm`. It knows the board
from a :class:`~groundling.plugins.perception.chess.board.BoardEstimate`
(:meth:`~Manipulator.set_board`), the pieces' heights from a
:class:`~groundling.plugins.perception.chess.heights.HeightTable`, and what
stands around a piece from the shoulder camera's depth (:class:`ObstacleMap`).
It never reads the simulator.

Conventions, written down once:

* **Frames.** Positions are in the robot base frame (x forward, y left, z up,
  metres). The board frame is the estimate's: origin at the centre of the
  playing surface, x along the files (a -> h), y along the ranks (1 -> 8),
  z up along the board's normal. At yaw 0 rank 1 is nearest the robot and
  board +x points to the robot's right.
* **Heights** are along the board's normal, relative to the board plane. A
  piece is given by the base-frame point of its foot: ``(x, y)`` puts it on
  the board's surface; ``(x, y, z)`` on a surface at that height (the table
  beside the board is about 14 mm below the playing surface).
* **Grasps.** The hand comes straight down (``top_down``); the fingers close
  at :meth:`HeightTable.grasp_height` above the piece's foot (high enough
  that the palm, 39 mm above the grasp point, passes over the piece's own
  top). The closing axis is chosen per grasp, in this order, the first that
  keeps the hand clear of the neighbours by ``hand_margin_m`` and that the
  arm reaches: across the files (a chess piece faces along the files and is
  mirror-symmetric across them, so the jaws centre it on its foot), along
  them, the diagonals, then 15- and 7.5-degree steps. A knight is gripped
  across its narrow side (seen from depth, else across the files), or within
  30 degrees of it, or along its length, never obliquely in between: its
  sides are not opposed there, and squeezed it turns in the jaws about the
  closing axis (:data:`_KNIGHT_OFFSETS`). A place keeps the angle the piece was
  grasped at if it can (so the piece keeps facing the way it did). The
  hand's model is the Panda's from its collision meshes (:data:`PANDA_HAND`:
  fingers 21 mm wide and 14-25 mm thick, a palm 208 x 63 mm); the
  neighbours' are the convex hulls of bodies of revolution fitted to what
  the shoulder camera's depth shows of each of them (:class:`ObstacleMap`,
  refreshed by :meth:`Manipulator.observe` from a frame taken with the arm
  parked, and kept up to date for the pieces the robot moves itself). Before
  the fingers go down they open only a little wider than the piece (its
  width, from the first grasp of that type across that axis or a default,
  and what depth shows of it above the fingertips, plus ``open_margin_m``
  each side), never fully: fully open they would land on the neighbours.
  When no axis fits, the grasp moves up the piece (in quarters of the way
  to ``top_margin_m`` under its top; a pawn not onto its ball) and the search
  is repeated. The grasp height decides the place too (the palm must pass
  over the neighbours at the target, and the piece is let go at the height
  it is held at), so a transfer takes the lowest grasp that suits both
  ends. When nothing clears by ``hand_margin_m`` at any height, a grasp or
  place that clears by ``tight_margin_m`` (slightly negative: the hulls are
  wider than the pieces) is the last resort. A finger that lands on the
  piece itself (the jaws stand wider than planned) is answered by going
  down once more, opened wider; a grasp that closes on nothing where the
  servo moved it, by going down once more where it was planned.
* **Travel.** Between pieces the hand moves at the clearance height: the
  fingertips (empty) or the held piece's foot (holding) ``clearance_m`` above
  the tallest piece. Motions are open-loop timed trajectories
  (``cmd/trajectory``) through inverse-kinematics waypoints 1 cm apart (2 cm
  at the clearance height), so descents and lifts are straight lines and the
  timing runs on the robot's clock, whatever the simulation's speed; the
  time law keeps every joint within ``speed`` and its acceleration limits
  and accelerates gently near the pieces (``cartesian_acceleration``);
  arrivals are checked on the joint states. Parking (:data:`PARK`, the arm
  raised to the robot's left, out of the shoulder camera's view of the
  board and the slots) and leaving it are joint-space moves, checked to keep
  the whole hand above the pieces (through a point high over the board's
  centre when the direct way would not).
* **Servoing.** A servo that says where its camera looks from
  (:meth:`~groundling.plugins.actuators.chessplay.servoing.VisualServo.view_pose`)
  is taken there on the manipulator's own timed path, the wrist already
  turned for the grasp, and told that yaw: its look then starts without a
  slow streamed move and the descent after it needs no turn (a pick with
  one look took 7.4 s instead of 13.8 s).
* **Failures** are outcomes, never exceptions: a grasp that closes on
  nothing opens, lifts and reports ``"grasp"``; a jaw opening found wrong at
  the bottom (something pushed a finger) aborts before closing; a place that
  cannot be made puts the piece back where it was picked.
* **Off-board slots** (:class:`OffBoardSlots`, :func:`graveyard_in_board`,
  :func:`spare_in_board`; coordinates in squares, board frame): captured
  pieces go to the graveyard beside the board on the robot's right (board
  +x, beyond the h-file), 30 slots on a 1.1-square grid with columns at
  x = 5.3, 6.4, 7.5 and 8.6 squares and rows from y = -6.2 to 2.6 squares.
  They fill in the order the arm reaches them best: the first slots are
  reachable and in the shoulder camera's view for every board pose within
  8 cm and 25 degrees of the default one (the first 11 for 55 mm squares,
  the first 22 for 45 mm ones); the last ones only for most poses. The
  spare queen, rook, bishop and knight of each colour (for promotions)
  stand on the robot's left beyond the a-file, White's at x = -5.3 squares,
  y = -4.0, -2.9, -1.8, -0.7 (queen, rook, bishop, knight), Black's at
  x = -6.4 squares, y = -5.1, -4.0, -2.9, -1.8; all of them reachable and
  seen for every pose in that range. x = 5.3 squares clears a border of up to 0.8
  squares and the widest foot. Slots stand on the table, ``surface_m``
  (measured, about -14 mm) below the playing surface. A captured piece need
  not stand exactly on its slot: when the hand does not fit there between
  the pieces already in the graveyard, it is put down up to 0.45 squares
  away, where it does.

What it holds: :class:`ManipulationSettings`, :class:`ManipulationOutcome`
(:data:`CAUSES`), :class:`Manipulator`; :class:`ObstacleMap` with
:class:`Obstacle` and :func:`hand_clearance`, the hand model
(:class:`HandModel`, :data:`PANDA_HAND`); :class:`OffBoardSlots`,
:func:`graveyard_in_board`, :func:`spare_in_board` (:data:`GRAVEYARD_SLOTS`);
:data:`PARK`.

Example::

    manipulator = Manipulator(arm, measure_heights(frame, estimate, chess.Board()))
    manipulator.set_board(estimate)
    manipulator.observe(frame)                  # what stands where (depth), for choosing grasps
    outcome = manipulator.transfer(estimate.square_centre("e2"), estimate.square_centre("e4"), chess.PAWN)
    manipulator.park()
"""

from __future__ import annotations

import dataclasses
import math
import time
import typing

import chess
import cv2
import numpy as np

from groundling.bus.codec import encode
from groundling.bus.commands import JointTargets
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.robot.kinematics import (
    IKError,
    forward,
    jacobian,
    top_down,
)
from groundling.plugins.perception.chess.board import BoardEstimate
from groundling.plugins.perception.chess.heights import HeightTable

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["CAUSES", "GRAVEYARD_SLOTS", "PANDA_HAND", "PARK", "HandModel", "ManipulationOutcome", "ManipulationSettings",
           "Manipulator", "Obstacle", "ObstacleMap", "OffBoardSlots", "graveyard_in_board", "hand_clearance", "spare_in_board"]

CAUSES = ("", "grasp", "dropped", "unreachable", "timeout", "arm")

# Out of the shoulder camera's view of the table (the board, the graveyard and the spares), for board poses
# within 8 cm and 25 degrees of the default one: the arm raised and swung to the robot's left, hand at about
# (0.07, 0.38, 0.68) m. Found by a search over joint space for the pose nearest (in time at the joint
# velocity limits) to the working poses over the board; about a third of the way to the client's TUCKED.
PARK = np.array([0.76, -0.55, 0.618, -1.703, -0.362, 1.388, 0.785])

# Default widths of the pieces where the fingers close, in squares (what the gripper will meet; the first grasp
# of each type learns the real one). The widest of the three shipped families, across their files or ranks.
_WIDTH_SQUARES = {chess.PAWN: 0.46, chess.KNIGHT: 0.70, chess.BISHOP: 0.57, chess.ROOK: 0.60, chess.QUEEN: 0.61, chess.KING: 0.64}
_DIAGONAL_WIDENING = 0.32  # a square-cut piece (Lewis) is this much wider across its corners
_SELF_RADIUS_SQUARES = 0.45  # the piece being picked: depth points this close to its centre are itself
_PLACED_RADIUS_SQUARES = 0.36  # what a placed piece adds to the obstacle map
_AXIS_GROUPS = ((0.0, 90.0), (45.0, 135.0), (30.0, 60.0, 120.0, 150.0), (15.0, 75.0, 105.0, 165.0),
                tuple(7.5 + 15.0 * k for k in range(12)))
# A knight is gripped across its narrow side or near it (within 30 degrees), or along its length as the last
# resort; never obliquely in between. Its sides are not opposed there: the jaws squeeze it like a bar of soap,
# it turns about the closing axis while held (tilts by 20-70 degrees, seen in simulation) and is set down on
# the edge of its foot, a square off, or carried away in the fingers.
_KNIGHT_OFFSETS = ((0.0,), (-10.0, 10.0), (-20.0, 20.0), (-25.0, 25.0), (-30.0, 30.0), (90.0,))
# Widths of a knight where the jaws close on it when nothing was learned yet, in squares: across its narrow
# side and along its length (head to mane), with some room (a Staunton knight is 0.55 and 0.9).
_KNIGHT_NARROW_SQUARES, _KNIGHT_LONG_SQUARES = 0.62, 0.95
# A grasp moves up the piece in these steps (fractions of the way from its grasp height to the highest the pads
# may close, ``top_margin_m`` under its top) when the hand has no room lower down: higher on the piece, the palm
# passes over the neighbours' heads and the fingers meet the narrower parts of their bodies.
_RAISE_STEPS = (0.0, 0.25, 0.5, 0.75, 1.0)
# ... but not onto a pawn's head: its top third is a ball, on which the pads hold it at two points, and it swings
# about them as the hand moves (set down 2 cm off and lying, seen in simulation); nor onto a knight's head, whose
# sides slope (gripped there obliquely, one was set down 13 mm off). Fractions of its height.
_HIGHEST_GRASP_FRACTION = {chess.PAWN: 0.62, chess.KNIGHT: 0.7}


@dataclasses.dataclass(frozen=True)
class HandModel:
    """The Panda hand around its grasp point, as boxes, from the URDF's collision meshes (metres).

    ``u`` is along the closing axis, ``v`` across it, heights from the grasp
    point up. The palm is ``palm_half_length`` x ``palm_half_width`` (along,
    across) from ``palm_above_m`` up; each finger is ``finger_half_width``
    across and, from its inner face outwards, ``finger_thickness`` thick in
    the three height bands that start at ``finger_bands`` (its tip is 7.2 mm
    below the grasp point).
    """

    palm_half_length: float = 0.104
    palm_half_width: float = 0.0316
    palm_above_m: float = 0.039
    finger_half_width: float = 0.0105
    finger_bands: tuple[float, ...] = (-0.0072, 0.0005, 0.0082, 0.0159, 0.0236, 0.0313)
    finger_thickness: tuple[float, ...] = (0.0160, 0.0178, 0.0195, 0.0212, 0.0229, 0.0247)

    @property
    def fingertip_below_m(self) -> float:
        return -self.finger_bands[0]

    def boxes(self, opening: float) -> np.ndarray:
        """(k, 5) rows ``u0, u1, v0, v1, bottom`` for the fingers opened to ``opening`` and the palm."""
        rows = [(-self.palm_half_length, self.palm_half_length, -self.palm_half_width, self.palm_half_width, self.palm_above_m)]
        for bottom, thick in zip(self.finger_bands, self.finger_thickness):
            for sign in (1.0, -1.0):
                a, b = sign * opening / 2, sign * (opening / 2 + thick)
                rows.append((min(a, b), max(a, b), -self.finger_half_width, self.finger_half_width, bottom))
        return np.array(rows)


PANDA_HAND = HandModel()


@dataclasses.dataclass
class ManipulationSettings:
    """How fast and how carefully pieces are moved. SI units; ``speed`` is a joint speed in rad/s.

    ``speed`` and ``acceleration`` bound every joint (the Panda's limits are
    2.175-2.61 rad/s) on straight-line paths, ``joint_leg_acceleration`` on
    moves in joint space (to and from parking); ``travel_speed`` /
    ``approach_speed`` bound the grasp point's speed at the clearance height /
    going down to or up from a piece, ``cartesian_acceleration`` its
    acceleration there (gentle: faster, the arm's joints fall behind each
    other and a straight descent bends by a centimetre) and
    ``travel_acceleration`` at the clearance height;
    ``clearance_m`` is how far above the tallest piece the hand (or the piece
    it holds) travels; the fingers close at ``grip_force_n`` (light: 10 N
    holds the heaviest piece twenty times over, and a harder squeeze turns a
    piece whose sides are not quite opposed, a knight gripped obliquely, about
    the closing axis: at 20 N one tilted by 15 degrees in the jaws and was set
    down 8 mm off, at 10 N by under 3); a piece is let
    go with its foot ``release_height_m`` above the surface, and the hand
    backs off the first centimetre at ``release_speed``.

    Room for the hand: the jaws open ``open_margin_m`` each side of a piece to
    be grasped (``release_margin_m`` of a piece being let go), never wider
    than ``max_grasp_width_m``; a closing axis is taken when the hand's model
    stays ``hand_margin_m`` clear of the neighbours' (which are themselves
    conservative: the convex hulls of what depth shows); when no grasp or
    place clears them so at any height, the last resort accepts
    ``tight_margin_m`` (negative: the hulls overlap the hand that much; they
    are 2-4 mm wider than the pieces' real feet, the sensor's noise and the
    hidden far side made round). A piece is held when
    the jaws stop at least ``min_held_width_m`` apart. Waypoints are
    ``step_m`` apart near the pieces, ``travel_step_m`` at the clearance
    height; at a corner the hand slows to ``corner_speed``; a stop counts as
    arrived within ``arrive_tolerance_m``; the jaws have ``settle_s`` (robot
    clock) to do what they are told, and nothing waits longer than
    ``wall_timeout_s`` of wall time. ``use_servo_yaw`` takes the visual
    servo's yaw instead of the chosen closing axis (off: the servo's yaw
    knows nothing of the neighbours). ``park_pose`` is where :meth:`~Manipulator.park` goes.
    """

    speed: float = 1.5
    acceleration: float = 2.0
    joint_leg_acceleration: float = 3.0
    travel_speed: float = 0.7
    approach_speed: float = 0.45
    cartesian_acceleration: float = 1.5
    travel_acceleration: float = 3.0
    clearance_m: float = 0.03
    release_height_m: float = 0.002
    max_grasp_width_m: float = 0.075
    open_margin_m: float = 0.0035
    release_margin_m: float = 0.002
    hand_margin_m: float = 0.0005
    grip_force_n: float = 10.0
    min_held_width_m: float = 0.005
    step_m: float = 0.01
    travel_step_m: float = 0.02
    corner_speed: float = 0.12
    release_speed: float = 0.1
    arrive_tolerance_m: float = 0.001
    settle_s: float = 1.5
    use_servo_yaw: bool = False
    park_pose: tuple[float, ...] = tuple(float(x) for x in PARK)
    wall_timeout_s: float = 60.0
    tight_margin_m: float = -0.002

    def __post_init__(self) -> None:
        if not 0.05 <= self.speed <= 2.6:
            raise ValueError(f"speed must be 0.05..2.6 rad/s, got {self.speed!r}")
        for name in ("acceleration", "travel_speed", "approach_speed", "cartesian_acceleration", "step_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if not 0.02 <= self.max_grasp_width_m <= 0.08:
            raise ValueError("max_grasp_width_m must be 0.02..0.08 m (the Panda opens 80 mm)")
        if self.clearance_m < 0 or self.release_height_m < 0:
            raise ValueError("clearance_m and release_height_m must be >= 0")


@dataclasses.dataclass
class ManipulationOutcome:
    """How a pick, place or transfer ended.

    ``cause``: ``""`` (success), ``"grasp"`` (nothing between the fingers),
    ``"dropped"`` (lost on the way), ``"unreachable"`` (no grasp or place the
    arm can reach without touching a neighbour), ``"timeout"`` (no joint
    states) or ``"arm"`` (the arm did not arrive where it was sent).
    ``sim_seconds`` is measured on the joint states' clock; ``width_m`` is the
    gripper's opening on the piece.
    """

    ok: bool
    cause: str = ""
    detail: str = ""
    sim_seconds: float = 0.0
    width_m: float = math.nan

    def __post_init__(self) -> None:
        if self.cause not in CAUSES:
            raise ValueError(f"cause must be one of {CAUSES}, not {self.cause!r}")


# -- off-board slots ---------------------------------------------------------------------

# Graveyard slots in squares (board frame), in the order they fill: the ones the arm reaches and the shoulder
# camera sees for every board pose within 8 cm and 25 degrees of the default come first (the first 11 for
# 55 mm squares, the first 22 for 45 mm ones), nearer the robot before farther.
_GRAVEYARD = ((6.4, -5.1), (7.5, -5.1), (5.3, -4.0), (6.4, -4.0), (7.5, -4.0), (5.3, -2.9), (6.4, -2.9), (5.3, -1.8),
              (6.4, -1.8), (5.3, -0.7), (5.3, 0.4), (5.3, -5.1), (7.5, -2.9), (7.5, -1.8), (6.4, -0.7), (5.3, -6.2),
              (6.4, -6.2), (8.6, -2.9), (7.5, -0.7), (6.4, 0.4), (5.3, 1.5), (8.6, -5.1), (8.6, -4.0), (8.6, -1.8),
              (8.6, -0.7), (7.5, 0.4), (6.4, 1.5), (5.3, 2.6), (7.5, -6.2), (8.6, -6.2))
GRAVEYARD_SLOTS = len(_GRAVEYARD)
_SPARE_ORDER = (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT)
# Spare slots in squares (board frame), by colour, in _SPARE_ORDER: all reachable and seen for every board pose
# within 8 cm and 25 degrees of the default one, for squares up to 55 mm.
_SPARES = {chess.WHITE: ((-5.3, -4.0), (-5.3, -2.9), (-5.3, -1.8), (-5.3, -0.7)),
           chess.BLACK: ((-6.4, -5.1), (-6.4, -4.0), (-6.4, -2.9), (-6.4, -1.8))}


def graveyard_in_board(index: int, square_m: float) -> tuple[float, float]:
    """Board-frame ``(x, y)`` of graveyard slot ``index`` (0..29) for squares of ``square_m``."""
    if not 0 <= int(index) < GRAVEYARD_SLOTS:
        raise ValueError(f"graveyard slots are 0..{GRAVEYARD_SLOTS - 1}, not {index!r}")
    x, y = _GRAVEYARD[int(index)]
    return x * square_m, y * square_m


def spare_in_board(colour: chess.Color, piece_type: int, square_m: float) -> tuple[float, float]:
    """Board-frame ``(x, y)`` of the spare ``piece_type`` (queen, rook, bishop or knight) of ``colour``."""
    if piece_type not in _SPARE_ORDER:
        raise ValueError(f"spares are queens, rooks, bishops and knights, not {chess.piece_name(piece_type) if piece_type in chess.PIECE_TYPES else piece_type!r}")
    x, y = _SPARES[bool(colour)][_SPARE_ORDER.index(piece_type)]
    return x * square_m, y * square_m


class OffBoardSlots:
    """Where captured pieces and spare pieces stand beside the board, in the base frame (pure geometry).

    ``surface_m`` is the table's height relative to the playing surface
    (negative: the board's top is above the table); :meth:`from_frame`
    measures it from depth. See the module docstring for the layout.
    """

    def __init__(self, estimate: BoardEstimate, *, surface_m: float = -0.014) -> None:
        if not estimate.found:
            raise ValueError(f"off-board slots need a located board, not {estimate.status} ({estimate.reason})")
        self.estimate = estimate
        self.surface_m = float(surface_m)

    @classmethod
    def from_frame(cls, frame: RGBDFrame, estimate: BoardEstimate) -> OffBoardSlots:
        """Slots with the table height measured beside the board in a shoulder depth frame (the default if unseen)."""
        s = estimate.square_m
        local = estimate.to_board(frame.point_cloud(stride=2))
        beside = (np.abs(local[:, 0]) > 5.0 * s) & (np.abs(local[:, 0]) < 8.0 * s) & (np.abs(local[:, 1]) < 3.0 * s)
        low = beside & (local[:, 2] < 0.0) & (local[:, 2] > -0.05)
        if low.sum() < 200:
            return cls(estimate)
        return cls(estimate, surface_m=float(np.median(local[low, 2])))

    def _base(self, x: float, y: float) -> np.ndarray:
        return self.estimate.to_base(np.array([[x, y, self.surface_m]]))[0]

    def graveyard(self, i: int) -> np.ndarray:
        """Base-frame xyz (on the table) of graveyard slot ``i`` (0..29)."""
        return self._base(*graveyard_in_board(i, self.estimate.square_m))

    def spare(self, colour: chess.Color, piece_type: int) -> np.ndarray:
        """Base-frame xyz (on the table) of the spare ``piece_type`` of ``colour``."""
        return self._base(*spare_in_board(colour, piece_type, self.estimate.square_m))

    def all_slots(self) -> list[np.ndarray]:
        """Every graveyard slot, then every spare slot (White's, then Black's), base frame."""
        spares = [self.spare(c, t) for c in (chess.WHITE, chess.BLACK) for t in _SPARE_ORDER]
        return [self.graveyard(i) for i in range(GRAVEYARD_SLOTS)] + spares


# -- what stands around a piece ------------------------------------------------------------


@dataclasses.dataclass
class Obstacle:
    """Something standing near the hand, as the convex hull of a body of revolution (board frame, metres).

    ``xy`` is its axis, ``base_z`` / ``top_z`` the heights of its foot and
    top; ``radii[k]`` is its hull's radius at height ``levels[k]`` (ascending).
    """

    xy: np.ndarray
    base_z: float
    top_z: float
    levels: np.ndarray
    radii: np.ndarray
    elongation: float = 1.0  # how much longer than wide it looks from above
    minor_angle: float = 0.0  # the direction (board frame) it is narrowest in
    points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))  # some of its points: x, y, z

    def reach_along(self, origin: np.ndarray, angle: float, above: float) -> float:
        """How far its points higher than ``above`` reach from ``origin`` along the line at ``angle`` (either way)."""
        if len(self.points) == 0:
            return 0.0
        p = self.points[self.points[:, 2] >= above]
        if len(p) == 0:
            return 0.0
        along = (p[:, :2] - origin[:2]) @ np.array([math.cos(angle), math.sin(angle)])
        return float(np.percentile(np.abs(along), 99.5)) + 0.001  # the far edge, less the sensor's noise

    def radius_above(self, z: float) -> float:
        """The widest the obstacle is at height ``z`` or above (what a box reaching down to ``z`` meets)."""
        if z >= self.top_z:
            return 0.0
        above = self.radii[self.levels >= z]
        return float(above.max()) if len(above) else float(self.radii[-1])

    def radii_above(self, z: np.ndarray) -> np.ndarray:
        """:meth:`radius_above` for several heights at once (each below the top)."""
        widest = np.maximum.accumulate(self.radii[::-1])[::-1]  # the widest at or above each level
        k = np.searchsorted(self.levels, np.asarray(z, dtype=float), side="left")
        return np.where(k < len(self.levels), widest[np.minimum(k, len(self.levels) - 1)], self.radii[-1])

    def moved(self, xy: np.ndarray, base_z: float) -> Obstacle:
        """The same body standing at ``xy`` on a surface at ``base_z``."""
        lift = base_z - self.base_z
        shift = np.concatenate([np.asarray(xy, dtype=float)[:2] - self.xy, [lift]])
        return Obstacle(np.asarray(xy, dtype=float)[:2].copy(), base_z, self.top_z + lift, self.levels + lift, self.radii.copy(),
                        self.elongation, self.minor_angle, self.points + shift if len(self.points) else self.points)


def _axis_of(xy: np.ndarray, height: np.ndarray, top: float, max_radius: float) -> np.ndarray:
    """The axis of a body of revolution seen from one side: the centre its horizontal slices are circles about.

    The camera sees the near side only, so a centroid leans towards it.
    Points of one slice lie on an arc about the axis: the axis is the point
    from which the distances within every slice vary least (Gauss-Newton on
    the within-slice variance), started from the centroid of the top.
    """
    upper = xy[height > 0.7 * top]
    centre = upper.mean(axis=0) if len(upper) >= 3 else xy.mean(axis=0)
    bands = np.floor(height / 0.004).astype(int)
    use = height > 0.1 * top
    pts, lab = xy[use], bands[use]
    if len(pts) < 20:
        return centre
    _, lab = np.unique(lab, return_inverse=True)
    counts = np.bincount(lab).astype(float)
    start = centre.copy()
    for _ in range(8):
        diff = pts - centre
        d = np.maximum(np.linalg.norm(diff, axis=1), 1e-6)
        r = d - (np.bincount(lab, d) / counts)[lab]
        J = -diff / d[:, None]
        J = J - (np.stack([np.bincount(lab, J[:, 0]), np.bincount(lab, J[:, 1])], axis=1) / counts[:, None])[lab]
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        centre = centre + np.clip(step, -0.005, 0.005)
        if np.linalg.norm(step) < 1e-5:
            break
    return centre if np.linalg.norm(centre - start) < max_radius else start


def _wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _upper_concave(z: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The least concave function of z above the points (z, r), evaluated at ``z`` (sorted ascending)."""
    hull: list[int] = []
    for i in range(len(z)):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (r[b] - r[a]) * (z[i] - z[a]) <= (r[i] - r[a]) * (z[b] - z[a]):
                hull.pop()
            else:
                break
        hull.append(i)
    return np.interp(z, z[hull], r[hull])


class ObstacleMap:
    """The pieces (and anything else) standing on the board and beside it, from one depth frame.

    Points above the surface (``min_height_m`` over the board, the same over
    the table beside it, whose height ``table_z`` is measured) are grouped
    into connected blobs on a ``cell_m`` grid in the board frame; each blob
    is one :class:`Obstacle`: its axis is the centre of its top, its height
    the top of its points, and its radius profile the upper concave envelope
    of its points' distances from the axis, which is the convex hull of the
    body of revolution through what was seen (the far side, hidden from the
    camera, is taken to mirror the near side). Below the lowest points seen,
    the profile keeps the widest radius of its lower third, widened by
    ``foot_widening`` (a piece's foot, hidden in the sensor noise near the
    surface, is its widest part). Points more than ``max_height_m`` above the
    board are dropped (take the frame with the arm parked). :meth:`clear`
    and :meth:`add` keep the map right as the robot moves pieces itself.
    """

    def __init__(self, estimate: BoardEstimate, *, cell_m: float = 0.0025, margin_squares: float = 4.6,
                 max_height_m: float = 0.2, min_height_m: float = 0.007, body_m: float = 0.012,
                 foot_widening: float = 1.06, min_cells: int = 12) -> None:
        self.estimate = estimate
        self.cell_m = float(cell_m)
        self.half = (4.0 + margin_squares) * estimate.square_m
        self.n = math.ceil(2 * self.half / self.cell_m)
        self.max_height_m = max_height_m
        self.min_height_m = min_height_m
        self.body_m = body_m
        self.foot_widening = foot_widening
        self.min_cells = min_cells
        self.table_z = -0.014
        self.obstacles: list[Obstacle] = []
        self.stamp = -math.inf

    def update(self, frame: RGBDFrame) -> ObstacleMap:
        """Rebuild from one depth frame."""
        s = self.estimate.square_m
        local = self.estimate.to_board(frame.point_cloud())
        inside = (np.abs(local[:, 0]) < self.half) & (np.abs(local[:, 1]) < self.half) & (local[:, 2] < self.max_height_m)
        local = local[inside]
        off = (np.abs(local[:, 0]) > 4.7 * s) | (np.abs(local[:, 1]) > 4.7 * s)
        table = off & (local[:, 2] < 0.02) & (local[:, 2] > -0.05)  # mostly bare table: its median is the table
        if table.sum() > 500:
            self.table_z = float(np.median(local[table, 2]))
        floor = np.where(off, self.table_z, 0.0)
        points = local[local[:, 2] > floor + self.min_height_m]
        bases = np.where((np.abs(points[:, 0]) > 4.7 * s) | (np.abs(points[:, 1]) > 4.7 * s), self.table_z, 0.0)
        # Blobs are found on the pieces' bodies (``body_m`` up): neighbours' feet may nearly touch, their bodies do
        # not. The low points then join the body they stand under.
        height_all = points[:, 2] - bases
        high = height_all > self.body_m
        ix = np.clip(((points[:, 0] + self.half) / self.cell_m).astype(int), 0, self.n - 1)
        iy = np.clip(((points[:, 1] + self.half) / self.cell_m).astype(int), 0, self.n - 1)
        grid = np.zeros((self.n, self.n), np.uint8)
        grid[ix[high], iy[high]] = 1
        grid = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(grid, connectivity=8)
        point_label = np.where(high, labels[ix, iy], 0)
        keep = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= self.min_cells]
        if keep:
            # a foot is at most about a third wider than the body just above it
            centres = np.array([points[point_label == k, :2].mean(axis=0) for k in keep])
            reach = np.array([np.percentile(np.linalg.norm(points[point_label == k, :2] - c, axis=1), 98)
                              for k, c in zip(keep, centres)]) * 1.35 + 0.002
            low = np.flatnonzero(~high)
            if len(low):
                d = np.linalg.norm(points[low, None, :2] - centres[None], axis=-1) / reach[None]
                nearest = np.argmin(d, axis=1)
                close = d[np.arange(len(low)), nearest] <= 1.0
                point_label[low[close]] = np.asarray(keep)[nearest[close]]
        self.obstacles = []
        for label in keep:
            mine = point_label == label
            if mine.sum() < 10:
                continue
            p, base = points[mine], float(np.median(bases[mine]))
            height = p[:, 2] - base
            top = float(np.percentile(height, 98.0))
            axis = _axis_of(p[:, :2], height, top, 0.5 * s)
            obstacle = self._profile(axis, base, top, height, np.linalg.norm(p[:, :2] - axis, axis=1))
            body = p[height > 0.3 * top, :2]
            if len(body) >= 10:  # the shape from above: a knight's head is longer than wide
                values, vectors = np.linalg.eigh(np.cov((body - body.mean(axis=0)).T))
                obstacle.elongation = float(math.sqrt(max(values[1], 1e-12) / max(values[0], 1e-12)))
                obstacle.minor_angle = float(math.atan2(vectors[1, 0], vectors[0, 0]))
            pick = np.linspace(0, len(p) - 1, min(len(p), 400)).astype(int)
            obstacle.points = np.column_stack([p[pick, :2], height[pick] + base])
            self.obstacles.append(obstacle)
        self.stamp = frame.stamp
        return self

    def _profile(self, axis: np.ndarray, base: float, top: float, height: np.ndarray, radius: np.ndarray) -> Obstacle:
        step = 0.003
        bins = np.clip((height / step).astype(int), 0, int(top / step) + 1)
        levels, radii = [], []
        for b in np.unique(bins):
            r = radius[bins == b]
            levels.append((b + 0.5) * step)
            radii.append(float(np.percentile(r, 90)) if len(r) >= 4 else float(r.max()))
        levels_a, radii_a = np.array(levels), np.array(radii)
        low = levels_a <= max(levels_a[0], top / 3)
        foot = float(radii_a[low].max()) * self.foot_widening
        levels_a = np.concatenate([[0.0], levels_a])
        envelope = _upper_concave(levels_a, np.concatenate([[foot], radii_a]))
        return Obstacle(axis, base, base + top, base + levels_a, envelope)

    def tallest(self) -> float:
        """The highest top in the map, board frame (0 when empty)."""
        return max((o.top_z for o in self.obstacles), default=0.0)

    def take(self, xy_board: typing.Sequence[float], radius: float) -> Obstacle | None:
        """Remove and return the obstacle whose axis is nearest a board-frame point, if within ``radius``."""
        xy = np.asarray(xy_board, dtype=float)[:2]
        if not self.obstacles:
            return None
        d = [float(np.linalg.norm(o.xy - xy)) for o in self.obstacles]
        k = int(np.argmin(d))
        return self.obstacles.pop(k) if d[k] <= radius else None

    def add(self, obstacle: Obstacle) -> None:
        self.obstacles.append(obstacle)

    def near(self, xy_board: np.ndarray, radius: float, exclude_radius: float = 0.0) -> list[Obstacle]:
        """The obstacles whose axes lie within ``radius`` of a board-frame point (and not within ``exclude_radius``)."""
        out = []
        for o in self.obstacles:
            d = float(np.linalg.norm(o.xy - np.asarray(xy_board, dtype=float)[:2]))
            if exclude_radius < d <= radius:
                out.append(o)
        return out


def hand_clearance(obstacles: typing.Sequence[Obstacle], centre: np.ndarray, boxes: np.ndarray, angle: float,
                   grasp_z: float, z_margin: float = 0.002) -> float:
    """The least horizontal gap (m) between the hand's boxes and the obstacles that reach up to them.

    ``centre`` is the grasp point's board-frame xy, ``angle`` the closing
    axis's direction in the board frame, ``grasp_z`` the grasp point's
    board-frame height; an obstacle lower than a box's bottom (less
    ``z_margin``) passes under it. Infinite when nothing is in the way.
    """
    c, s = math.cos(angle), math.sin(angle)
    best = math.inf
    boxes = np.asarray(boxes, dtype=float)
    heights = grasp_z + boxes[:, 4] - z_margin  # what reaches up to a box is what stands above its bottom, less the margin
    for o in obstacles:
        reaching = o.top_z > heights
        if not reaching.any():
            continue
        dx, dy = o.xy - centre[:2]
        u, v = dx * c + dy * s, -dx * s + dy * c
        du = np.maximum(np.maximum(boxes[:, 0] - u, u - boxes[:, 1]), 0.0)
        dv = np.maximum(np.maximum(boxes[:, 2] - v, v - boxes[:, 3]), 0.0)
        gaps = np.hypot(du, dv)[reaching] - o.radii_above(heights[reaching])
        best = min(best, float(gaps.min()))
    return best


# -- the manipulator -------------------------------------------------------------------------


@dataclasses.dataclass
class _Grasp:
    """A chosen grasp or release: where, how turned, how wide open, and the joints there and above."""

    foot: np.ndarray  # base frame
    surface: float  # board frame height of the surface the piece stands on
    angle: float  # closing axis, board frame
    yaw: float  # tool yaw, base frame (top_down(yaw))
    opening: float
    grasp_z_offset: float  # grasp point above the foot
    clearance: float  # horizontal gap to the nearest obstacle (m)


class _Leg(typing.NamedTuple):
    """A piece of path: joint waypoints, their tool points, the speed cap into each, and how it was made."""

    qs: list[np.ndarray]
    ps: list[np.ndarray]
    speeds: list[float]
    joint_space: bool = False
    fast: bool = False  # high above the pieces: accelerate as hard as joint-space moves do


class _Failure(Exception):
    def __init__(self, cause: str, detail: str) -> None:
        super().__init__(detail)
        self.cause, self.detail = cause, detail


class Manipulator:
    """Picks and places pieces with the learner's :class:`Arm`; see the module docstring for the conventions.

    ``servo(arm, xy, piece_type) -> (xy, yaw) | None`` is called with the
    hand above a piece before it goes down (visual servoing): the returned xy
    replaces the grasp point (and the yaw too if ``settings.use_servo_yaw``).
    A servo with a ``view_pose(xy, yaw) -> xyz | None`` method is also called
    with ``yaw=`` (the tool yaw it looks with), after the hand was taken to
    that pose (see the module docstring).
    """

    def __init__(self, arm: Arm, heights: HeightTable, settings: ManipulationSettings | None = None,
                 servo: typing.Callable[..., typing.Any] | None = None, hand: HandModel = PANDA_HAND) -> None:
        self.arm = arm
        self.heights = heights
        self.settings = settings or ManipulationSettings()
        self.servo = servo
        self.hand = hand
        self.estimate: BoardEstimate | None = None
        self.obstacles: ObstacleMap | None = None
        self.widths_: dict[tuple[int, int], list[float]] = {}  # closing widths met, per piece type and axis class
        self.held_: tuple[int, float, float] | None = None  # piece type, grasp height above its foot, width
        self.last_grasp_: _Grasp | None = None
        self.taken_: Obstacle | None = None  # what the held piece looked like where it stood
        self._mine = False  # the last arm command was one of our trajectories
        self.trace_: list[tuple[float, str]] = []  # (robot clock, what happened): the latest motions, for logs
        self._gaps: dict[tuple[float, ...], float] = {}  # hand clearances worked out for the current pick and place

    def _note(self, what: str, stamp: float | None = None) -> None:
        self.trace_.append((self._state().stamp if stamp is None else stamp, what))
        del self.trace_[:-200]

    # -- the scene ---------------------------------------------------------------------

    def set_board(self, estimate: BoardEstimate) -> None:
        """The board's pose (heights and the default closing axes are taken from it)."""
        if not estimate.found:
            raise ValueError(f"set_board needs a located board, not {estimate.status} ({estimate.reason})")
        self.estimate = estimate
        self.obstacles = None

    def observe(self, frame: RGBDFrame | None = None) -> bool:
        """Refresh what stands around the pieces from a shoulder depth frame (default: the latest one).

        A frame older than the map, or one in which something taller than any
        piece (the arm, a hand) stands over the board or beside it, is not
        used. Returns whether the map was refreshed. :meth:`transfer` calls
        this itself.
        """
        if self.estimate is None:
            return False
        if frame is None:
            try:
                frame = self.arm.frame("shoulder", timeout=0.05)
            except Exception:  # noqa: BLE001 - no frame yet: keep what we have
                return False
        if frame.depth is None or (self.obstacles is not None and frame.stamp <= self.obstacles.stamp):
            return False
        limit = self.heights.tallest() + 0.06
        fresh = ObstacleMap(self.estimate, max_height_m=limit).update(frame)
        # something taller than any piece over the board (the arm, a hand): the view does not show the pieces
        local = self.estimate.to_board(frame.point_cloud(stride=4))
        over = (np.abs(local[:, 0]) < 4.5 * self.estimate.square_m) & (np.abs(local[:, 1]) < 4.5 * self.estimate.square_m)
        if np.count_nonzero(over & (local[:, 2] > limit) & (local[:, 2] < 1.0)) > 20:
            return False
        self.obstacles = fresh
        self._gaps.clear()
        return True

    # -- geometry --------------------------------------------------------------------

    def _board(self) -> BoardEstimate:
        if self.estimate is None:
            raise _Failure("unreachable", "no board pose (call set_board first)")
        return self.estimate

    def _foot(self, point: typing.Sequence[float], surface: float | None = None) -> tuple[np.ndarray, float]:
        """The base-frame foot point and its surface height (board frame) for an xy or xyz given."""
        e = self._board()
        p = np.asarray(point, dtype=float).ravel()
        if p.shape not in ((2,), (3,)):
            raise ValueError(f"a position is (x, y) or (x, y, z) in metres, got shape {p.shape}")
        T = e.T_base_board
        R, t = T[:3, :3], T[:3, 3]
        if surface is None:
            surface = float(e.to_board(p[None])[0, 2]) if p.shape == (3,) else 0.0
        # board-frame (x, y) whose point at height `surface` has the base xy given
        A = R[:2, :2]
        b = p[:2] - t[:2] - R[:2, 2] * surface
        xy = np.linalg.solve(A, b)
        return e.to_base(np.array([[xy[0], xy[1], surface]]))[0], float(surface)

    def _board_yaw(self) -> float:
        R = self._board().T_base_board
        return math.atan2(R[1, 0], R[0, 0])

    def _lift_point(self, foot: np.ndarray, height: float) -> np.ndarray:
        return foot + self._board().normal * height

    def _travel_height(self, holding_offset: float | None) -> float:
        """Board-frame height of the grasp point when travelling (empty: ``None``; else the held piece's grasp offset)."""
        tallest = self.heights.tallest()
        if self.obstacles is not None:
            tallest = max(tallest, self.obstacles.tallest())
        low = holding_offset if holding_offset is not None else self.hand.fingertip_below_m
        return tallest + self.settings.clearance_m + low

    @staticmethod
    def _axis_class(angle: float) -> int | None:
        """0 across the files, 1 along them, None for an angle in between (widths are learned per class)."""
        degrees = math.degrees(angle) % 180.0
        if min(degrees, 180.0 - degrees) < 10.0:
            return 0
        return 1 if abs(degrees - 90.0) < 10.0 else None

    def _width_of(self, piece_type: int, angle: float | None = None) -> float:
        """The piece's width where the jaws close on it: as met before across the same axis, else the default."""
        seen = self.widths_.get((piece_type, self._axis_class(angle))) if angle is not None else None
        if seen:  # the jaws read about 2 mm more than the piece's width where they first touch it
            return float(np.median(seen)) - 0.002
        return _WIDTH_SQUARES.get(piece_type, 0.7) * self._board().square_m

    def _elongated_width(self, piece_type: int, narrow: float, angle: float) -> float:
        """How wide an elongated piece (a knight) is where the jaws close at ``angle``, its narrow side at ``narrow``.

        Across the narrow side and along the length as met before (or the
        defaults); in between, a rectangle's width turned by the difference.
        """
        s = self._board().square_m
        learned_n = self.widths_.get((piece_type, self._axis_class(narrow)))
        learned_l = self.widths_.get((piece_type, self._axis_class(narrow + math.pi / 2)))
        w_n = float(np.median(learned_n)) - 0.002 if learned_n else _KNIGHT_NARROW_SQUARES * s
        w_l = float(np.median(learned_l)) - 0.002 if learned_l else _KNIGHT_LONG_SQUARES * s
        turn = abs(_wrap(2 * (angle - narrow))) / 2  # 0..pi/2
        if turn > math.radians(60):
            return w_l
        return w_n * math.cos(turn) + w_l * math.sin(turn)

    def _yaw_for(self, angle: float) -> float:
        return self._board_yaw() + angle + math.pi / 2

    def _choose(self, foot: np.ndarray, surface: float, offset: float, width: float, piece_type: int,
                exclude_self: bool, yaw: float | None, q_seed: np.ndarray,
                travel_z: float, prefer: float | None = None, min_opening: float = 0.0,
                margin_m: float | None = None) -> tuple[_Grasp, np.ndarray, np.ndarray]:
        """The closing axis (and opening) that clears the neighbours and that the arm reaches; its joints there and above.

        ``exclude_self``: a grasp (the piece at ``foot`` is not an obstacle,
        the fingers open ``open_margin_m`` each side of it); otherwise a
        release (they open ``release_margin_m`` each side of the held piece).
        The closing axes are tried in a fixed order, the first that clears
        the neighbours by ``hand_margin_m`` and is reachable wins: ``prefer``
        (a release keeps the angle the piece was grasped at, so it keeps
        facing the way it did), then across the files (a chess piece faces
        along the files and is mirror-symmetric across them, so the jaws
        centre it on its foot), then along them, then the diagonals and the
        15-degree steps between, each group best gap first. An elongated
        piece (a knight) is tried first across its narrow side, with half the
        usual margin to its neighbours. When grasping, the jaws open wide
        enough for what depth shows of the piece above the fingertips too
        (a Lewis bishop's crozier, a king's cross), and at least ``min_opening``
        (a second try after a finger landed on the piece). ``margin_m``
        replaces ``hand_margin_m`` (the last resort: ``tight_margin_m``).
        """
        e = self._board()
        s = e.square_m
        local = e.to_board(foot[None])[0]
        grasp_z = surface + offset
        near: list[Obstacle] = []
        narrow: float | None = None
        self_piece: Obstacle | None = None
        if self.obstacles is not None:
            near = self.obstacles.near(local[:2], 0.2, _SELF_RADIUS_SQUARES * s if exclude_self else 0.0)
            itself = self.obstacles.near(local[:2], _SELF_RADIUS_SQUARES * s) if exclude_self else []
            if itself:
                mine = min(itself, key=lambda o: float(np.linalg.norm(o.xy - local[:2])))
                if mine.elongation > 1.25:
                    narrow = math.degrees(mine.minor_angle) % 180.0
                # the widest it is above the fingertips, around the grasp point (its axis may be off it)
                self_piece = mine
        if yaw is not None:
            angles = [((yaw - self._board_yaw() - math.pi / 2 + math.pi / 2) % math.pi) - math.pi / 2]
            groups: tuple[tuple[float, ...], ...] = (tuple(math.degrees(a) for a in angles),)
        elif self.obstacles is None:
            # Nothing known about the neighbours: on the back ranks close along the files (the board's edge is
            # behind), elsewhere across them (a neighbouring pawn is lower than the palm).
            rank = math.floor(local[1] / s + 4.0)
            first = (90.0, 0.0) if rank in (0, 7) or abs(local[0]) > 4 * s else (0.0, 90.0)
            groups = (first,) + _AXIS_GROUPS[1:]
        else:
            groups = ((0.0,), (90.0,)) + _AXIS_GROUPS[1:]
        if prefer is not None and yaw is None:
            groups = ((math.degrees(prefer) % 180.0,),) + groups
        base_margin = self.settings.hand_margin_m if margin_m is None else margin_m
        margins = [base_margin] * len(groups)
        knight_like = exclude_self and yaw is None and piece_type == chess.KNIGHT
        if knight_like:  # close across its narrow side, or near it, or along its length: see _KNIGHT_OFFSETS
            n0 = narrow if narrow is not None else 0.0  # a knight stands facing along the files
            groups = tuple(tuple((n0 + d) % 180.0 for d in offsets) for offsets in _KNIGHT_OFFSETS)
            margins = [min(base_margin, base_margin / 2)] * len(groups)
        elif narrow is not None and yaw is None:  # elongated from above: close across its narrow side if the hand fits
            groups = ((narrow,),) + groups
            margins = [min(base_margin, base_margin / 2)] + margins
        side = self.settings.open_margin_m if exclude_self else self.settings.release_margin_m
        tried = []
        for group, margin in zip(groups, margins):
            scored = []
            for degrees in group:
                angle = math.radians(degrees)
                if knight_like:
                    wide = self._elongated_width(piece_type, math.radians(n0), angle) + 2 * side
                    if self_piece is not None:
                        reach = self_piece.reach_along(local[:2], angle, grasp_z - self.hand.fingertip_below_m)
                        wide = max(wide, 2 * reach + side)
                elif exclude_self:
                    widen = 1.0 + _DIAGONAL_WIDENING * abs(math.sin(2 * angle))
                    wide = self._width_of(piece_type, angle) * widen + 2 * side
                    if self_piece is not None:  # what depth shows of it above the fingertips, from the grasp point
                        reach = self_piece.reach_along(local[:2], angle, grasp_z - self.hand.fingertip_below_m)
                        wide = max(wide, 2 * reach + side)
                else:
                    wide = width + 2 * side
                opening = min(self.settings.max_grasp_width_m, max(wide, min_opening))
                key = (round(float(local[0]), 5), round(float(local[1]), 5), round(angle, 5), round(opening, 5),
                       round(grasp_z, 5), len(near))
                if key not in self._gaps:  # the same gap comes up again with another margin or height check
                    self._gaps[key] = hand_clearance(near, local[:2], self.hand.boxes(opening), angle, grasp_z)
                gap = self._gaps[key]
                scored.append((gap, angle, opening))
            scored.sort(key=lambda item: -item[0])
            for gap, angle, opening in scored:
                tried.append(gap)
                if gap < margin and yaw is None:
                    continue
                joints = self._reach(foot, offset, travel_z - surface, self._yaw_for(angle), q_seed)
                if joints is None:
                    continue
                (q_grasp, q_above, tool_yaw) = joints
                self._note(f"{'grasp' if exclude_self else 'release'} {chess.piece_name(piece_type)}: closing at {math.degrees(angle):.0f} deg "
                           f"to the files, open {opening * 1000:.0f} mm, gap {gap * 1000:.1f} mm, {len(near)} neighbours")
                return _Grasp(foot, surface, angle, tool_yaw, opening, offset, gap), q_grasp, q_above
        best = max(tried) if tried else math.nan
        raise _Failure("unreachable", f"no grasp of the {chess.piece_name(piece_type)} at {np.round(foot, 3).tolist()} "
                                      f"clears its neighbours and is reachable (best gap {best * 1000:.1f} mm)")

    def _reach(self, foot: np.ndarray, offset: float, above_offset: float, yaw: float,
               q_seed: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Joints at the grasp point and above it for ``yaw`` or its half-turn twin (the one nearer the seed)."""
        best = None
        grasp = self._lift_point(foot, offset)
        above = self._lift_point(foot, above_offset)
        for candidate in (yaw, yaw + math.pi):
            candidate = (candidate + math.pi) % (2 * math.pi) - math.pi
            try:
                q_above = self.arm.solve(above, top_down(candidate), q_seed)
                q_grasp = self.arm.solve(grasp, top_down(candidate), q_above)
            except IKError:
                continue
            cost = float(np.max(np.abs(q_above - q_seed)))
            if best is None or cost < best[0]:
                best = (cost, q_grasp, q_above, candidate)
        return None if best is None else best[1:]

    def _surface_of(self, foot: np.ndarray) -> float:
        return float(self._board().to_board(foot[None])[0, 2])

    # -- motion ---------------------------------------------------------------------------

    def _state(self, after: float | None = None) -> JointState:
        try:
            return self.arm.state(timeout=10.0, newer_than=after)
        except Exception as exc:  # noqa: BLE001 - ArmTimeout and friends
            raise _Failure("timeout", str(exc)) from None

    def _prime(self) -> None:
        """Make the driver's speed scale 1 (a streamed move leaves it lower), so timed trajectories run as planned."""
        state = self._state()
        if self._mine and state.mode == "idle":
            return
        self.arm.bus.put("cmd/joint_targets", encode(JointTargets(time.time(), state.position.copy(), 1.0)))
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            asked = time.monotonic()
            state = self._state(after=asked)
            if state.mode == "streaming":
                return
        raise _Failure("timeout", "the arm did not take a joint target within 2 s")

    def _line(self, start: np.ndarray, end: np.ndarray, yaw0: float, yaw1: float, q_seed: np.ndarray,
              speed: float) -> tuple[list[np.ndarray], list[np.ndarray], list[float]]:
        """IK waypoints along a straight line (yaw turned evenly on the way); their tool points and segment speeds.

        Each waypoint is solved from the one before, so the arm keeps its
        configuration; where the solver jumps to another one it is tried again
        in halves, and a path the arm cannot follow continuously is refused.
        """
        d = float(np.linalg.norm(end - start))
        turn = _wrap(yaw1 - yaw0)
        step = self.settings.step_m if speed <= self.settings.approach_speed else self.settings.travel_step_m
        n = max(1, math.ceil(d / step), math.ceil(abs(turn) / 0.15))

        def solve(f: float, seed: np.ndarray) -> np.ndarray:
            try:
                return self.arm.solve(start + (end - start) * f, top_down(yaw0 + turn * f), seed)
            except IKError as exc:
                raise _Failure("unreachable", f"the path to {np.round(end, 3).tolist()} leaves the arm's reach ({exc})") from None

        twist = np.concatenate([end - start, [0.0, 0.0, turn]])  # the whole line's motion (top-down turns are about z)

        def walk(f0: float, q0: np.ndarray, f1: float, depth: int) -> list[tuple[float, np.ndarray]]:
            q1 = solve(f1, q0)
            # continuous: the joints moved about as the Jacobian says this bit of the line needs (no turning over)
            expected = np.linalg.pinv(jacobian(self.arm.model, q0)) @ (twist * (f1 - f0))
            if np.max(np.abs(q1 - q0 - expected)) <= 0.02 + 0.3 * np.max(np.abs(expected)):
                return [(f1, q1)]
            if depth >= 6:
                raise _Failure("unreachable", f"the arm would have to turn over on the way to {np.round(end, 3).tolist()}")
            mid = (f0 + f1) / 2
            first = walk(f0, q0, mid, depth + 1)
            return first + walk(mid, first[-1][1], f1, depth + 1)

        out: list[tuple[float, np.ndarray]] = []
        q = q_seed
        for k in range(1, n + 1):
            part = walk((k - 1) / n, q, k / n, 0)
            out.extend(part)
            q = part[-1][1]
        qs = [q for _, q in out]
        ps = [start + (end - start) * f for f, _ in out]
        return _Leg(qs, ps, [speed] * len(qs), False, speed > self.settings.approach_speed)

    def _joint_leg(self, q0: np.ndarray, q1: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray], list[float]]:
        n = max(2, math.ceil(float(np.max(np.abs(q1 - q0))) / 0.05))
        qs = [q0 + (q1 - q0) * (k / n) for k in range(1, n + 1)]
        ps = [forward(self.arm.model, q)[:3, 3] for q in qs]
        return _Leg(qs, ps, [self.settings.travel_speed] * n, True)

    def _timing(self, q0: np.ndarray, p0: np.ndarray, legs: list[tuple[list[np.ndarray], list[np.ndarray], list[float]]]) -> tuple[np.ndarray, np.ndarray]:
        """Times for the waypoints of ``legs`` under the joint and Cartesian speed and acceleration limits.

        The path starts and ends at rest; where one leg turns into the next
        the hand slows to ``corner_speed`` (through a straight continuation it
        need not), which rounds the corner by a few millimetres at most.
        Speeds are worked out in waypoint intervals per second: a forward pass
        accelerates, a backward pass brakes.
        """
        st = self.settings
        # ``speed`` for the big joints; the wrist, rated faster, in proportion (both within 95 % of the rating)
        rated = np.asarray(self.arm.model.max_velocity, dtype=float)
        v_joint = np.minimum(st.speed * rated / float(rated.min()), 0.95 * rated)
        qs = [q for leg in legs for q in leg[0]]
        ps = [p for leg in legs for p in leg[1]]
        speeds = np.array([v for leg in legs for v in leg[2]])
        joint = np.array([bool(getattr(leg, "joint_space", False)) for leg in legs for _ in leg[0]])
        fast = np.array([bool(getattr(leg, "fast", False)) for leg in legs for _ in leg[0]]) | joint
        n = len(qs)
        dq = np.array([np.max(np.abs(q - qp)) for q, qp in zip(qs, [q0] + qs[:-1])])
        dq_time = np.array([np.max(np.abs(q - qp) / v_joint) for q, qp in zip(qs, [q0] + qs[:-1])])
        dp = np.array([np.linalg.norm(p - pp) for p, pp in zip(ps, [p0] + ps[:-1])])
        cap = 1.0 / np.maximum.reduce([dq_time, dp / speeds, np.full(n, 1e-4)])
        # Cartesian legs accelerate gently: the simulated arm's motors are torque-limited, and a joint that
        # falls behind the others bends a straight descent sideways. Joint-space legs run in free space.
        a_joint = np.where(fast, st.joint_leg_acceleration, st.acceleration)
        a_cart = np.where(joint, np.inf, np.where(fast, st.travel_acceleration, st.cartesian_acceleration))
        acc = 1.0 / np.maximum.reduce([dq / a_joint, dp / a_cart, np.full(n, 1e-6)])
        vcap = np.zeros(n + 1)
        vcap[1:n] = np.minimum(cap[:-1], cap[1:])
        boundary = np.cumsum([len(leg[0]) for leg in legs])[:-1]
        points = [p0] + ps
        for k in boundary:  # node k joins interval k-1 (ending at ps[k-1]) and interval k
            before, after = points[k] - points[k - 1], points[k + 1] - points[k]
            norms = np.linalg.norm(before) * np.linalg.norm(after)
            straight = norms > 1e-12 and float(before @ after) / norms > math.cos(math.radians(10))
            if joint[k - 1] or joint[k]:
                vcap[k] = 0.0  # into or out of a joint-space leg: stop, so no lag is carried into a straight line
            elif not straight:
                vcap[k] = min(vcap[k], st.corner_speed / max(dp[k - 1], dp[k], 1e-4))
        steps = np.diff(np.vstack([q0] + qs), axis=0)  # (n, dof) joint change per interval
        for _ in range(12):
            v = np.zeros(n + 1)
            for i in range(n):
                v[i + 1] = min(vcap[i + 1], math.sqrt(v[i] ** 2 + 2 * acc[i]))
            for i in range(n - 1, -1, -1):
                v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * acc[i]))
            mean = (v[:-1] + v[1:]) / 2
            dt = np.where(mean > 1e-9, 1.0 / np.maximum(mean, 1e-9), 2.0 / np.sqrt(acc))
            # where the waypoints are unevenly spread in some joint (near a singular pose), its speed jumps from
            # one interval to the next: slow down there until no joint accelerates harder than it may
            velocity = steps / dt[:, None]
            jump = np.abs(np.diff(velocity, axis=0)) / ((dt[:-1] + dt[1:]) / 2)[:, None]
            limit = np.where(fast[1:, None] & fast[:-1, None], st.joint_leg_acceleration, st.acceleration) * 1.5
            over = np.max(jump / limit, axis=1)
            bad = np.flatnonzero(over > 1.0)
            if len(bad) == 0:
                break
            for k in bad:  # node k + 1 joins intervals k and k + 1
                vcap[k + 1] = min(vcap[k + 1], v[k + 1] / math.sqrt(over[k]))
        return np.cumsum(dt), np.array(qs)

    def _run(self, legs: list[tuple[list[np.ndarray], list[np.ndarray], list[float]]], q0: np.ndarray,
             watch: typing.Callable[[JointState], None] | None = None, tolerance_m: float | None = None,
             settle: bool = True) -> JointState:
        """Send the legs as one timed trajectory and wait (robot clock) until the arm is at the last waypoint.

        ``settle``: at rest there, within ``tolerance_m`` (default
        ``arrive_tolerance_m``); otherwise done once the trajectory's time is
        up and the hand is within ``tolerance_m`` (a stop nothing is done at).
        """
        if not legs:
            return self._state()
        self._prime()
        start_state = self._state()
        p0 = forward(self.arm.model, start_state.position)[:3, 3]
        times, qs = self._timing(start_state.position, p0, legs)
        goal_q = qs[-1]
        goal_p = forward(self.arm.model, goal_q)[:3, 3]
        tol = tolerance_m if tolerance_m is not None else self.settings.arrive_tolerance_m
        self.arm.send_trajectory(times, qs)
        self._mine = True
        self._note(f"trajectory of {len(qs)} waypoints, {times[-1]:.2f} s, to {np.round(goal_p, 3).tolist()}", start_state.stamp)
        t0 = start_state.stamp
        deadline_sim = t0 + float(times[-1]) + self.settings.settle_s
        deadline_wall = time.monotonic() + self.settings.wall_timeout_s + 20 * float(times[-1])
        state = start_state
        while True:
            asked = time.monotonic()
            state = self._state(after=asked)
            if watch is not None:
                watch(state)
            if state.stamp >= t0 + float(times[-1]) and state.mode != "trajectory":
                error = float(np.linalg.norm(forward(self.arm.model, state.position)[:3, 3] - goal_p))
                speed = float(np.max(np.abs(state.velocity)))
                if error < tol and (not settle or speed < 0.1):
                    self._note(f"arrived ({error * 1000:.1f} mm)", state.stamp)
                    return state
                if state.stamp > deadline_sim:
                    if error < tol:
                        # There, but a joint still creeps (a held piece touching the board can keep the hold
                        # chattering): the hand is where it must be, which is what the next step needs.
                        self._note(f"arrived ({error * 1000:.1f} mm), a joint still moving at {speed:.2f} rad/s", state.stamp)
                        return state
                    raise _Failure("arm", f"the arm stopped {error * 1000:.1f} mm from {np.round(goal_p, 3).tolist()}"
                                          f" (tolerance {tol * 1000:.1f} mm)")
            if time.monotonic() > deadline_wall:
                raise _Failure("timeout", f"no arrival within {self.settings.wall_timeout_s:g} s of wall time")

    def _gripper(self, action: str, width: float | None = None, *, until_width: float | None = None) -> JointState:
        """Close, or go to ``width``, and wait on the robot clock until the jaws have done it.

        Closing ends when the driver reports a hold, or the jaws stand still
        nearly shut (nothing between them). Going to a width ends there, at
        ``until_width`` when opening past it, or when the jaws stop moving.
        """
        force = self.settings.grip_force_n if action == "close" else 40.0
        start = self._state()
        self.arm.start_gripper(action, width, force=force)
        self._note(f"gripper {action} {'' if width is None else f'{width * 1000:.0f} mm'}", start.stamp)
        history: list[tuple[float, float]] = []
        moved = False  # the command has reached the jaws (they left where they were)
        while True:
            state = self._state(after=time.monotonic())
            elapsed = state.stamp - start.stamp
            history.append((state.stamp, state.gripper_width))
            moved = moved or abs(state.gripper_width - start.gripper_width) > 5e-4 or elapsed > 0.25
            recent = [w for t, w in history if t >= state.stamp - 0.03]
            steady = moved and len(recent) >= 3 and elapsed > 0.04 and max(recent) - min(recent) < 4e-4
            if action == "close":
                if (state.holding and moved) or steady:
                    return state  # on a piece (the driver says so, or the jaws stopped short), or shut on nothing
            else:
                if until_width is not None and state.gripper_width >= until_width:
                    return state
                if width is not None and abs(state.gripper_width - width) < 0.001 and (moved or elapsed > 0.05):
                    return state
                if steady:
                    return state
            if elapsed > self.settings.settle_s:
                return state

    # -- the public motions -----------------------------------------------------------------

    def _outcome(self, ok: bool, cause: str, detail: str, t0: float, width: float = math.nan) -> ManipulationOutcome:
        try:
            now = self.arm.state(timeout=2.0).stamp
        except Exception:  # noqa: BLE001
            now = t0
        return ManipulationOutcome(ok, cause, detail, max(0.0, now - t0), width)

    def _up_to(self, z_board: float, q: np.ndarray) -> list[tuple[list[np.ndarray], list[np.ndarray], list[float]]]:
        """A vertical leg up to board-frame height ``z_board`` from where the hand is (none if it is there or higher)."""
        pose = forward(self.arm.model, q)
        here = pose[:3, 3]
        local = self._board().to_board(here[None])[0]
        if local[2] >= z_board - 0.005:
            return []
        top = self._board().to_base(np.array([[local[0], local[1], z_board]]))[0]
        yaw = math.atan2(pose[1, 0], pose[0, 0])
        try:
            return [self._line(here, top, yaw, yaw, q, self.settings.approach_speed)]
        except _Failure:
            # the arm cannot follow the line continuously from here (a joint at its limit): a short joint-space
            # move to a solution above, checked to stay within a few millimetres of the vertical
            q_top = self.arm.solve(top, top_down(yaw), np.asarray(self.arm.model.rest, dtype=float))
            leg = self._joint_leg(q, q_top)
            off = max(float(np.linalg.norm((p - here)[:2])) for p in leg.ps)
            if off > 0.01:
                raise
            return [leg]

    def _to_above(self, target_above: np.ndarray, yaw: float, q: np.ndarray, q_above: np.ndarray | None,
                  travel_z: float) -> tuple[list[tuple[list[np.ndarray], list[np.ndarray], list[float]]], float]:
        """Legs from the arm's joints ``q`` to ``target_above`` (travel height) with tool yaw ``yaw`` or its twin.

        Returns the legs and the yaw they end at (``yaw + pi`` grips the same
        and is taken when turning the wrist the short way would run joint 7
        into its limit).
        """
        pose = forward(self.arm.model, q)
        downward = pose[2, 2] < -0.99  # the hand points down: travel in straight lines
        local = self._board().to_board(pose[:3, 3][None])[0]
        over_table = abs(local[0]) < 10 * self._board().square_m and abs(local[1]) < 8 * self._board().square_m
        if downward and over_table:
            legs = self._up_to(travel_z, q)
            start_q = legs[-1][0][-1] if legs else q
            start_p = legs[-1][1][-1] if legs else pose[:3, 3]
            start_yaw = math.atan2(pose[1, 0], pose[0, 0])
            if np.linalg.norm(target_above - start_p) < 1e-4 and abs(_wrap(yaw - start_yaw)) < 1e-3:
                return legs, yaw
            first = min((yaw, yaw + math.pi), key=lambda y: abs(_wrap(y - start_yaw)))
            for candidate in (first, first + math.pi):
                try:
                    line = self._line(start_p, target_above, start_yaw, candidate, start_q, self.settings.travel_speed)
                    return legs + [line], _wrap(candidate)
                except _Failure:
                    continue
            # the wrist cannot turn on the way (a joint at its limit): go in joint space from the travel height
            more, yaw = self._joint_way(start_q, target_above, yaw, q_above, travel_z)
            return legs + more, yaw
        # from elsewhere (parked): a joint-space leg, checked to keep the whole hand above the pieces
        more, yaw = self._joint_way(q, target_above, yaw, q_above, travel_z)
        return more, yaw

    def _down_legs(self, q: np.ndarray, legs: list[_Leg] | None, above: np.ndarray, bottom: np.ndarray, yaw: float,
                   q_above: np.ndarray | None, travel_z: float) -> tuple[list[_Leg], float]:
        """Legs from ``q`` to ``above`` (``legs`` if planned already) and straight down to ``bottom``; the yaw they end at.

        Where the arm cannot follow the descent from the configuration it
        arrives in (a joint at its limit: seen after a servo's look, from
        the camera's pose), it goes above in joint space to the ready pose's
        configuration instead and descends from there.
        """
        try:
            if legs is None:
                legs, yaw = self._to_above(above, yaw, q, q_above, travel_z)
            legs = legs + [self._line(above, bottom, yaw, yaw, legs[-1][0][-1] if legs else q, self.settings.approach_speed)]
            return legs, yaw
        except _Failure as failure:
            first = failure
        for candidate in (yaw, yaw + math.pi):
            candidate = _wrap(candidate)
            try:
                q_top = self.arm.solve(above, top_down(candidate), np.asarray(self.arm.model.rest, dtype=float))
                more, _ = self._joint_way(q, above, candidate, q_top, travel_z)
                return more + [self._line(above, bottom, candidate, candidate, q_top, self.settings.approach_speed)], candidate
            except (_Failure, IKError):
                continue
        raise first

    def _joint_way(self, q: np.ndarray, target_above: np.ndarray, yaw: float, q_above: np.ndarray | None,
                   travel_z: float) -> tuple[list[_Leg], float]:
        """A joint-space way from ``q`` to above the target that keeps the whole hand above the pieces.

        Straight there if the hand stays high enough, else through a point
        15 cm higher, else through the portal high over the board's centre.
        """
        rest = np.asarray(self.arm.model.rest, dtype=float)
        if q_above is None:
            q_above = self.arm.solve(target_above, top_down(yaw), rest)
        floor = travel_z - self.settings.clearance_m / 2 - self.hand.fingertip_below_m
        leg = self._joint_leg(q, q_above)
        if self._lowest(leg[0]) >= floor:
            return [leg], yaw
        high = target_above + self._board().normal * 0.15
        q_high = self.arm.solve(high, top_down(yaw), q_above)
        leg = self._joint_leg(q, q_high)
        if self._lowest(leg[0]) >= floor:
            return [leg, self._line(high, target_above, yaw, yaw, q_high, self.settings.travel_speed)], yaw
        portal, q_portal = self._portal(yaw)
        leg = self._joint_leg(q, q_portal)
        line = self._line(portal, target_above, yaw, yaw, q_portal, self.settings.travel_speed)
        return [leg, line], yaw

    def _portal(self, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """A point high above the board's centre, hand down, and the joints there: the way in and out of parking."""
        point = self._board().centre + self._board().normal * 0.35
        return point, self.arm.solve(point, top_down(yaw), np.asarray(self.arm.model.rest, dtype=float))

    def _lowest(self, qs: typing.Sequence[np.ndarray]) -> float:
        """The lowest board-frame height any part of the hand or forearm reaches over the table along ``qs``.

        Parts beside the table area (the arm's own base, its shoulder) do not count.
        """
        from groundling.robot.kinematics import link_frames

        e = self._board()
        hand = np.array([[0.0, y, 0.0072, 1.0] for y in (-0.045, 0.045)]
                        + [[x, y, z, 1.0] for x in (-0.0316, 0.0316) for y in (-0.104, 0.104) for z in (-0.039, -0.131)])
        lowest = math.inf
        reach = 9.0 * e.square_m
        for q in qs:
            frames = link_frames(self.arm.model, q)
            tool = frames[-1] @ self.arm.model.tool
            points = np.vstack([(tool @ hand.T).T[:, :3], frames[3:, :3, 3]])
            local = e.to_board(points)
            over = (np.abs(local[:, 0]) < reach) & (np.abs(local[:, 1]) < reach)
            if over.any():
                lowest = min(lowest, float(local[over, 2].min()))
        return lowest

    def pick(self, xy_base: typing.Sequence[float], piece_type: int, yaw: float | None = None) -> ManipulationOutcome:
        """Pick the piece whose foot is at ``xy_base`` (base frame; ``(x, y)`` on the board or ``(x, y, z)``).

        Ends with the piece held at the travel height. ``yaw`` forces the
        tool yaw (base frame, ``top_down(yaw)``); by default the closing axis
        is chosen to clear the neighbours (see the module docstring).
        """
        t0 = self._state().stamp
        try:
            width = self._pick(xy_base, piece_type, yaw, lift=True)
            return self._outcome(True, "", "", t0, width)
        except _Failure as failure:
            return self._outcome(False, failure.cause, failure.detail, t0)
        except IKError as exc:
            return self._outcome(False, "unreachable", str(exc), t0)

    def _holds(self, state: JointState) -> bool:
        """The jaws are closed on something: told to close (a piece is held) and stopped short of shut.

        The driver's ``holding`` flag also needs the jaws to be still, which
        they are not quite while the arm accelerates, so the width decides.
        """
        return self.held_ is not None and state.gripper_width > self.settings.min_held_width_m

    def _seed(self, q: np.ndarray) -> np.ndarray:
        """The IK seed for a grasp: the joints now if the hand points down, else the ready pose (from parking)."""
        return q if forward(self.arm.model, q)[2, 2] < -0.99 else np.asarray(self.arm.model.rest, dtype=float)

    def _touch_map(self) -> None:
        if self.obstacles is not None:
            self.obstacles.stamp = max(self.obstacles.stamp, self._state().stamp)

    def _can_release(self, dst: tuple[np.ndarray, float], offset: float, grasp: _Grasp, piece_type: int,
                     q: np.ndarray) -> bool:
        """Whether a piece held as ``grasp`` (``offset`` above its foot) could be let go at ``dst`` (foot, surface).

        The grasp height decides the place too: the palm passes over the
        neighbours at the target only if the piece is held high enough.
        """
        foot, surface = dst
        width = max(0.005, grasp.opening - 2 * self.settings.open_margin_m)
        for margin in (self.settings.hand_margin_m, self.settings.tight_margin_m):
            try:
                self._choose(foot, surface, offset + self.settings.release_height_m, width, piece_type, False, None,
                             self._seed(q), self._travel_height(offset), grasp.angle, margin_m=margin)
            except (_Failure, IKError):
                continue
            return True
        return False

    def _pick(self, xy_base: typing.Sequence[float], piece_type: int, yaw: float | None, lift: bool,
              dst: tuple[np.ndarray, float] | None = None) -> float:
        if self.held_ is not None and self._holds(self._state()):
            raise _Failure("unreachable", f"already holding a {chess.piece_name(self.held_[0])}; place it first")
        self.held_ = None
        self.observe()
        self._gaps.clear()
        piece_type = int(piece_type)
        foot, surface = self._foot(xy_base)
        offset = self.heights.grasp_height(piece_type)
        width = self._width_of(piece_type)
        travel_z = self._travel_height(None)
        q = self._state().position
        h = self.heights.height(piece_type)
        highest = max(offset, min(h - self.heights.top_margin_m, _HIGHEST_GRASP_FRACTION.get(piece_type, 1.0) * h))
        # No room for the hand, here or where the piece goes (``dst``): grasp higher, the palm and fingers clear
        # more. The lowest height that suits both ends wins; failing that, the lowest that suits the pick.
        # The last resort accepts the tight margin (see ManipulationSettings).
        first: tuple[_Grasp, np.ndarray, float] | None = None
        chosen: tuple[_Grasp, np.ndarray, float] | None = None
        steps = _RAISE_STEPS if highest - offset >= 0.004 else (0.0,)
        for margin in (self.settings.hand_margin_m, self.settings.tight_margin_m):
            for raise_by in steps:
                offset_now = offset + raise_by * (highest - offset)
                try:
                    grasp, _, q_above = self._choose(foot, surface, offset_now, width, piece_type, True, yaw,
                                                     self._seed(q), travel_z, margin_m=margin)
                except _Failure:
                    if raise_by == steps[-1] and first is None and margin == self.settings.tight_margin_m:
                        raise
                    continue
                first = first or (grasp, q_above, offset_now)
                if dst is None or self._can_release(dst, offset_now, grasp, piece_type, q):
                    chosen = (grasp, q_above, offset_now)
                    break
            if chosen is not None or first is not None:
                break
        grasp, q_above, offset = chosen or typing.cast(tuple, first)
        if chosen is None:
            self._note(f"no grasp height suits the place too: grasping {offset * 1000:.0f} mm up")
        above = self._lift_point(foot, travel_z - surface)
        foot_before_servo = foot
        self.arm.start_gripper("width", grasp.opening, force=40.0)
        legs, grasp.yaw = self._to_above(above, grasp.yaw, q, q_above, travel_z)
        if self.servo is not None:
            # A servo that says where its camera looks from (VisualServo.view_pose) is taken there on this timed
            # path, already turned for the grasp: its look then starts without a slow move, and the descent
            # after it needs no turn of the wrist.
            view_pose = getattr(self.servo, "view_pose", None)
            view = view_pose(foot[:2].copy(), grasp.yaw) if view_pose is not None else None
            if view is not None and (self._board().to_board(np.asarray(view, dtype=float)[None])[0, 2]
                                     < travel_z - self.settings.clearance_m / 2):
                view = None  # the camera would look from too near the tallest piece's top
            if view is not None:
                try:
                    legs, grasp.yaw = self._to_above(np.asarray(view, dtype=float), grasp.yaw, q, None, travel_z)
                except (_Failure, IKError):
                    view = None
                    legs, grasp.yaw = self._to_above(above, grasp.yaw, q, q_above, travel_z)
            self._run(legs, q, tolerance_m=0.003 if view is None else 0.0015)
            try:
                if view is not None:
                    found = self.servo(self.arm, foot[:2].copy(), piece_type, yaw=grasp.yaw)
                else:
                    found = self.servo(self.arm, foot[:2].copy(), piece_type)
            except Exception as exc:  # noqa: BLE001 - a failing servo must not stop the pick: go down where planned
                found = None
                self.servo_error_ = str(exc)
            self._mine = False
            q = self._state().position
            if found is not None:
                xy, servo_yaw = found
                foot, surface = self._foot(np.asarray(xy, dtype=float)[:2], surface)
                forced = float(servo_yaw) if self.settings.use_servo_yaw and servo_yaw is not None else None
                grasp, _, q_above = self._choose(foot, surface, offset, width, piece_type, True, forced,
                                                       self._seed(q), travel_z)
                above = self._lift_point(foot, travel_z - surface)
            legs = None
        legs, grasp.yaw = self._down_legs(q, legs, above, self._lift_point(foot, offset), grasp.yaw, q_above, travel_z)
        planned_foot = foot_before_servo
        for attempt in (0, 1):
            state = self._run(legs, q)
            self.last_grasp_ = grasp
            retry: tuple[np.ndarray, float] | None = None  # where to go down again, and how wide at least
            if abs(state.gripper_width - grasp.opening) > 0.003:  # the jaws are not where planned: do not close on a neighbour
                stood = state.gripper_width
                q = state.position
                self._run(self._up_to(travel_z, q), q, tolerance_m=0.005, settle=False)
                failure = _Failure("grasp", f"the jaws stood {stood * 1000:.0f} mm apart, not {grasp.opening * 1000:.0f} mm")
                if stood > grasp.opening:  # a finger landed on the piece itself: it is wider there than thought
                    retry = (foot, stood + 2 * self.settings.open_margin_m)
            else:
                state = self._gripper("close")
                if state.gripper_width > self.settings.min_held_width_m:
                    break
                self._gripper("width", grasp.opening)
                q = self._state().position
                self._run(self._up_to(travel_z, q), q, tolerance_m=0.005, settle=False)
                failure = _Failure("grasp", f"closed on nothing (width {state.gripper_width * 1000:.1f} mm)")
                if float(np.linalg.norm((foot - planned_foot)[:2])) > 0.002:
                    retry = (planned_foot, 0.0)  # the servo moved the grasp off the piece: go down where it was planned
            if attempt == 1 or retry is None:
                raise failure
            q = self._state().position
            try:
                foot, _ = self._foot(retry[0][:2], surface)
                grasp, _, q_above = self._choose(foot, surface, offset, width, piece_type, True, yaw, self._seed(q),
                                                 travel_z, min_opening=retry[1])
            except (_Failure, IKError):
                raise failure from None
            self._note(f"again: {failure.detail}")
            above = self._lift_point(foot, travel_z - surface)
            self.arm.start_gripper("width", grasp.opening, force=40.0)
            legs, grasp.yaw = self._down_legs(q, None, above, self._lift_point(foot, offset), grasp.yaw, q_above, travel_z)
        held_width = state.gripper_width
        self.held_ = (piece_type, offset, held_width)
        if self.obstacles is not None:
            self.taken_ = self.obstacles.take(self._board().to_board(foot[None])[0], _SELF_RADIUS_SQUARES * self._board().square_m)
            self._touch_map()
        self.picked_at_ = foot
        if lift:
            lost: list[float] = []
            q = state.position
            state = self._run(self._up_to(self._travel_height(offset), q), q, settle=False, tolerance_m=0.005,
                              watch=lambda s: lost.append(s.stamp) if s.gripper_width < self.settings.min_held_width_m else None)
            if lost or state.gripper_width < self.settings.min_held_width_m:
                self.held_ = None
                raise _Failure("grasp", f"the {chess.piece_name(piece_type)} slipped out while lifting")
        axis = self._axis_class(grasp.angle)
        if axis is not None:
            self.widths_.setdefault((piece_type, axis), []).append(held_width)
        return held_width

    def place(self, xy_base: typing.Sequence[float], surface_z: float | None = None) -> ManipulationOutcome:
        """Put the held piece down with its foot at ``xy_base``, on a surface ``surface_z`` above the board plane.

        ``surface_z`` defaults to the board (0), or to the height of a 3-D
        ``xy_base``. Ends with the hand open at the travel height.
        """
        t0 = self._state().stamp
        try:
            width = self._place(xy_base, surface_z)
            return self._outcome(True, "", "", t0, width)
        except _Failure as failure:
            return self._outcome(False, failure.cause, failure.detail, t0)
        except IKError as exc:
            return self._outcome(False, "unreachable", str(exc), t0)

    def _release_choice(self, foot: np.ndarray, surface: float, release: float, held_width: float, piece_type: int,
                        q: np.ndarray, travel_z: float, flexible: bool) -> tuple[_Grasp, np.ndarray, np.ndarray]:
        """Where and how to let go: at ``foot``, or (``flexible``, off the board) the nearest spot around it the hand fits."""
        prefer = self.last_grasp_.angle if self.last_grasp_ is not None else None
        try:
            return self._choose(foot, surface, release, held_width, piece_type, False, None, self._seed(q), travel_z, prefer)
        except _Failure:
            if not flexible:
                return self._choose(foot, surface, release, held_width, piece_type, False, None, self._seed(q), travel_z,
                                    prefer, margin_m=self.settings.tight_margin_m)
        s = self._board().square_m
        local = self._board().to_board(foot[None])[0]
        for radius in (0.15 * s, 0.3 * s, 0.45 * s):
            for k in range(8):
                a = (k + 0.5 * (radius > 0.2 * s)) * math.pi / 4
                spot = local + np.array([radius * math.cos(a), radius * math.sin(a), 0.0])
                if self.obstacles is not None and self.obstacles.near(spot[:2], 0.8 * s):
                    continue  # too close to a piece already there
                try:
                    moved = self._board().to_base(spot[None])[0]
                    return self._choose(moved, surface, release, held_width, piece_type, False, None, self._seed(q), travel_z,
                                        prefer)
                except _Failure:
                    continue
        return self._choose(foot, surface, release, held_width, piece_type, False, None, self._seed(q), travel_z)

    def _place(self, xy_base: typing.Sequence[float], surface_z: float | None, flexible: bool = False) -> float:
        state = self._state()
        if self.held_ is None or not self._holds(state):
            self.held_ = None
            raise _Failure("dropped", f"not holding a piece (width {state.gripper_width * 1000:.1f} mm)")
        piece_type, offset, held_width = self.held_
        foot, surface = self._foot(xy_base, surface_z)
        release = offset + self.settings.release_height_m
        travel_z = self._travel_height(offset)
        q = state.position
        grasp, _, q_above = self._release_choice(foot, surface, release, held_width, piece_type, q, travel_z,
                                                         flexible)
        foot = grasp.foot
        above = self._lift_point(foot, travel_z - surface)
        lost: list[float] = []
        source = getattr(self, "picked_at_", None)

        def watch(s: JointState) -> None:
            if s.gripper_width < self.settings.min_held_width_m and not lost:
                here = forward(self.arm.model, s.position)[:3, 3]
                lost.append(float(np.linalg.norm(here[:2] - source[:2])) if source is not None else math.inf)

        legs, grasp.yaw = self._down_legs(q, None, above, self._lift_point(foot, release), grasp.yaw, q_above, travel_z)
        state = self._run(legs, q, watch=watch)
        if lost or state.gripper_width < self.settings.min_held_width_m:
            self.held_ = None
            if lost and lost[0] < 0.02:  # it slipped out while lifting: it is still where it stood
                raise _Failure("grasp", f"the {chess.piece_name(piece_type)} slipped out while lifting")
            raise _Failure("dropped", f"the {chess.piece_name(piece_type)} was lost on the way")
        self._gripper("width", grasp.opening, until_width=held_width + 0.006)
        self.held_ = None
        local = self._board().to_board(foot[None])[0]
        if self.obstacles is not None:
            taken = getattr(self, "taken_", None)
            if taken is None:  # not seen when picked: a cylinder as tall as the type, a typical foot wide
                r = _PLACED_RADIUS_SQUARES * self._board().square_m
                h = self.heights.height(piece_type)
                taken = Obstacle(local[:2], surface, surface + h, np.array([surface, surface + h]), np.array([r, r]))
            self.obstacles.add(taken.moved(local[:2], surface))
            self.taken_ = None
            self._touch_map()
        # back up until the fingertips clear the piece's top, the first centimetre slowly (a piece that settles
        # against a pad is not dragged up with it); the next motion climbs on from there
        q = self._state().position
        here = forward(self.arm.model, q)[:3, 3]
        clear_z = surface + self.heights.height(piece_type) + self.hand.fingertip_below_m + 0.012
        top = self._board().to_base(np.array([[local[0], local[1], min(self._travel_height(None), clear_z)]]))[0]
        slow = here + self._board().normal * 0.012
        legs = [self._line(here, slow, grasp.yaw, grasp.yaw, q, self.settings.release_speed)]
        legs.append(self._line(slow, top, grasp.yaw, grasp.yaw, legs[-1].qs[-1], self.settings.approach_speed))
        self._run(legs, q, tolerance_m=0.005, settle=False)
        return held_width

    def transfer(self, src_xy: typing.Sequence[float], dst_xy: typing.Sequence[float], piece_type: int) -> ManipulationOutcome:
        """Pick the ``piece_type`` at ``src_xy`` and place it at ``dst_xy``; ``sim_seconds`` covers both."""
        t0 = self._state().stamp
        try:
            dst: tuple[np.ndarray, float] | None = None
            try:
                dst_foot, dst_surface = self._foot(dst_xy)
                if not np.any(np.abs(self._board().to_board(dst_foot[None])[0, :2]) > 4.6 * self._board().square_m):
                    dst = (dst_foot, dst_surface)  # off the board the place may move to where the hand fits
            except ValueError:
                dst = None
            width = self._pick(src_xy, piece_type, None, lift=False, dst=dst)
            picked = self._outcome(True, "", "", t0, width)
        except _Failure as failure:
            picked = self._outcome(False, failure.cause, failure.detail, t0)
        except IKError as exc:
            picked = self._outcome(False, "unreachable", str(exc), t0)
        if not picked.ok:
            return dataclasses.replace(picked, sim_seconds=self._outcome(False, "", "", t0).sim_seconds)
        t1 = self._state().stamp
        try:
            foot, _ = self._foot(dst_xy)
            off_board = bool(np.any(np.abs(self._board().to_board(foot[None])[0, :2]) > 4.6 * self._board().square_m))
            width = self._place(dst_xy, None, flexible=off_board)
            placed = self._outcome(True, "", "", t1, width)
        except _Failure as failure:
            placed = self._outcome(False, failure.cause, failure.detail, t1)
        except IKError as exc:
            placed = self._outcome(False, "unreachable", str(exc), t1)
        if not placed.ok and placed.cause != "dropped" and self.held_ is not None:
            back = self.place(src_xy)  # do not leave the arm holding a piece: put it back where it was
            placed.detail += " (put back where it was)" if back.ok else f" (and could not put it back: {back.detail})"
        return dataclasses.replace(placed, sim_seconds=self._outcome(True, "", "", t0).sim_seconds,
                                   width_m=picked.width_m)

    def park(self) -> bool:
        """Take the arm out of the shoulder camera's view of the board and the slots (:data:`PARK`).

        Straight up to the travel height first if the hand is down among the
        pieces, then in joint space (through a point high above the board's
        centre if the direct way would bring the hand down over the table).
        """
        try:
            q = self._state().position
            target = np.asarray(self.settings.park_pose, dtype=float)
            legs: list[tuple[list[np.ndarray], list[np.ndarray], list[float]]] = []
            if self.estimate is not None and forward(self.arm.model, q)[2, 2] < -0.99:
                legs = self._up_to(self._travel_height(self.held_[1] if self.held_ else None), q)
                start = legs[-1][0][-1] if legs else q
                leg = self._joint_leg(start, target)
                if self._lowest(leg[0]) < self._travel_height(None) - self.settings.clearance_m / 2:
                    pose = forward(self.arm.model, start)
                    yaw = math.atan2(pose[1, 0], pose[0, 0])
                    portal, _ = self._portal(yaw)
                    legs.append(self._line(pose[:3, 3], portal, yaw, yaw, start, self.settings.travel_speed))
                    leg = self._joint_leg(legs[-1][0][-1], target)
                legs.append(leg)
            elif np.max(np.abs(target - q)) > 1e-3:
                legs.append(self._joint_leg(q, target))
            self._run(legs, q, tolerance_m=0.01)
            return True
        except (_Failure, IKError):
            pass
        try:  # last resort: straight up in joint space as far as the IK allows, then to the parking pose
            q = self._state().position
            pose = forward(self.arm.model, q)
            up = pose[:3, 3] + np.array([0.0, 0.0, 0.15])
            q_up = self.arm.solve(up, None, q)
            self._run([self._joint_leg(q, q_up), self._joint_leg(q_up, np.asarray(self.settings.park_pose, dtype=float))],
                      q, tolerance_m=0.01)
            return True
        except (_Failure, IKError):
            return False
