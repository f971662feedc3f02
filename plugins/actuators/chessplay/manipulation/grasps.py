"""Where and how the jaws close on a piece, or let it go: the closing axis, the opening and the grasp height.

The hand comes straight down (``top_down``); the fingers close at
:meth:`HeightTable.grasp_height` above the piece's foot (high enough that
the palm, 39 mm above the grasp point, passes over the piece's own top). The
closing axis is chosen per grasp, in this order, the first that keeps the
hand clear of the neighbours by ``hand_margin_m`` and that the arm reaches:
across the files (a chess piece faces along the files and is
mirror-symmetric across them, so the jaws centre it on its foot), along
them, the diagonals, then 15- and 7.5-degree steps. A knight is gripped
across its narrow side (seen from depth, else across the files), or within
30 degrees of it, or along its length, never obliquely in between: its sides
are not opposed there, and squeezed it turns in the jaws about the closing
axis (:data:`KNIGHT_OFFSETS`). A place keeps the angle the piece was grasped
at if it can (so the piece keeps facing the way it did).

Before the fingers go down they open only a little wider than the piece (its
width, from the first grasp of that type across that axis or a default
(:class:`PieceWidths`), and what depth shows of it above the fingertips,
plus ``open_margin_m`` each side), never fully: fully open they would land
on the neighbours. When no axis fits, the grasp moves up the piece (in
quarters of the way to ``top_margin_m`` under its top; a pawn not onto its
ball) and the search is repeated. The grasp height decides the place too
(the palm must pass over the neighbours at the target, and the piece is let
go at the height it is held at), so a transfer takes the lowest grasp that
suits both ends (:meth:`GraspPlanner.plan_pick`). When nothing clears by
``hand_margin_m`` at any height, a grasp or place that clears by
``tight_margin_m`` (slightly negative: the hulls are wider than the pieces)
is the last resort. A captured piece need not stand exactly on its slot:
when the hand does not fit there between the pieces already in the
graveyard, it is put down up to 0.45 squares away, where it does
(:meth:`GraspPlanner.release_choice`).
"""

from __future__ import annotations

import dataclasses
import math
import typing

import chess
import numpy as np

from groundling.plugins.actuators.chessplay.manipulation.hand import hand_clearance
from groundling.plugins.actuators.chessplay.manipulation.obstacles import Obstacle
from groundling.plugins.actuators.chessplay.manipulation.outcomes import ManipulationFailure
from groundling.plugins.actuators.chessplay.manipulation.workspace import Workspace, wrap
from groundling.robot.kinematics import IKError, forward, top_down

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["KNIGHT_OFFSETS", "PLACED_RADIUS_SQUARES", "SELF_RADIUS_SQUARES", "Grasp", "GraspPlanner", "PieceWidths"]

# Default widths of the pieces where the fingers close, in squares (what the gripper will meet; the first grasp
# of each type learns the real one). The widest of the three shipped families, across their files or ranks.
_WIDTH_SQUARES = {chess.PAWN: 0.46, chess.KNIGHT: 0.70, chess.BISHOP: 0.57, chess.ROOK: 0.60, chess.QUEEN: 0.61, chess.KING: 0.64}
_STROKE_RESERVE_M = 0.005  # the jaws never open to their stop: a gripper at its end stop cannot open any wider to free a finger
_DIAGONAL_WIDENING = 0.32  # a square-cut piece (Lewis) is this much wider across its corners
SELF_RADIUS_SQUARES = 0.45  # the piece being picked: depth points this close to its centre are itself
PLACED_RADIUS_SQUARES = 0.36  # what a placed piece adds to the obstacle map
_AXIS_GROUPS = ((0.0, 90.0), (45.0, 135.0), (30.0, 60.0, 120.0, 150.0), (15.0, 75.0, 105.0, 165.0), tuple(7.5 + 15.0 * k for k in range(12)))
# A knight is gripped across its narrow side or near it (within 30 degrees), or along its length as the last
# resort; never obliquely in between. Its sides are not opposed there: the jaws squeeze it like a bar of soap,
# it turns about the closing axis while held (tilts by 20-70 degrees, seen in simulation) and is set down on
# the edge of its foot, a square off, or carried away in the fingers.
KNIGHT_OFFSETS = ((0.0,), (-10.0, 10.0), (-20.0, 20.0), (-25.0, 25.0), (-30.0, 30.0), (90.0,))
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


@dataclasses.dataclass
class Grasp:
    """A chosen grasp or release: where, how turned, how wide open, and the joints there and above."""

    foot: np.ndarray  # base frame
    surface: float  # board frame height of the surface the piece stands on
    angle: float  # closing axis, board frame
    yaw: float  # tool yaw, base frame (top_down(yaw))
    opening: float
    grasp_z_offset: float  # grasp point above the foot
    clearance: float  # horizontal gap to the nearest obstacle (m)


def axis_class(angle: float) -> int | None:
    """0 across the files, 1 along them, None for an angle in between (widths are learned per class)."""
    degrees = math.degrees(angle) % 180.0
    if min(degrees, 180.0 - degrees) < 10.0:
        return 0
    return 1 if abs(degrees - 90.0) < 10.0 else None


class PieceWidths:
    """How wide each piece type is where the jaws close, per axis class: learned from the grasps made, else defaults.

    ``seen[(piece_type, axis_class)]`` holds the jaws' widths met (they read
    about 2 mm more than the piece where they first touch it).
    """

    def __init__(self) -> None:
        self.seen: dict[tuple[int, int], list[float]] = {}

    def _learned(self, piece_type: int, angle: float) -> list[float] | None:
        axis = axis_class(angle)
        return None if axis is None else self.seen.get((piece_type, axis))

    def learn(self, piece_type: int, angle: float, width: float) -> None:
        """Keep the width the jaws stopped at, when they closed across or along the files."""
        axis = axis_class(angle)
        if axis is not None:
            self.seen.setdefault((piece_type, axis), []).append(width)

    def width(self, piece_type: int, square_m: float, angle: float | None = None) -> float:
        """The piece's width where the jaws close on it: as met before across the same axis, else the default."""
        seen = self._learned(piece_type, angle) if angle is not None else None
        if seen:
            return float(np.median(seen)) - 0.002
        return _WIDTH_SQUARES.get(piece_type, 0.7) * square_m

    def elongated_width(self, piece_type: int, square_m: float, narrow: float, angle: float) -> float:
        """How wide an elongated piece (a knight) is where the jaws close at ``angle``, its narrow side at ``narrow``.

        Across the narrow side and along the length as met before (or the
        defaults); in between, a rectangle's width turned by the difference.
        """
        learned_n = self._learned(piece_type, narrow)
        learned_l = self._learned(piece_type, narrow + math.pi / 2)
        w_n = float(np.median(learned_n)) - 0.002 if learned_n else _KNIGHT_NARROW_SQUARES * square_m
        w_l = float(np.median(learned_l)) - 0.002 if learned_l else _KNIGHT_LONG_SQUARES * square_m
        turn = abs(wrap(2 * (angle - narrow))) / 2  # 0..pi/2
        if turn > math.radians(60):
            return w_l
        return w_n * math.cos(turn) + w_l * math.sin(turn)


@dataclasses.dataclass
class _Target:
    """What a grasp or release is chosen for: the piece's foot, and the height and width the jaws close at."""

    foot: np.ndarray
    surface: float
    offset: float  # the grasp point above the foot
    width: float  # a release: the held piece's width
    piece_type: int
    grasping: bool  # a grasp (the piece is no obstacle; the jaws open open_margin_m each side), else a release
    travel_z: float

    @property
    def grasp_z(self) -> float:
        return self.surface + self.offset


class GraspPlanner:
    """Chooses grasps and releases that clear the neighbours (:class:`Workspace`'s obstacle map) and that the arm reaches.

    ``note(text)`` records each choice in the manipulator's trace.
    """

    def __init__(self, arm: Arm, workspace: Workspace, widths: PieceWidths, note: typing.Callable[[str], None]) -> None:
        self.arm = arm
        self.ws = workspace
        self.widths = widths
        self.note = note
        self._gaps: dict[tuple[float, ...], float] = {}  # hand clearances worked out for the current pick and place

    def forget(self) -> None:
        """Drop the clearances worked out so far (the obstacle map changed, or a new pick begins)."""
        self._gaps.clear()

    def seed(self, q: np.ndarray) -> np.ndarray:
        """The IK seed for a grasp: the joints now if the hand points down, else the ready pose (from parking)."""
        return q if forward(self.arm.model, q)[2, 2] < -0.99 else np.asarray(self.arm.model.rest, dtype=float)

    # -- the closing axis --------------------------------------------------------------------

    def _neighbours(self, local: np.ndarray, grasping: bool) -> tuple[list[Obstacle], Obstacle | None]:
        """The obstacles around a board-frame point, and (grasping) the piece itself as depth shows it."""
        obstacles = self.ws.obstacles
        if obstacles is None:
            return [], None
        s = self.ws.board().square_m
        near = obstacles.near(local[:2], 0.2, SELF_RADIUS_SQUARES * s if grasping else 0.0)
        itself = obstacles.near(local[:2], SELF_RADIUS_SQUARES * s) if grasping else []
        if not itself:
            return near, None
        return near, min(itself, key=lambda o: float(np.linalg.norm(o.xy - local[:2])))

    def _axis_groups(self, local: np.ndarray, yaw: float | None, prefer: float | None) -> tuple[tuple[float, ...], ...]:
        """The closing axes (degrees to the files) to try, group by group, for a piece that is not elongated."""
        s = self.ws.board().square_m
        groups: tuple[tuple[float, ...], ...]
        if yaw is not None:
            angle = ((yaw - self.ws.board_yaw() - math.pi / 2 + math.pi / 2) % math.pi) - math.pi / 2
            groups = ((math.degrees(angle),),)
        elif self.ws.obstacles is None:
            # Nothing known about the neighbours: on the back ranks close along the files (the board's edge is
            # behind), elsewhere across them (a neighbouring pawn is lower than the palm).
            rank = math.floor(local[1] / s + 4.0)
            first = (90.0, 0.0) if rank in (0, 7) or abs(local[0]) > 4 * s else (0.0, 90.0)
            groups = (first, *_AXIS_GROUPS[1:])
        else:
            groups = ((0.0,), (90.0,), *_AXIS_GROUPS[1:])
        if prefer is not None and yaw is None:
            groups = ((math.degrees(prefer) % 180.0,), *groups)
        return groups

    def _opening(self, t: _Target, angle: float, knight_narrow: float | None, itself: Obstacle | None, local: np.ndarray, min_opening: float) -> float:
        """How wide the jaws open for closing along ``angle``: the piece's width there and what depth shows of it."""
        st = self.ws.settings
        s = self.ws.board().square_m
        side = st.open_margin_m if t.grasping else st.release_margin_m
        if not t.grasping:
            wide = t.width + 2 * side
        else:
            if knight_narrow is not None:
                wide = self.widths.elongated_width(t.piece_type, s, knight_narrow, angle) + 2 * side
            else:
                widen = 1.0 + _DIAGONAL_WIDENING * abs(math.sin(2 * angle))
                wide = self.widths.width(t.piece_type, s, angle) * widen + 2 * side
            if itself is not None:  # what depth shows of it above the fingertips, from the grasp point
                reach = itself.reach_along(local[:2], angle, t.grasp_z - self.ws.hand.fingertip_below_m)
                wide = max(wide, 2 * reach + side)
        return min(st.max_grasp_width_m, self.ws.hand.stroke_m - _STROKE_RESERVE_M, max(wide, min_opening))

    def _gap(self, near: list[Obstacle], local: np.ndarray, angle: float, opening: float, grasp_z: float) -> float:
        key = (round(float(local[0]), 5), round(float(local[1]), 5), round(angle, 5), round(opening, 5), round(grasp_z, 5), len(near))
        if key not in self._gaps:  # the same gap comes up again with another margin or height check
            self._gaps[key] = hand_clearance(near, local[:2], self.ws.hand.boxes(opening), angle, grasp_z)
        return self._gaps[key]

    def choose(
        self,
        foot: np.ndarray,
        surface: float,
        offset: float,
        width: float,
        piece_type: int,
        exclude_self: bool,
        yaw: float | None,
        q_seed: np.ndarray,
        travel_z: float,
        prefer: float | None = None,
        min_opening: float = 0.0,
        margin_m: float | None = None,
    ) -> tuple[Grasp, np.ndarray, np.ndarray]:
        """The closing axis (and opening) that clears the neighbours and that the arm reaches; its joints there and above.

        ``exclude_self``: a grasp (the piece at ``foot`` is not an obstacle,
        the fingers open ``open_margin_m`` each side of it); otherwise a
        release (they open ``release_margin_m`` each side of the held piece).
        The closing axes are tried in a fixed order, the first that clears
        the neighbours by ``hand_margin_m`` and is reachable wins: ``prefer``
        (a release keeps the angle the piece was grasped at), then across the
        files, then along them, then the diagonals and the 15-degree steps
        between, each group best gap first. An elongated piece (a knight) is
        tried first across its narrow side, with half the usual margin to its
        neighbours. When grasping, the jaws open wide enough for what depth
        shows of the piece above the fingertips too (a Lewis bishop's
        crozier, a king's cross), and at least ``min_opening`` (a second try
        after a finger landed on the piece). ``margin_m`` replaces
        ``hand_margin_m`` (the last resort: ``tight_margin_m``). ``yaw``
        forces the tool yaw: the gap then only ranks, it does not refuse.
        """
        t = _Target(foot, surface, offset, width, int(piece_type), exclude_self, travel_z)
        local = self.ws.to_board(foot)
        near, itself = self._neighbours(local, exclude_self)
        narrow = math.degrees(itself.minor_angle) % 180.0 if itself is not None and itself.elongation > 1.25 else None
        groups = self._axis_groups(local, yaw, prefer)
        base_margin = self.ws.settings.hand_margin_m if margin_m is None else margin_m
        margins = [base_margin] * len(groups)
        knight_narrow: float | None = None
        if exclude_self and yaw is None and piece_type == chess.KNIGHT:  # see KNIGHT_OFFSETS
            n0 = narrow if narrow is not None else 0.0  # a knight stands facing along the files
            knight_narrow = math.radians(n0)
            groups = tuple(tuple((n0 + d) % 180.0 for d in offsets) for offsets in KNIGHT_OFFSETS)
            margins = [min(base_margin, base_margin / 2)] * len(groups)
        elif narrow is not None and yaw is None:  # elongated from above: close across its narrow side if the hand fits
            groups = ((narrow,), *groups)
            margins = [min(base_margin, base_margin / 2), *margins]
        tried: list[float] = []
        for group, margin in zip(groups, margins):
            scored = []
            for degrees in group:
                angle = math.radians(degrees)
                opening = self._opening(t, angle, knight_narrow, itself if exclude_self else None, local, min_opening)
                scored.append((self._gap(near, local, angle, opening, t.grasp_z), angle, opening))
            scored.sort(key=lambda item: -item[0])
            for gap, angle, opening in scored:
                tried.append(gap)
                if gap < margin and yaw is None:
                    continue
                joints = self.reach(foot, offset, travel_z - surface, self.ws.yaw_for(angle), q_seed)
                if joints is None:
                    continue
                q_grasp, q_above, tool_yaw = joints
                self.note(
                    f"{'grasp' if exclude_self else 'release'} {chess.piece_name(piece_type)}: closing at {math.degrees(angle):.0f} deg "
                    f"to the files, open {opening * 1000:.0f} mm, gap {gap * 1000:.1f} mm, {len(near)} neighbours"
                )
                return Grasp(foot, surface, angle, tool_yaw, opening, offset, gap), q_grasp, q_above
        best = max(tried) if tried else math.nan
        raise ManipulationFailure(
            "unreachable",
            f"no grasp of the {chess.piece_name(piece_type)} at {np.round(foot, 3).tolist()} "
            f"clears its neighbours and is reachable (best gap {best * 1000:.1f} mm)",
        )

    def reach(self, foot: np.ndarray, offset: float, above_offset: float, yaw: float, q_seed: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Joints at the grasp point and above it for ``yaw`` or its half-turn twin (the one nearer the seed)."""
        best: tuple[float, np.ndarray, np.ndarray, float] | None = None
        grasp = self.ws.lift_point(foot, offset)
        above = self.ws.lift_point(foot, above_offset)
        for candidate in (yaw, yaw + math.pi):
            candidate = wrap(candidate)
            try:
                q_above = self.arm.solve(above, top_down(candidate), q_seed)
                q_grasp = self.arm.solve(grasp, top_down(candidate), q_above)
            except IKError:
                continue
            cost = float(np.max(np.abs(q_above - q_seed)))
            if best is None or cost < best[0]:
                best = (cost, q_grasp, q_above, candidate)
        return None if best is None else best[1:]

    # -- whole picks and places ----------------------------------------------------------------

    def can_release(self, dst: tuple[np.ndarray, float], offset: float, grasp: Grasp, piece_type: int, q: np.ndarray) -> bool:
        """Whether a piece held as ``grasp`` (``offset`` above its foot) could be let go at ``dst`` (foot, surface).

        The grasp height decides the place too: the palm passes over the
        neighbours at the target only if the piece is held high enough.
        """
        st = self.ws.settings
        foot, surface = dst
        width = max(0.005, grasp.opening - 2 * st.open_margin_m)
        for margin in (st.hand_margin_m, st.tight_margin_m):
            try:
                self.choose(
                    foot,
                    surface,
                    offset + st.release_height_m,
                    width,
                    piece_type,
                    False,
                    None,
                    self.seed(q),
                    self.ws.travel_height(offset),
                    grasp.angle,
                    margin_m=margin,
                )
            except (ManipulationFailure, IKError):
                continue
            return True
        return False

    def plan_pick(
        self,
        foot: np.ndarray,
        surface: float,
        piece_type: int,
        yaw: float | None,
        q: np.ndarray,
        dst: tuple[np.ndarray, float] | None,
        margins: tuple[float, ...] | None = None,
    ) -> tuple[Grasp, np.ndarray, float]:
        """The grasp of the piece at ``foot``, the joints above it and the grasp height; the lowest that suits the place too.

        No room for the hand, here or where the piece goes (``dst``): grasp
        higher, where the palm and fingers clear more. The lowest height that
        suits both ends wins; failing that, the lowest that suits the pick.
        The last resort accepts the tight margin (see ManipulationSettings).
        """
        st = self.ws.settings
        heights = self.ws.heights
        offset = heights.grasp_height(piece_type)
        width = self.widths.width(piece_type, self.ws.board().square_m)
        travel_z = self.ws.travel_height(None)
        h = heights.height(piece_type)
        highest = max(offset, min(h - heights.top_margin_m, _HIGHEST_GRASP_FRACTION.get(piece_type, 1.0) * h))
        first: tuple[Grasp, np.ndarray, float] | None = None
        steps = _RAISE_STEPS if highest - offset >= 0.004 else (0.0,)
        margins = margins or (st.hand_margin_m, st.tight_margin_m)
        for margin in margins:
            for raise_by in steps:
                offset_now = offset + raise_by * (highest - offset)
                try:
                    grasp, _, q_above = self.choose(foot, surface, offset_now, width, piece_type, True, yaw, self.seed(q), travel_z, margin_m=margin)
                except ManipulationFailure:
                    if raise_by == steps[-1] and first is None and margin == margins[-1]:
                        raise
                    continue
                first = first or (grasp, q_above, offset_now)
                if dst is None or self.can_release(dst, offset_now, grasp, piece_type, q):
                    return grasp, q_above, offset_now
            if first is not None:
                break
        assert first is not None  # the last failure above raised otherwise
        self.note(f"no grasp height suits the place too: grasping {first[2] * 1000:.0f} mm up")
        return first

    def release_choice(
        self,
        foot: np.ndarray,
        surface: float,
        release: float,
        held_width: float,
        piece_type: int,
        q: np.ndarray,
        travel_z: float,
        prefer: float | None,
        flexible: bool,
    ) -> tuple[Grasp, np.ndarray, np.ndarray]:
        """Where and how to let go: at ``foot``, or (``flexible``, off the board) the nearest spot around it the hand fits."""

        def at(point: np.ndarray, prefer_angle: float | None, margin: float | None = None) -> tuple[Grasp, np.ndarray, np.ndarray]:
            return self.choose(point, surface, release, held_width, piece_type, False, None, self.seed(q), travel_z, prefer_angle, margin_m=margin)

        try:
            return at(foot, prefer)
        except ManipulationFailure:
            if not flexible:
                return at(foot, prefer, self.ws.settings.tight_margin_m)
        s = self.ws.board().square_m
        local = self.ws.to_board(foot)
        for radius in (0.15 * s, 0.3 * s, 0.45 * s):
            for k in range(8):
                a = (k + 0.5 * (radius > 0.2 * s)) * math.pi / 4
                spot = local + np.array([radius * math.cos(a), radius * math.sin(a), 0.0])
                if self.ws.obstacles is not None and self.ws.obstacles.near(spot[:2], 0.8 * s):
                    continue  # too close to a piece already there
                try:
                    return at(self.ws.to_base(spot), prefer)
                except ManipulationFailure:
                    continue
        return at(foot, None)
