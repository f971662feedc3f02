"""What the hand has to do for one chess move: the transfers, in the order they are made.

A move on the board is one to three pick-and-place *transfers*. The order
matters physically, not only logically: a captured piece leaves its square
before the capturing piece arrives there; when castling the king goes first
(the rule: the king is touched first) and the rook jumps over it; a promoted
pawn leaves the board and the new piece comes from the spare area.

Places are symbolic (:class:`Place`): a square, a graveyard slot or a spare
slot. Turning them into positions needs the board's pose and the off-board
slot geometry, which :class:`~.manipulation.OffBoardSlots` knows; keeping the
plan symbolic lets it be tested without a robot and printed for a person.
"""

from __future__ import annotations

import dataclasses
import typing

import chess

__all__ = ["Place", "Transfer", "plan_move"]

PlaceKind = typing.Literal["square", "graveyard", "spare"]


@dataclasses.dataclass(frozen=True)
class Place:
    """A square (``square`` 0..63), graveyard slot ``index``, or the ``index``-th spare of ``piece``."""

    kind: PlaceKind
    square: int = -1
    index: int = 0
    piece: chess.Piece | None = None

    @classmethod
    def on(cls, square: int) -> Place:
        return cls("square", square=square)

    def __str__(self) -> str:
        if self.kind == "square":
            return chess.square_name(self.square)
        if self.kind == "graveyard":
            return f"graveyard slot {self.index}"
        assert self.piece is not None
        return f"spare {chess.piece_name(self.piece.piece_type)} {self.index} ({'white' if self.piece.color else 'black'})"


@dataclasses.dataclass(frozen=True)
class Transfer:
    """Pick ``piece`` at ``source`` and put it at ``target``; ``why`` names the part of the move it is."""

    source: Place
    target: Place
    piece: chess.Piece
    why: str

    def __str__(self) -> str:
        return f"{self.piece.symbol()} {self.source} -> {self.target} ({self.why})"


def plan_move(board: chess.Board, move: chess.Move, *, graveyard_used: int = 0, spares_used: typing.Mapping[chess.Piece, int] | None = None) -> list[Transfer]:
    """The transfers that make ``move`` (legal on ``board``, which is not changed).

    ``graveyard_used`` slots are taken already (captured pieces go to the next
    ones); ``spares_used`` counts the spares of each piece used by earlier
    promotions. ValueError for a move that is not legal here.
    """
    if not board.is_legal(move):
        raise ValueError(f"{move.uci()} is not a legal move in {board.fen()}")
    mover = board.piece_at(move.from_square)
    assert mover is not None
    spares_used = spares_used or {}
    grave = graveyard_used
    out: list[Transfer] = []

    def to_graveyard(square: int, why: str) -> None:
        nonlocal grave
        piece = board.piece_at(square)
        assert piece is not None
        out.append(Transfer(Place.on(square), Place("graveyard", index=grave), piece, why))
        grave += 1

    if board.is_en_passant(move):
        to_graveyard(move.to_square + (-8 if board.turn == chess.WHITE else 8), "en passant capture")
    elif board.piece_at(move.to_square) is not None:
        to_graveyard(move.to_square, "capture")
    if move.promotion:
        to_graveyard(move.from_square, "promotion: the pawn leaves")
        new = chess.Piece(move.promotion, mover.color)
        spare = Place("spare", index=spares_used.get(new, 0), piece=new)
        out.append(Transfer(spare, Place.on(move.to_square), new, "promotion: the new piece"))
        return out
    out.append(Transfer(Place.on(move.from_square), Place.on(move.to_square), mover, "move"))
    if board.is_castling(move):
        rank = chess.square_rank(move.from_square)
        kingside = board.is_kingside_castling(move)
        rook_from, rook_to = chess.square(7 if kingside else 0, rank), chess.square(5 if kingside else 3, rank)
        rook = board.piece_at(rook_from)
        assert rook is not None
        out.append(Transfer(Place.on(rook_from), Place.on(rook_to), rook, "castling: the rook"))
    return out
