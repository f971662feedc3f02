"""How tall each kind of piece stands, from the shoulder depth camera, and where to grasp it.

The manipulator needs two numbers per piece type: the height of the piece
above the board (so the hand can travel above the tallest one and place a
piece without dropping it) and the height at which the fingers close on it.
Both are measured once at the start of a game, from depth, on the known
initial position: the points the shoulder camera sees above each occupied
square are the piece on it, the top of that piece is a high percentile of
their heights above the board plane, and the median over all the squares
that hold the same type is that type's height. Nothing here reads the
simulator; a type that was not seen falls back to proportions of a
tournament set scaled to the square size.

The grasp rule (:meth:`HeightTable.grasp_height`) is the same for every
family (tall Staunton, squat Lewis, ball-topped) and comes from the hand's
geometry: the fingers close at ``grasp_fraction`` (0.45) of the piece's
height, but high enough that the piece's top stays ``palm_margin_m`` under
the palm (the Panda's palm is ``palm_above_m`` = 39 mm above the grasp
point, right over the piece: a tall king grasped low would be pressed down
and tipped by it), never lower than ``min_grasp_m`` (the fingertips reach
7.2 mm below the grasp point and must not touch the board) and never closer
to the top than ``top_margin_m`` (the pads must close on the body, not on a
finial). Low on the body the pieces are widest and a push of the first
finger slides them rather than tips them; higher up, the palm passes over
taller neighbours.

Heights are metres along the board's normal, from the playing surface.
Piece types are python-chess's (``chess.PAWN`` = 1 ... ``chess.KING`` = 6).

What it holds: :class:`HeightTable` (``grasp_height``, ``to_dict`` /
``from_dict``, :meth:`~HeightTable.defaults`) and :func:`measure_heights`.

Example::

    table = measure_heights(frame, estimate, chess.Board())
    table.height(chess.KING), table.grasp_height(chess.PAWN)
"""

from __future__ import annotations

import dataclasses
import typing

import chess
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.board import BoardEstimate

__all__ = ["DEFAULT_HEIGHT_SQUARES", "HeightTable", "measure_heights", "median_heights"]

# Fallback heights in squares (a tournament set's king is about 1.9 squares tall; these are a little
# under the Staunton proportions, between the three families the simulator ships).
DEFAULT_HEIGHT_SQUARES: dict[int, float] = {
    chess.PAWN: 0.85,
    chess.KNIGHT: 1.05,
    chess.BISHOP: 1.3,
    chess.ROOK: 1.0,
    chess.QUEEN: 1.5,
    chess.KING: 1.75,
}


def _piece_type(piece_type: int | str) -> int:
    """A python-chess piece type from an int (1..6), a letter (``"K"``, ``"n"``) or a name (``"king"``)."""
    if isinstance(piece_type, (int, np.integer)) and not isinstance(piece_type, bool):
        if int(piece_type) in chess.PIECE_TYPES:
            return int(piece_type)
    elif isinstance(piece_type, str):
        text = piece_type.strip().lower()
        if text in chess.PIECE_NAMES:
            return chess.PIECE_NAMES.index(text)
        if len(text) == 1 and text in chess.PIECE_SYMBOLS:
            return chess.PIECE_SYMBOLS.index(text)
    raise ValueError(f"no piece type {piece_type!r}: expected 1..6 (chess.PAWN .. chess.KING), a letter or a name")


@dataclasses.dataclass
class HeightTable:
    """Piece type -> height above the board (m), and the grasp rule.

    ``measured`` lists the types whose height came from depth; the others are
    ``DEFAULT_HEIGHT_SQUARES`` times ``square_m``.
    """

    heights: dict[int, float]
    square_m: float = 0.05
    measured: tuple[int, ...] = ()
    grasp_fraction: float = 0.45
    min_grasp_m: float = 0.014
    top_margin_m: float = 0.012
    palm_above_m: float = 0.039
    palm_margin_m: float = 0.004

    def __post_init__(self) -> None:
        self.heights = {_piece_type(t): float(h) for t, h in self.heights.items()}
        for t, h in self.heights.items():
            if not 0.005 <= h <= 0.3:
                raise ValueError(f"height of a {chess.piece_name(t)} must be 0.005..0.3 m, got {h!r}")
        if not 0.02 <= self.square_m <= 0.1:
            raise ValueError(f"square_m must be 0.02..0.1 m, got {self.square_m!r}")
        if not 0.1 <= self.grasp_fraction <= 0.9:
            raise ValueError(f"grasp_fraction must be 0.1..0.9, got {self.grasp_fraction!r}")
        self.measured = tuple(sorted(_piece_type(t) for t in self.measured))
        for t in chess.PIECE_TYPES:  # every type has a height: unseen ones get the default
            self.heights.setdefault(t, DEFAULT_HEIGHT_SQUARES[t] * self.square_m)

    @classmethod
    def defaults(cls, square_m: float = 0.05) -> HeightTable:
        """The fallback table for a set with ``square_m`` squares (nothing measured)."""
        return cls({t: DEFAULT_HEIGHT_SQUARES[t] * square_m for t in chess.PIECE_TYPES}, square_m)

    def height(self, piece_type: int | str) -> float:
        """How tall a piece of this type stands above the board, metres."""
        return self.heights[_piece_type(piece_type)]

    def grasp_height(self, piece_type: int | str) -> float:
        """The height above the surface a piece stands on at which the fingers close on it, metres.

        ``grasp_fraction`` of its height, or higher so that its top is
        ``palm_margin_m`` under the palm; at most ``top_margin_m`` below its
        top, and at least ``min_grasp_m`` (which wins for a tiny piece).
        """
        h = self.height(piece_type)
        wanted = max(self.grasp_fraction * h, h - self.palm_above_m + self.palm_margin_m)
        return float(max(self.min_grasp_m, min(wanted, h - self.top_margin_m)))

    def tallest(self) -> float:
        """The tallest type's height (what the hand must clear when it travels over the board)."""
        return max(self.heights.values())

    def to_dict(self) -> dict[str, typing.Any]:
        """A JSON-ready dict, keyed by piece names (``"king"``); :meth:`from_dict` reads it back."""
        return {
            "heights": {chess.piece_name(t): round(h, 5) for t, h in sorted(self.heights.items())},
            "square_m": self.square_m,
            "measured": [chess.piece_name(t) for t in self.measured],
            "grasp_fraction": self.grasp_fraction,
            "min_grasp_m": self.min_grasp_m,
            "top_margin_m": self.top_margin_m,
            "palm_above_m": self.palm_above_m,
            "palm_margin_m": self.palm_margin_m,
        }

    @classmethod
    def from_dict(cls, data: typing.Mapping[str, typing.Any]) -> HeightTable:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown height-table field {unknown[0]!r}; expected {', '.join(sorted(known))}")
        if "heights" not in data:
            raise ValueError("a height table needs 'heights'")
        values = dict(data)
        values["heights"] = {_piece_type(k): float(v) for k, v in dict(data["heights"]).items()}
        values["measured"] = tuple(_piece_type(t) for t in data.get("measured", ()))
        return cls(**values)

    def __repr__(self) -> str:
        parts = ", ".join(f"{chess.piece_symbol(t).upper()} {h * 1000:.0f}{'' if t in self.measured else '?'}" for t, h in sorted(self.heights.items()))
        return f"<HeightTable mm: {parts}>"


def measure_heights(
    frame: RGBDFrame,
    estimate: BoardEstimate,
    board: chess.BaseBoard,
    *,
    percentile: float = 99.0,
    core_fraction: float = 0.8,
    min_height_m: float = 0.006,
    max_height_m: float = 0.25,
    min_points: int = 15,
) -> HeightTable:
    """Each piece type's height from one shoulder depth frame of a known position (the initial one).

    For every occupied square of ``board``, the points of ``frame`` above the
    middle ``core_fraction`` of the square (so a neighbour's foot does not
    count) and between ``min_height_m`` (above the sensor noise on the board)
    and ``max_height_m`` give the piece's top as their ``percentile``; the
    median per type is its height. Squares with fewer than ``min_points``
    points (hidden, or the arm is in the way) are skipped; a type with no
    usable square keeps the default. Take the frame with the arm out of the
    view (parked).
    """
    if not estimate.found:
        raise ValueError(f"measure_heights needs a located board, not {estimate.status} ({estimate.reason})")
    s = float(estimate.square_m)
    local = estimate.to_board(frame.point_cloud())
    half = 0.5 * core_fraction * s
    keep = (local[:, 2] > min_height_m) & (local[:, 2] < max_height_m) & (np.abs(local[:, 0]) < 4 * s) & (np.abs(local[:, 1]) < 4 * s)
    local = local[keep]
    file = np.floor(local[:, 0] / s + 4.0).astype(int)
    rank = np.floor(local[:, 1] / s + 4.0).astype(int)
    off_x = local[:, 0] - (file - 3.5) * s
    off_y = local[:, 1] - (rank - 3.5) * s
    core = (np.abs(off_x) < half) & (np.abs(off_y) < half)
    square = np.where(core, rank * 8 + file, -1)
    tops: dict[int, list[float]] = {}
    for sq, piece in board.piece_map().items():
        z = local[square == sq, 2]
        if len(z) >= min_points:
            tops.setdefault(piece.piece_type, []).append(float(np.percentile(z, percentile)))
    heights = {t: float(np.median(v)) for t, v in tops.items()}
    return HeightTable(heights, s, measured=tuple(heights))


def median_heights(tables: typing.Sequence[HeightTable]) -> HeightTable:
    """Per type, the median of several frames' measured heights (depth noise moves one frame's by millimetres).

    A type measured in none of them keeps the default; all tables must share one square size.
    """
    if not tables:
        raise ValueError("median_heights needs at least one table")
    square = tables[0].square_m
    measured = sorted({t for table in tables for t in table.measured})
    heights = {t: float(np.median([table.heights[t] for table in tables if t in table.measured])) for t in measured}
    return HeightTable(heights, square, measured=tuple(measured))
