"""Is each piece a move put down standing on its square? A check from shoulder depth.

Occupancy (which squares hold a piece of which colour) does not see a piece
set down 25 mm off centre, leaning into the next square, nor one that fell
over where it stood: both still make their square "occupied". The obstacle
map the manipulator keeps from depth (:class:`~.manipulation.ObstacleMap`)
does: each standing thing is found as a body of revolution with an axis and
a top. A piece whose axis is more than ``off_centre_fraction`` of a square
from the centre is *off centre*: the robot can pick it up from where it is and
put it down again. One whose top is below ``fallen_fraction`` of its type's
height (from the game's height table) has *fallen*: a lying piece is no
grasp for a top-down parallel gripper, so a person is asked.

What it holds: :class:`PlacementProblem` and :func:`check_placements`.
"""

from __future__ import annotations

import dataclasses
import typing

import chess
import numpy as np

if typing.TYPE_CHECKING:
    from groundling.plugins.perception.chess.board import BoardEstimate

__all__ = ["PlacementProblem", "check_placements", "placed_squares"]


@dataclasses.dataclass(frozen=True)
class PlacementProblem:
    """A piece not standing where the move put it: ``kind`` is ``off_centre`` or ``fallen``.

    ``seen_base`` is where its axis is seen (base frame, on the board's
    surface), ``offset_m`` how far that is from the square's centre, and
    ``height_m`` how tall it stands.
    """

    square: int
    piece_type: int
    kind: str
    offset_m: float
    height_m: float
    seen_base: np.ndarray

    def __str__(self) -> str:
        name = f"{chess.piece_name(self.piece_type)} on {chess.square_name(self.square)}"
        if self.kind == "fallen":
            return f"{name} fell over ({self.height_m * 1000:.0f} mm tall)"
        return f"{name} stands {self.offset_m * 1000:.0f} mm off centre"


class _Obstacles(typing.Protocol):
    def near(self, xy_board: np.ndarray, radius: float, exclude_radius: float = 0.0) -> list[typing.Any]: ...


def placed_squares(before: chess.BaseBoard, after: chess.BaseBoard) -> dict[int, int]:
    """The squares a move put a piece on (the target, a castling rook's square), with the type now there."""
    out = {}
    for square, piece in after.piece_map().items():
        if before.piece_at(square) != piece:
            out[square] = piece.piece_type
    return out


def check_placements(
    obstacles: _Obstacles,
    estimate: BoardEstimate,
    placed: typing.Mapping[int, int],
    height_of: typing.Callable[[int], float],
    *,
    off_centre_fraction: float = 0.3,
    fallen_fraction: float = 0.6,
) -> list[PlacementProblem]:
    """The pieces of ``placed`` (square -> type) that do not stand on their square's centre.

    A square where the map shows nothing within three quarters of a square
    is left alone: occupancy, which saw a piece there, is the better witness
    of that, and a map that misses a piece gives nothing to correct by.
    """
    s = estimate.square_m
    problems = []
    for square, piece_type in sorted(placed.items()):
        centre = estimate.to_board(estimate.square_centre(square)[None])[0]
        near = obstacles.near(centre[:2], 0.75 * s)
        if not near:
            continue
        found = min(near, key=lambda o: float(np.linalg.norm(np.asarray(o.xy)[:2] - centre[:2])))
        offset = float(np.linalg.norm(np.asarray(found.xy)[:2] - centre[:2]))
        height = float(found.top_z - found.base_z)
        seen = estimate.to_base(np.array([[found.xy[0], found.xy[1], 0.0]]))[0]
        if height < fallen_fraction * height_of(piece_type):
            problems.append(PlacementProblem(square, piece_type, "fallen", offset, height, seen))
        elif offset > off_centre_fraction * s:
            problems.append(PlacementProblem(square, piece_type, "off_centre", offset, height, seen))
    return problems
