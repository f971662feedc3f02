"""The :class:`Manipulator`: pick, place, transfer and park, from what the robot has perceived, through the Arm client.

It turns "move the piece standing at this point to that point" into arm
motions over the bus, through the learner's
:class:`~groundling.robot.client.Arm`, and holds what a pick leaves for the
place (the piece held, how high and how wide, what it looked like). The work
is done by its parts: :class:`~.grasps.GraspPlanner` (how the jaws close),
:class:`~.paths.PathPlanner` (where the hand goes),
:class:`~.execution.Executor` (sending and waiting), on one shared
:class:`~.workspace.Workspace` (the board, the heights, the obstacle map).

* **Servoing.** A servo that says where its camera looks from
  (:meth:`~groundling.plugins.actuators.chessplay.servoing.VisualServo.view_pose`)
  is taken there on the manipulator's own timed path, the wrist already
  turned for the grasp, and told that yaw: its look then starts without a
  slow streamed move and the descent after it needs no turn (a pick with
  one look took 7.4 s instead of 13.8 s).
* **Failures** are outcomes, never exceptions: a grasp that closes on
  nothing opens, lifts and reports ``"grasp"``; a jaw opening found wrong at
  the bottom (something pushed a finger) aborts before closing; a place that
  cannot be made puts the piece back where it was picked. A finger that
  lands on the piece itself (the jaws stand wider than planned) is answered
  by going down once more, opened wider; a grasp that closes on nothing
  where the servo moved it, by going down once more where it was planned.
* **Parking** (:data:`~.settings.PARK`, the arm raised to the robot's left,
  out of the shoulder camera's view of the board and the slots) and leaving
  it are joint-space moves, checked to keep the whole hand above the pieces.

Example::

    manipulator = Manipulator(arm, measure_heights(frame, estimate, chess.Board()))
    manipulator.set_board(estimate)
    manipulator.observe(frame)                  # what stands where (depth), for choosing grasps
    outcome = manipulator.transfer(estimate.square_centre("e2"), estimate.square_centre("e4"), chess.PAWN)
    manipulator.park()
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing

import chess
import numpy as np
import numpy.typing as npt

from groundling.bus.sensors import JointState, RGBDFrame
from groundling.plugins.actuators.chessplay.manipulation.execution import Executor
from groundling.plugins.actuators.chessplay.manipulation.grasps import (
    PLACED_RADIUS_SQUARES,
    SELF_RADIUS_SQUARES,
    Grasp,
    GraspPlanner,
    PieceWidths,
)
from groundling.plugins.actuators.chessplay.manipulation.hand import HandModel
from groundling.plugins.actuators.chessplay.manipulation.obstacles import Obstacle, ObstacleMap
from groundling.plugins.actuators.chessplay.manipulation.outcomes import ManipulationFailure, ManipulationOutcome
from groundling.plugins.actuators.chessplay.manipulation.paths import Leg, PathPlanner
from groundling.plugins.actuators.chessplay.manipulation.settings import ManipulationSettings
from groundling.plugins.actuators.chessplay.manipulation.workspace import Workspace, wrap
from groundling.plugins.perception.chess.board import BoardEstimate
from groundling.plugins.perception.chess.heights import HeightTable
from groundling.robot.client import ArmTimeout
from groundling.robot.kinematics import IKError, forward, top_down

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["Manipulator"]

Point = npt.ArrayLike  # (x, y) or (x, y, z), base frame, metres


@dataclasses.dataclass
class _PickPlan:
    """What a pick works towards, revised by the servo's look and by a second try."""

    piece_type: int
    foot: np.ndarray
    surface: float
    offset: float  # grasp height above the foot
    width: float  # the piece's default width, for choosing again
    yaw: float | None  # a forced tool yaw, if any
    travel_z: float
    grasp: Grasp
    q_above: np.ndarray


class _Missed(ManipulationFailure):
    """The jaws did not close on the piece; ``retry`` says where to go down again and how wide to open at least, if anywhere."""

    def __init__(self, detail: str, retry: tuple[np.ndarray, float] | None) -> None:
        super().__init__("grasp", detail)
        self.retry = retry


class Manipulator:
    """Picks and places pieces with the learner's :class:`Arm`; see the package docstring for the conventions.

    ``servo(arm, xy, piece_type) -> (xy, yaw) | None`` is called with the
    hand above a piece before it goes down (visual servoing): the returned xy
    replaces the grasp point (and the yaw too if ``settings.use_servo_yaw``).
    A servo with a ``view_pose(xy, yaw) -> xyz | None`` method is also called
    with ``yaw=`` (the tool yaw it looks with), after the hand was taken to
    that pose (see the module docstring).
    """

    def __init__(
        self,
        arm: Arm,
        heights: HeightTable,
        settings: ManipulationSettings | None = None,
        servo: typing.Callable[..., typing.Any] | None = None,
        hand: HandModel | None = None,
    ) -> None:
        self.arm = arm
        self.servo = servo
        self.workspace = Workspace(heights, settings or ManipulationSettings(), hand or HandModel.from_info(arm.gripper()))
        self.heights = heights  # the grasp rule takes this gripper's palm height
        self.widths = PieceWidths()
        self.executor = Executor(arm, self.workspace.settings)
        self.paths = PathPlanner(arm, self.workspace)
        self.grasps = GraspPlanner(arm, self.workspace, self.widths, self.executor.note)
        self.held_: tuple[int, float, float] | None = None  # piece type, grasp height above its foot, width
        self.last_grasp_: Grasp | None = None
        self.taken_: Obstacle | None = None  # what the held piece looked like where it stood
        self.picked_at_: np.ndarray | None = None  # the foot of the piece picked last (base frame)
        self.servo_error_ = ""  # why the servo's latest look failed, if it raised

    # -- what it knows (shared with its parts through the workspace) ---------------------------

    @property
    def heights(self) -> HeightTable:
        return self.workspace.heights

    @heights.setter
    def heights(self, table: HeightTable) -> None:
        """Keep ``table``, its grasp rule set to this gripper's palm (the piece's top stays under it)."""
        self.workspace.heights = dataclasses.replace(table, palm_above_m=self.workspace.hand.palm_above_m)

    @property
    def settings(self) -> ManipulationSettings:
        return self.workspace.settings

    @settings.setter
    def settings(self, settings: ManipulationSettings) -> None:
        self.workspace.settings = self.executor.settings = settings

    @property
    def hand(self) -> HandModel:
        return self.workspace.hand

    @property
    def estimate(self) -> BoardEstimate | None:
        return self.workspace.estimate

    @property
    def obstacles(self) -> ObstacleMap | None:
        return self.workspace.obstacles

    @obstacles.setter
    def obstacles(self, obstacles: ObstacleMap | None) -> None:
        self.workspace.obstacles = obstacles
        self.grasps.forget()

    @property
    def trace_(self) -> list[tuple[float, str]]:
        """(robot clock, what happened): the latest motions and choices, for logs."""
        return self.executor.trace

    @property
    def widths_(self) -> dict[tuple[int, int], list[float]]:
        """Closing widths met, per piece type and axis class (0 across the files, 1 along them)."""
        return self.widths.seen

    # -- the scene ---------------------------------------------------------------------------

    def set_board(self, estimate: BoardEstimate) -> None:
        """The board's pose (heights and the default closing axes are taken from it)."""
        if not estimate.found:
            raise ValueError(f"set_board needs a located board, not {estimate.status} ({estimate.reason})")
        self.workspace.estimate = estimate
        self.workspace.obstacles = None

    def observe(self, frame: RGBDFrame | None = None) -> bool:
        """Refresh what stands around the pieces from a shoulder depth frame (default: the latest one).

        A frame older than the map, or one in which something taller than any
        piece (the arm, a hand) stands over the board or beside it, is not
        used. Returns whether the map was refreshed. :meth:`transfer` calls
        this itself.
        """
        estimate = self.estimate
        if estimate is None:
            return False
        if frame is None:
            try:
                frame = self.arm.frame("shoulder", timeout=0.05)
            except ArmTimeout:  # no frame yet: keep what we have
                return False
        if frame.depth is None or (self.obstacles is not None and frame.stamp <= self.obstacles.stamp):
            return False
        limit = self.heights.tallest() + 0.06
        fresh = ObstacleMap(estimate, max_height_m=limit).update(frame)
        # something taller than any piece over the board (the arm, a hand): the view does not show the pieces
        local = estimate.to_board(frame.point_cloud(stride=4))
        over = (np.abs(local[:, 0]) < 4.5 * estimate.square_m) & (np.abs(local[:, 1]) < 4.5 * estimate.square_m)
        if np.count_nonzero(over & (local[:, 2] > limit) & (local[:, 2] < 1.0)) > 20:
            return False
        self.obstacles = fresh
        return True

    # -- the public motions ----------------------------------------------------------------------

    def _attempt(self, t0: float, step: typing.Callable[[], float]) -> ManipulationOutcome:
        """Run a pick or place; its failure (or an unreachable pose) becomes the outcome's cause."""
        try:
            width = step()
            return self.executor.outcome(True, "", "", t0, width)
        except ManipulationFailure as failure:
            return self.executor.outcome(False, failure.cause, failure.detail, t0)
        except IKError as exc:
            return self.executor.outcome(False, "unreachable", str(exc), t0)

    def pick(self, xy_base: Point, piece_type: int, yaw: float | None = None) -> ManipulationOutcome:
        """Pick the piece whose foot is at ``xy_base`` (base frame; ``(x, y)`` on the board or ``(x, y, z)``).

        Ends with the piece held at the travel height. ``yaw`` forces the
        tool yaw (base frame, ``top_down(yaw)``); by default the closing axis
        is chosen to clear the neighbours (see :mod:`.grasps`).
        """
        t0 = self.executor.state().stamp
        return self._attempt(t0, lambda: self._pick(xy_base, piece_type, yaw, lift=True))

    def place(self, xy_base: Point, surface_z: float | None = None) -> ManipulationOutcome:
        """Put the held piece down with its foot at ``xy_base``, on a surface ``surface_z`` above the board plane.

        ``surface_z`` defaults to the board (0), or to the height of a 3-D
        ``xy_base``. Ends with the hand open at the travel height.
        """
        t0 = self.executor.state().stamp
        return self._attempt(t0, lambda: self._place(xy_base, surface_z))

    def transfer(self, src_xy: Point, dst_xy: Point, piece_type: int) -> ManipulationOutcome:
        """Pick the ``piece_type`` at ``src_xy`` and place it at ``dst_xy``; ``sim_seconds`` covers both."""
        t0 = self.executor.state().stamp
        picked = self._attempt(t0, lambda: self._pick(src_xy, piece_type, None, lift=False, dst=self._destination(dst_xy)))
        if not picked.ok:
            return dataclasses.replace(picked, sim_seconds=self.executor.outcome(False, "", "", t0).sim_seconds, stage="pick")
        t1 = self.executor.state().stamp
        placed = self._attempt(t1, lambda: self._place(dst_xy, None, flexible=self.workspace.off_board(self.workspace.foot(dst_xy)[0])))
        if not placed.ok and placed.cause != "dropped" and self.held_ is not None:
            back = self.place(src_xy)  # do not leave the arm holding a piece: put it back where it was
            placed.detail += " (put back where it was)" if back.ok else f" (and could not put it back: {back.detail})"
        return dataclasses.replace(
            placed, sim_seconds=self.executor.outcome(True, "", "", t0).sim_seconds, width_m=picked.width_m, stage="" if placed.ok else "place"
        )

    def has_room(self, xy_base: Point, piece_type: int, *, without: typing.Sequence[Point] = (), slack_m: float = 0.002) -> bool:
        """Would the hand find a grasp of a ``piece_type`` at ``xy_base`` that clears the neighbours, were the pieces at ``without`` gone?

        Asked before moving a blocking piece aside (the game's clearing moves):
        the grasp search of :meth:`transfer` on the obstacle map of the latest
        parked view, less the obstacles nearest ``without``, asking ``slack_m``
        more room than a grasp needs (the next view, once the piece is gone,
        differs by a millimetre or two; the last-resort margin is not used).
        Nothing moves. A place needs the same room as a grasp at the same height.
        """
        self.observe()
        saved = self.obstacles
        if saved is None or self.estimate is None:
            return False
        trial = copy.copy(saved)
        trial.obstacles = list(saved.obstacles)
        radius = SELF_RADIUS_SQUARES * self.workspace.board().square_m
        for xy in without:
            trial.take(self.workspace.to_board(self.workspace.foot(xy)[0])[:2], radius)
        self.obstacles = trial
        try:
            foot, surface = self.workspace.foot(xy_base)
            margin = self.settings.hand_margin_m + slack_m
            self.grasps.plan_pick(foot, surface, int(piece_type), None, self.executor.state().position, None, margins=(margin,))
            return True
        except (ManipulationFailure, IKError):
            return False
        finally:
            self.obstacles = saved

    def reaches(self, point: Point) -> bool:
        """Could the hand, pointing down, come straight down to let a piece go at ``point`` from the travel height?

        Asked once per game for the off-board slots (a board set near the
        robot brings some of them close to its base, where the arm would
        have to turn over on the way down): the descent a place makes, for
        the lowest and the highest grasp the heights give, from the ready
        pose's configuration, for every closing axis 45 degrees apart (the
        place picks its axis for the room around the slot). Nothing moves.
        """
        ws = self.workspace
        foot, surface = ws.foot(point)
        offsets = [ws.heights.grasp_height(t) for t in chess.PIECE_TYPES]
        release = min(offsets) + self.settings.release_height_m
        top = ws.lift_point(foot, ws.travel_height(max(offsets)) - surface)
        bottom = ws.lift_point(foot, release)
        rest = np.asarray(self.arm.model.rest, dtype=float)

        def descends(yaw: float) -> bool:
            try:
                q_top = self.arm.solve(top, top_down(yaw), rest)
                self.paths.line(top, bottom, yaw, yaw, q_top, self.settings.approach_speed)
                return True
            except (ManipulationFailure, IKError):
                return False

        # the place chooses its closing axis for the room around the slot: every axis must work, with either twin
        return all(descends(wrap(ws.board_yaw() + k * math.pi / 4)) or descends(wrap(ws.board_yaw() + k * math.pi / 4 + math.pi)) for k in range(4))

    def park(self) -> bool:
        """Take the arm out of the shoulder camera's view of the board and the slots (:data:`~.settings.PARK`).

        Straight up to the travel height first if the hand is down among the
        pieces, then in joint space (through a point high above the board's
        centre if the direct way would bring the hand down over the table).
        """
        target = np.asarray(self.settings.park_pose, dtype=float)
        try:
            q = self.executor.state().position
            self.executor.run(self.paths.park_legs(q, target, self.held_[1] if self.held_ else None), q, tolerance_m=0.01)
            return True
        except (ManipulationFailure, IKError):
            pass
        try:  # last resort: straight up in joint space as far as the IK allows, then to the parking pose
            q = self.executor.state().position
            up = forward(self.arm.model, q)[:3, 3] + np.array([0.0, 0.0, 0.15])
            q_up = self.arm.solve(up, None, q)
            self.executor.run([self.paths.joint_leg(q, q_up), self.paths.joint_leg(q_up, target)], q, tolerance_m=0.01)
            return True
        except (ManipulationFailure, IKError):
            return False

    # -- picking --------------------------------------------------------------------------------

    def _destination(self, dst_xy: Point) -> tuple[np.ndarray, float] | None:
        """Where a transfer's piece goes, for choosing a grasp height that suits it; None off the board (the place may move)."""
        try:
            foot, surface = self.workspace.foot(dst_xy)
        except ValueError:
            return None
        return None if self.workspace.off_board(foot) else (foot, surface)

    def _holds(self, state: JointState) -> bool:
        """The jaws are closed on something: told to close (a piece is held) and stopped short of shut.

        The driver's ``holding`` flag also needs the jaws to be still, which
        they are not quite while the arm accelerates, so the width decides.
        """
        return self.held_ is not None and state.gripper_width > self.settings.min_held_width_m

    def _touch_map(self) -> None:
        """The map is kept up to date by hand: a frame older than now must not replace it."""
        if self.obstacles is not None:
            self.obstacles.stamp = max(self.obstacles.stamp, self.executor.state().stamp)

    def _pick(self, xy_base: Point, piece_type: int, yaw: float | None, lift: bool, dst: tuple[np.ndarray, float] | None = None) -> float:
        if self.held_ is not None and self._holds(self.executor.state()):
            raise ManipulationFailure("unreachable", f"already holding a {chess.piece_name(self.held_[0])}; place it first")
        self.held_ = None
        self.observe()
        self.grasps.forget()
        piece_type = int(piece_type)
        foot, surface = self.workspace.foot(xy_base)
        travel_z = self.workspace.travel_height(None)
        q = self.executor.state().position
        grasp, q_above, offset = self.grasps.plan_pick(foot, surface, piece_type, yaw, q, dst)
        plan = _PickPlan(piece_type, foot, surface, offset, self.widths.width(piece_type, self.workspace.board().square_m), yaw, travel_z, grasp, q_above)
        planned_foot = foot
        self.executor.open_to(grasp.opening)
        above = self.workspace.lift_point(foot, travel_z - surface)
        legs: list[Leg] | None
        legs, grasp.yaw = self.paths.to_above(above, grasp.yaw, q, q_above, travel_z)
        if self.servo is not None:
            q = self._look(plan, legs, q)
            legs = None
        state = self._descend_and_close(plan, legs, q, planned_foot)
        held_width = state.gripper_width
        self.held_ = (piece_type, plan.offset, held_width)
        if self.obstacles is not None:
            self.taken_ = self.obstacles.take(self.workspace.to_board(plan.foot), SELF_RADIUS_SQUARES * self.workspace.board().square_m)
            self._touch_map()
        self.picked_at_ = plan.foot
        if lift:
            self._lift(state, piece_type, plan.offset)
        self.widths.learn(piece_type, plan.grasp.angle, held_width)
        return held_width

    def _look(self, plan: _PickPlan, legs: list[Leg], q: np.ndarray) -> np.ndarray:
        """Take the servo's camera over the piece and let it look; the plan follows what it found. Returns the joints after.

        A servo that says where its camera looks from (``view_pose``) is taken
        there on this timed path, already turned for the grasp: its look then
        starts without a slow move, and the descent after it needs no turn of
        the wrist.
        """
        assert self.servo is not None
        ws, grasp = self.workspace, plan.grasp
        above = ws.lift_point(plan.foot, plan.travel_z - plan.surface)
        view_pose = getattr(self.servo, "view_pose", None)
        view = view_pose(plan.foot[:2].copy(), grasp.yaw) if view_pose is not None else None
        if view is not None and ws.to_board(np.asarray(view, dtype=float))[2] < plan.travel_z - self.settings.clearance_m / 2:
            view = None  # the camera would look from too near the tallest piece's top
        if view is not None:
            try:
                legs, grasp.yaw = self.paths.to_above(np.asarray(view, dtype=float), grasp.yaw, q, None, plan.travel_z)
            except (ManipulationFailure, IKError):
                view = None
                legs, grasp.yaw = self.paths.to_above(above, grasp.yaw, q, plan.q_above, plan.travel_z)
        self.executor.run(legs, q, tolerance_m=0.003 if view is None else 0.0015)
        try:
            if view is not None:
                found = self.servo(self.arm, plan.foot[:2].copy(), plan.piece_type, yaw=grasp.yaw)
            else:
                found = self.servo(self.arm, plan.foot[:2].copy(), plan.piece_type)
        except Exception as exc:  # a failing servo must not stop the pick: go down where planned
            found = None
            self.servo_error_ = str(exc)
        self.executor.owns_motion = False  # the servo may have streamed a move
        q = self.executor.state().position
        if found is not None:
            xy, servo_yaw = found
            plan.foot, plan.surface = ws.foot(np.asarray(xy, dtype=float)[:2], plan.surface)
            forced = float(servo_yaw) if self.settings.use_servo_yaw and servo_yaw is not None else None
            try:
                plan.grasp, _, plan.q_above = self.grasps.choose(
                    plan.foot, plan.surface, plan.offset, plan.width, plan.piece_type, True, forced, self.grasps.seed(q), plan.travel_z
                )
            except ManipulationFailure:  # where the piece really stands the room is tighter: the last-resort margin, as planning allows
                plan.grasp, _, plan.q_above = self.grasps.choose(
                    plan.foot,
                    plan.surface,
                    plan.offset,
                    plan.width,
                    plan.piece_type,
                    True,
                    forced,
                    self.grasps.seed(q),
                    plan.travel_z,
                    margin_m=self.settings.tight_margin_m,
                )
        return q

    def _descend_and_close(self, plan: _PickPlan, legs: list[Leg] | None, q: np.ndarray, planned_foot: np.ndarray) -> JointState:
        """Go down and close on the piece; once more (wider, or where planned) if the first try tells how. Returns the state held."""
        ws = self.workspace
        above = ws.lift_point(plan.foot, plan.travel_z - plan.surface)
        down, plan.grasp.yaw = self.paths.down_legs(q, legs, above, ws.lift_point(plan.foot, plan.offset), plan.grasp.yaw, plan.q_above, plan.travel_z)
        for attempt in (0, 1):
            state = self.executor.run(down, q)
            self.last_grasp_ = plan.grasp
            try:
                return self._close(state, plan, planned_foot)
            except _Missed as missed:
                if attempt == 1 or missed.retry is None:
                    raise
                failure, retry = missed, missed.retry
            q = self.executor.state().position
            try:
                plan.foot, _ = ws.foot(retry[0][:2], plan.surface)
                plan.grasp, _, plan.q_above = self.grasps.choose(
                    plan.foot, plan.surface, plan.offset, plan.width, plan.piece_type, True, plan.yaw, self.grasps.seed(q), plan.travel_z, min_opening=retry[1]
                )
            except (ManipulationFailure, IKError):
                raise failure from None
            self.executor.note(f"again: {failure.detail}")
            above = ws.lift_point(plan.foot, plan.travel_z - plan.surface)
            self.executor.open_to(plan.grasp.opening)
            down, plan.grasp.yaw = self.paths.down_legs(q, None, above, ws.lift_point(plan.foot, plan.offset), plan.grasp.yaw, plan.q_above, plan.travel_z)
        raise AssertionError("unreachable: the second attempt returns or raises")

    def _close(self, state: JointState, plan: _PickPlan, planned_foot: np.ndarray) -> JointState:
        """At the bottom: close if the jaws stand as planned; the state holding the piece, else :class:`_Missed` (back up at the travel height)."""
        st = self.settings
        grasp = plan.grasp
        retry: tuple[np.ndarray, float] | None = None
        if abs(state.gripper_width - grasp.opening) > 0.003:  # the jaws are not where planned: do not close on a neighbour
            stood = state.gripper_width
            q = state.position
            self.executor.run(self.paths.up_to(plan.travel_z, q), q, tolerance_m=0.005, settle=False)
            if stood > grasp.opening:  # a finger landed on the piece itself: it is wider there than thought
                retry = (plan.foot, stood + 2 * st.open_margin_m)
            raise _Missed(f"the jaws stood {stood * 1000:.0f} mm apart, not {grasp.opening * 1000:.0f} mm", retry)
        state = self.executor.gripper("close")
        if state.gripper_width > st.min_held_width_m:
            return state
        self.executor.gripper("width", grasp.opening)
        q = self.executor.state().position
        self.executor.run(self.paths.up_to(plan.travel_z, q), q, tolerance_m=0.005, settle=False)
        if float(np.linalg.norm((plan.foot - planned_foot)[:2])) > 0.002:
            retry = (planned_foot, 0.0)  # the servo moved the grasp off the piece: go down where it was planned
        raise _Missed(f"closed on nothing (width {state.gripper_width * 1000:.1f} mm)", retry)

    def _lift(self, state: JointState, piece_type: int, offset: float) -> None:
        """Lift the held piece to the travel height, watching that it stays between the jaws."""
        lost: list[float] = []
        minimum = self.settings.min_held_width_m

        def watch(s: JointState) -> None:
            if s.gripper_width < minimum:
                lost.append(s.stamp)

        q = state.position
        state = self.executor.run(self.paths.up_to(self.workspace.travel_height(offset), q), q, settle=False, tolerance_m=0.005, watch=watch)
        if lost or state.gripper_width < minimum:
            self.held_ = None
            raise ManipulationFailure("grasp", f"the {chess.piece_name(piece_type)} slipped out while lifting")

    # -- placing --------------------------------------------------------------------------------

    def _place(self, xy_base: Point, surface_z: float | None, flexible: bool = False) -> float:
        state = self.executor.state()
        if self.held_ is None or not self._holds(state):
            self.held_ = None
            raise ManipulationFailure("dropped", f"not holding a piece (width {state.gripper_width * 1000:.1f} mm)")
        piece_type, offset, held_width = self.held_
        ws = self.workspace
        foot, surface = ws.foot(xy_base, surface_z)
        release = offset + self.settings.release_height_m
        travel_z = ws.travel_height(offset)
        q = state.position
        prefer = self.last_grasp_.angle if self.last_grasp_ is not None else None
        grasp, _, q_above = self.grasps.release_choice(foot, surface, release, held_width, piece_type, q, travel_z, prefer, flexible)
        foot = grasp.foot
        above = ws.lift_point(foot, travel_z - surface)
        lost: list[float] = []
        watch = self._drop_watch(lost)
        legs, grasp.yaw = self.paths.down_legs(q, None, above, ws.lift_point(foot, release), grasp.yaw, q_above, travel_z)
        state = self.executor.run(legs, q, watch=watch)
        if lost or state.gripper_width < self.settings.min_held_width_m:
            self.held_ = None
            if lost and lost[0] < 0.02:  # it slipped out while lifting: it is still where it stood
                raise ManipulationFailure("grasp", f"the {chess.piece_name(piece_type)} slipped out while lifting")
            raise ManipulationFailure("dropped", f"the {chess.piece_name(piece_type)} was lost on the way")
        self.executor.gripper("width", grasp.opening, until_width=held_width + 0.006)
        self.held_ = None
        self._mark_placed(ws.to_board(foot), surface, piece_type)
        self._back_off(ws.to_board(foot), surface, piece_type, grasp.yaw)
        return held_width

    def _drop_watch(self, lost: list[float]) -> typing.Callable[[JointState], None]:
        """A watch that notes, once, how far from where it was picked the hand was when the jaws lost the piece."""
        source = self.picked_at_
        minimum = self.settings.min_held_width_m

        def watch(s: JointState) -> None:
            if s.gripper_width < minimum and not lost:
                here = forward(self.arm.model, s.position)[:3, 3]
                lost.append(float(np.linalg.norm(here[:2] - source[:2])) if source is not None else math.inf)

        return watch

    def _mark_placed(self, local: np.ndarray, surface: float, piece_type: int) -> None:
        """The piece put down stands in the obstacle map where it was put (as it looked where it stood, if it was seen)."""
        if self.obstacles is None:
            return
        taken = self.taken_
        if taken is None:  # not seen when picked: a cylinder as tall as the type, a typical foot wide
            r = PLACED_RADIUS_SQUARES * self.workspace.board().square_m
            h = self.heights.height(piece_type)
            taken = Obstacle(local[:2], surface, surface + h, np.array([surface, surface + h]), np.array([r, r]))
        self.obstacles.add(taken.moved(local[:2], surface))
        self.taken_ = None
        self._touch_map()

    def _back_off(self, local: np.ndarray, surface: float, piece_type: int, yaw: float) -> None:
        """Back up until the fingertips clear the piece's top, the first centimetre slowly; the next motion climbs on.

        Slowly, so a piece that settles against a pad is not dragged up with it.
        """
        ws, st = self.workspace, self.settings
        q = self.executor.state().position
        here = forward(self.arm.model, q)[:3, 3]
        clear_z = surface + self.heights.height(piece_type) + self.hand.fingertip_below_m + 0.012
        top = ws.to_base([local[0], local[1], min(ws.travel_height(None), clear_z)])
        slow = here + ws.board().normal * 0.012
        legs = [self.paths.line(here, slow, yaw, yaw, q, st.release_speed)]
        legs.append(self.paths.line(slow, top, yaw, yaw, legs[-1].qs[-1], st.approach_speed))
        self.executor.run(legs, q, tolerance_m=0.005, settle=False)
