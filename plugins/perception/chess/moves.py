"""Which move the opponent made, from the board seen before and after it.

Perception reports, per square, only whether it is empty or holds a white or a
black piece (:data:`EMPTY`, :data:`WHITE`, :data:`BLACK`); piece types are known
from the game so far. A move is inferred by playing every legal move (python-
chess) on the previous position and keeping those whose colour occupancy
matches what is seen. That covers every kind of move the same way — normal
moves, captures (the target changes colour), castling (four squares change),
en passant (the captured pawn's square empties although nothing moved onto
it) and promotion (a pawn's square empties and the last rank fills).

Some things colours alone cannot tell: the four promotions of one pawn move
look the same, and are told apart by the recognised type of the new piece
when one is given (``types``), else reported as ``ambiguous``. A change that no
legal move explains is ``illegal`` when it looks like one piece of the side to
move going somewhere (so the robot can say what was seen and ask for it to be
put right), and ``cannot_tell`` when it does not (many squares changed, a
piece appeared from nowhere: more likely a perception problem or a knocked
board than a move). No change at all is ``none``. Squares perception is unsure
of can be left out of the comparison (``unsure``).

The module holds :class:`MoveInference`, :func:`occupancy_of`, :func:`infer_move` and
:func:`infer_opponent_move` (the game's reading: promotions taken for queens
when no type is seen, and the other side's stray pieces left out).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import chess
import numpy as np

__all__ = [
    "BLACK",
    "EMPTY",
    "KINDS",
    "WHITE",
    "MoveInference",
    "changes",
    "explain_with_own_pieces_astray",
    "infer_move",
    "infer_opponent_move",
    "occupancy_of",
]

from groundling.plugins.perception.chess.api import BLACK, EMPTY, WHITE

_NAMES = {EMPTY: "empty", WHITE: "white", BLACK: "black"}
KINDS = ("move", "none", "ambiguous", "illegal", "cannot_tell")


@dataclasses.dataclass(frozen=True)
class MoveInference:
    """What the change between two board states was.

    ``kind`` is one of :data:`KINDS`; ``move`` is set only for ``"move"``;
    ``candidates`` holds the legal moves that fit (more than one when
    ambiguous); ``seen`` says in words what changed (for narration and for
    asking the opponent to put things right).
    """

    kind: str
    move: chess.Move | None = None
    candidates: tuple[chess.Move, ...] = ()
    seen: str = ""

    @property
    def ok(self) -> bool:
        return self.kind == "move"


def occupancy_of(board: chess.BaseBoard) -> np.ndarray:
    """The 64 squares' colours (python-chess square order: a1 = 0 ... h8 = 63)."""
    return _from_bitboards(board.occupied_co[chess.WHITE], board.occupied_co[chess.BLACK])


def _bits(mask: int) -> np.ndarray:
    return np.unpackbits(np.frombuffer(mask.to_bytes(8, "little"), dtype=np.uint8), bitorder="little").astype(bool)


def _from_bitboards(white: int, black: int) -> np.ndarray:
    out = np.zeros(64, dtype=np.int8)
    out[_bits(white)] = WHITE
    out[_bits(black)] = BLACK
    return out


def _to_bitboards(state: np.ndarray) -> tuple[int, int]:
    weights = 1 << np.arange(64, dtype=np.uint64)
    return (int(np.sum(weights[state == WHITE], dtype=np.uint64)), int(np.sum(weights[state == BLACK], dtype=np.uint64)))


def changes(before: np.ndarray, after: np.ndarray) -> str:
    """The changed squares in words, e.g. ``"e2 white -> empty, e4 empty -> white"``."""
    diff = np.flatnonzero(np.asarray(before) != np.asarray(after))
    return ", ".join(f"{chess.square_name(int(s))} {_NAMES[int(before[s])]} -> {_NAMES[int(after[s])]}" for s in diff)


def _as_array(seen: np.ndarray | Iterable[int]) -> np.ndarray:
    array = np.asarray(seen, dtype=np.int8).reshape(-1)
    if array.shape != (64,) or not np.isin(array, (EMPTY, WHITE, BLACK)).all():
        raise ValueError("a board state is 64 values of EMPTY (0), WHITE (1) or BLACK (2), a1 first")
    return array


def infer_move(board: chess.Board, seen: np.ndarray | Iterable[int], *, types: Mapping[int, int] | None = None, unsure: Iterable[int] = ()) -> MoveInference:
    """The move that turns ``board`` into what is ``seen`` (64 colours, a1 first).

    ``types`` maps squares to the recognised piece type there (``chess.QUEEN``
    ...), used to tell promotions apart; ``unsure`` squares are not compared.
    ``board`` is not changed.
    """
    seen = _as_array(seen)
    before = occupancy_of(board)
    mask = np.ones(64, dtype=bool)
    mask[list(unsure)] = False
    if np.array_equal(before[mask], seen[mask]):
        return MoveInference("none", seen="no change")
    # compared as bitboards: every legal move is tried, so this is the hot loop
    keep = _to_bitboards(np.where(mask, WHITE, EMPTY).astype(np.int8))[0]
    want_white, want_black = _to_bitboards(seen)
    want_white, want_black = want_white & keep, want_black & keep
    fits: list[chess.Move] = []
    for move in board.legal_moves:
        board.push(move)
        try:
            if (board.occupied_co[chess.WHITE] & keep) == want_white and (board.occupied_co[chess.BLACK] & keep) == want_black:
                fits.append(move)
        finally:
            board.pop()
    described = changes(before, seen)
    if len(fits) > 1 and types:
        typed = [m for m in fits if m.promotion is None or types.get(m.to_square) == m.promotion]
        fits = typed or fits
    if len(fits) == 1:
        return MoveInference("move", fits[0], tuple(fits), described)
    if fits:
        return MoveInference("ambiguous", None, tuple(fits), described)
    return MoveInference("illegal" if _looks_like_a_move(board, before, seen) else "cannot_tell", seen=described)


def _looks_like_a_move(board: chess.Board, before: np.ndarray, seen: np.ndarray) -> bool:
    """Whether the change could be one piece of the side to move going to another square.

    One square of the mover's colour emptied and one square (empty or the
    other colour's) took the mover's colour; everything else as it was.
    """
    mover = WHITE if board.turn == chess.WHITE else BLACK
    diff = np.flatnonzero(before != seen)
    if len(diff) != 2:
        return False
    emptied = [s for s in diff if before[s] == mover and seen[s] == EMPTY]
    taken = [s for s in diff if seen[s] == mover and before[s] != mover]
    return len(emptied) == 1 and len(taken) == 1


def explain_with_own_pieces_astray(board: chess.Board, seen: np.ndarray, inference: MoveInference) -> tuple[MoveInference, list[int]]:
    """The opponent's move when some of the *other* side's pieces are not where they should be.

    No move of the side to move empties a square of the other side (but en
    passant) or fills an empty square with the other side's colour, so such
    squares cannot be part of the move: they are compared last. When the rest
    is exactly one legal move, that is the move, and the squares it leaves
    unexplained are returned: a piece that fell over, or was knocked aside.
    Otherwise ``inference`` is returned unchanged with no squares.
    """
    before = occupancy_of(board)
    other = WHITE if board.turn == chess.BLACK else BLACK
    odd = [int(s) for s in np.flatnonzero(((before == other) & (seen == EMPTY)) | ((seen == other) & (before != other)))]
    if not odd:
        return inference, []
    masked = infer_move(board, seen, unsure=odd)
    if not masked.ok:
        return inference, []
    assert masked.move is not None
    after = board.copy(stack=False)
    after.push(masked.move)
    expected = occupancy_of(after)
    astray = [s for s in odd if expected[s] != seen[s]]
    return (masked, astray) if astray else (inference, [])


def infer_opponent_move(board: chess.Board, seen: np.ndarray | Iterable[int]) -> tuple[MoveInference, list[int]]:
    """The opponent's move as a game reads it: (the inference, the other side's squares astray).

    A promotion whose type cannot be told is taken for a queen (people
    promote to queens); a change no legal move explains is tried again with
    the other side's stray pieces left out (:func:`explain_with_own_pieces_astray`).
    """
    seen = _as_array(seen)
    inference = infer_move(board, seen)
    if inference.kind == "ambiguous" and inference.candidates and all(m.promotion for m in inference.candidates):
        queen = [m for m in inference.candidates if m.promotion == chess.QUEEN]
        inference = MoveInference("move", queen[0], inference.candidates, inference.seen) if queen else inference
    astray: list[int] = []
    if inference.kind in ("illegal", "cannot_tell"):
        inference, astray = explain_with_own_pieces_astray(board, seen, inference)
    return inference, astray
