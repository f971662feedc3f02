"""The chess perception plugin's public contract: its belief types, their blackboard keys, the square colours.

Any plugin may import this module (the chess player does); nothing in it
looks at a frame. The behaviours of :mod:`.behaviours` write these beliefs:

==============================  =====================  ==========================================
key                             type                   written by
==============================  =====================  ==========================================
``/beliefs/chess/board``        :class:`BoardBelief`   ``chess.find_board``, ``chess.occupancy``
``/beliefs/chess/pieces``       :class:`PiecesBelief`  ``chess.pieces``
``/beliefs/chess/occupancy``    :class:`OccupancyBelief` ``chess.pieces``, ``chess.occupancy``
``/beliefs/chess/move``         :class:`MoveBelief`    ``chess.moves``
==============================  =====================  ==========================================

and read two inputs a player writes: ``/chess/position`` (the game so far, a
FEN) and ``/chess/expected`` (the placement the player expects to see, a FEN
placement field). Squares are numbered as in python-chess (a1 = 0 ... h8 = 63)
and coloured :data:`EMPTY`, :data:`WHITE` or :data:`BLACK`.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import chess
import numpy as np

from groundling.beliefs import Belief, register

if typing.TYPE_CHECKING:
    from groundling.plugins.perception.chess.board import BoardEstimate
    from groundling.plugins.perception.chess.heights import HeightTable

__all__ = [
    "BLACK",
    "BOARD",
    "EMPTY",
    "EXPECTED",
    "MOVE",
    "OCCUPANCY",
    "PIECES",
    "POSITION",
    "WHITE",
    "BoardBelief",
    "MoveBelief",
    "OccupancyBelief",
    "PiecesBelief",
    "occupancy_of",
    "placement_of",
]

BOARD = "/beliefs/chess/board"
PIECES = "/beliefs/chess/pieces"
OCCUPANCY = "/beliefs/chess/occupancy"
MOVE = "/beliefs/chess/move"
POSITION = "/chess/position"  # str: the game so far as a FEN (written by the player)
EXPECTED = "/chess/expected"  # str: the placement the player expects to see (FEN placement field)

EMPTY, WHITE, BLACK = 0, 1, 2


def occupancy_of(board: chess.BaseBoard | str) -> np.ndarray:
    """The 64 squares' colours of a position (a board, a FEN or a FEN placement field), a1 first, int8."""
    if isinstance(board, str):
        board = chess.Board(board) if " " in board.strip() else chess.BaseBoard(board.strip())
    out = np.zeros(64, dtype=np.int8)
    for square in chess.SquareSet(board.occupied_co[chess.WHITE]):
        out[square] = WHITE
    for square in chess.SquareSet(board.occupied_co[chess.BLACK]):
        out[square] = BLACK
    return out


def placement_of(squares: np.ndarray) -> str:
    """The FEN placement field of 64 colours: ``P`` for a white piece, ``p`` for a black one."""
    board = chess.BaseBoard(None)
    for index in np.flatnonzero(squares):
        board.set_piece_at(int(index), chess.Piece(chess.PAWN, chess.WHITE if squares[index] == WHITE else chess.BLACK))
    return board.board_fen()


@register
@dataclasses.dataclass(frozen=True)
class BoardBelief(Belief):
    """Where the board is: its frame in the robot's base frame (4 x 4, metres) and the side of a square.

    ``status`` is ``"found"``, ``"not_found"`` or ``"cannot_tell"`` (``reason``
    says why); ``T_base_board`` is the identity when not found. The board
    frame has its origin at the centre of the playing surface, x towards file
    h, y towards rank 8, z up.
    """

    KIND = "chess.board"
    VERSION = 2  # 2: the fit's quality (corners, residual_m)

    status: str
    stamp: float
    T_base_board: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))
    square_m: float = 0.0
    reason: str = ""
    camera: str = "shoulder"
    corners: int = 0  # inner corners that fit the board model (of 49)
    residual_m: float | None = None  # their rms distance (m); None when none fit (JSON has no NaN)

    def __post_init__(self) -> None:
        if np.shape(self.T_base_board) != (4, 4):
            raise ValueError("T_base_board must be a 4 x 4 matrix")

    @property
    def found(self) -> bool:
        return self.status == "found"

    def square_centre(self, square: int | str) -> np.ndarray:
        """The centre of a square on the playing surface, base frame (3,)."""
        index = chess.parse_square(square) if isinstance(square, str) else int(square)
        f, r = chess.square_file(index), chess.square_rank(index)
        local = np.array([(f - 3.5) * self.square_m, (r - 3.5) * self.square_m, 0.0])
        return np.asarray(self.T_base_board[:3, :3] @ local + self.T_base_board[:3, 3], dtype=float)

    def estimate(self) -> BoardEstimate:
        """The perception module's geometry object for this belief (what a manipulator or a servo takes)."""
        from groundling.plugins.perception.chess.board import BoardEstimate

        T = np.array(self.T_base_board, dtype=float) if self.found else None
        return BoardEstimate(
            self.status,
            self.reason,
            T,
            self.square_m,
            corners=self.corners,
            residual_m=math.nan if self.residual_m is None else self.residual_m,
            stamp=self.stamp,
        )

    @classmethod
    def of(cls, estimate: BoardEstimate, camera: str = "shoulder") -> BoardBelief:
        """The belief of a board estimate."""
        T = estimate.T_base_board if estimate.found and estimate.T_base_board is not None else np.eye(4)
        return cls(
            estimate.status,
            estimate.stamp,
            np.array(T, dtype=float),
            float(estimate.square_m),
            estimate.reason,
            camera,
            int(estimate.corners),
            None if math.isnan(estimate.residual_m) else float(estimate.residual_m),
        )


@register
@dataclasses.dataclass(frozen=True)
class PiecesBelief(Belief):
    """The set, learned from the initial position: each side's colour and each piece type's height.

    ``colours``: the Lab medians (2 x 3, OpenCV's 8-bit scaling), white's
    first. ``heights``: piece name (``"pawn"`` ... ``"king"``) -> height
    above the board (m); ``measured`` names the types seen in depth (the
    others are a tournament set's proportions of ``square_m``).
    """

    KIND = "chess.pieces"
    VERSION = 1

    stamp: float
    square_m: float
    heights: dict[str, float]
    measured: tuple[str, ...] = ()
    colours: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 3)))

    def height_table(self) -> HeightTable:
        """The heights as the manipulator's table (with its grasp rule)."""
        from groundling.plugins.perception.chess.heights import HeightTable

        return HeightTable(dict(self.heights), self.square_m, tuple(chess.PIECE_NAMES.index(n) for n in self.measured))

    @classmethod
    def of(cls, table: HeightTable, stamp: float, colours: np.ndarray) -> PiecesBelief:
        return cls(
            stamp,
            float(table.square_m),
            {chess.piece_name(t): float(h) for t, h in sorted(table.heights.items())},
            tuple(chess.piece_name(t) for t in table.measured),
            np.asarray(colours, dtype=float),
        )


@register
@dataclasses.dataclass(frozen=True)
class OccupancyBelief(Belief):
    """Which squares hold a white or a black piece, with a confidence (0..1) each.

    ``status``: ``"ok"``; ``"paused"`` (a hand or the arm over the board:
    ``squares`` are the last state seen, ``fresh`` is False); ``"not_found"``
    or ``"cannot_tell"`` (the board). ``settled`` says the state was seen in
    enough looks in a row (or matched what was expected at once).
    """

    KIND = "chess.occupancy"
    VERSION = 1

    status: str
    stamp: float
    squares: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64, np.int8), metadata={"dtype": np.int8})
    confidence: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64))
    reason: str = ""
    fresh: bool = True
    settled: bool = False

    def __post_init__(self) -> None:
        if np.shape(self.squares) != (64,) or not np.isin(self.squares, (EMPTY, WHITE, BLACK)).all():
            raise ValueError("squares must be 64 values of EMPTY (0), WHITE (1) or BLACK (2), a1 first")
        if np.shape(self.confidence) != (64,):
            raise ValueError("confidence must hold 64 numbers")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def placement(self) -> str:
        """The FEN placement field (``P``/``p`` for white/black: types are not perceived here)."""
        return placement_of(self.squares)

    def shows(self, position: chess.BaseBoard | str) -> bool:
        """Is this a fresh, good view of ``position``'s colours on all 64 squares?"""
        return self.ok and bool(np.array_equal(self.squares, occupancy_of(position)))

    def differing(self, position: chess.BaseBoard | str) -> list[str]:
        """The names of the squares whose colour is not ``position``'s."""
        return [chess.square_name(int(s)) for s in np.flatnonzero(self.squares != occupancy_of(position))]


@register
@dataclasses.dataclass(frozen=True)
class MoveBelief(Belief):
    """The move that turned ``position`` (a FEN) into the occupancy seen.

    ``verdict``: ``move`` (``move`` is its UCI), ``none``, ``ambiguous``
    (``candidates`` fit), ``illegal`` (one piece of the side to move went
    where it may not) or ``cannot_tell``; ``seen`` says in words what changed.
    ``astray``: squares of the *other* side's pieces that are not where the
    game says, left out so the move could be told (a piece that fell over).
    """

    KIND = "chess.move"
    VERSION = 1

    verdict: str
    position: str
    stamp: float
    move: str = ""
    candidates: tuple[str, ...] = ()
    seen: str = ""
    astray: tuple[int, ...] = ()

    @property
    def ok(self) -> bool:
        return self.verdict == "move"

    def chess_move(self) -> chess.Move | None:
        return chess.Move.from_uci(self.move) if self.move else None
