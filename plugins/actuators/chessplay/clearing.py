"""Clearing moves: when the hand has no room at a square, move a neighbour aside, make the transfer, put it back.

On a crowded board (pieces large for their squares, full rows) the gripper's
fingers may find no gap between a piece and its neighbours at any height or
closing axis. A person would then nudge a neighbour out of the way; the robot
does the same, deliberately: it picks the neighbour whose absence gives the
hand room (asked of the grasp search, on what depth shows, through ``room``),
puts it on a free square where it is in nobody's way, makes the transfer and
puts the neighbour back. It is preferred to asking a person whenever the
board allows it; each of the three transfers is a manipulation of its own,
checked by camera like the others.

The plan is symbolic (squares and :class:`~.plans.Transfer`), so it is tested
without a robot: ``room(square, piece_type, without)`` answers whether the
hand would find a grasp of a ``piece_type`` on ``square`` were the pieces on
the squares ``without`` gone.
"""

from __future__ import annotations

import typing

import chess

from groundling.plugins.actuators.chessplay.plans import Place, Transfer

__all__ = ["ASIDE", "BACK", "Room", "apply_transfer", "plan_clearing"]

ASIDE, BACK = "clearing: aside", "clearing: back"

Room = typing.Callable[[int, int, tuple[int, ...]], bool]


def apply_transfer(placement: chess.BaseBoard, transfer: Transfer) -> None:
    """Change ``placement`` as ``transfer`` changes the board (off-board places are not on it)."""
    if transfer.source.kind == "square":
        placement.remove_piece_at(transfer.source.square)
    if transfer.target.kind == "square":
        placement.set_piece_at(transfer.target.square, transfer.piece)


def _nearness(a: int, b: int) -> tuple[int, int]:
    """King steps, then taxicab steps: orthogonal neighbours before diagonal ones."""
    return chess.square_distance(a, b), chess.square_manhattan_distance(a, b)


def plan_clearing(
    placement: chess.BaseBoard,
    square: int,
    piece_type: int,
    busy: typing.Collection[int],
    room: Room,
    *,
    max_free: int = 16,
) -> tuple[Transfer, Transfer] | None:
    """The (aside, back) transfers that give the hand room on ``square`` for a ``piece_type``, or None if no single neighbour does.

    ``placement`` is the board as it stands now; ``busy`` the squares the move
    itself picks from or puts on (no blocker is taken from them, none is put
    down on or beside them). A neighbour qualifies when the hand has room on
    ``square`` without it and room to grasp it where it stands; it goes to the
    nearest free square (at most ``max_free`` tried) where the hand has room to
    put it down.
    """
    busy = set(busy) | {square}
    neighbours = sorted(
        (s for s in chess.SQUARES if chess.square_distance(s, square) == 1 and s not in busy and placement.piece_at(s) is not None),
        key=lambda s: _nearness(s, square),
    )
    for blocker_square in neighbours:
        blocker = placement.piece_at(blocker_square)
        assert blocker is not None
        if not room(square, piece_type, (blocker_square,)) or not room(blocker_square, blocker.piece_type, ()):
            continue
        free = sorted(
            (s for s in chess.SQUARES if placement.piece_at(s) is None and s != blocker_square and all(chess.square_distance(s, b) > 1 for b in busy)),
            key=lambda s: _nearness(s, blocker_square),
        )
        for aside in free[:max_free]:
            if room(aside, blocker.piece_type, ()):
                return (
                    Transfer(Place.on(blocker_square), Place.on(aside), blocker, ASIDE),
                    Transfer(Place.on(aside), Place.on(blocker_square), blocker, BACK),
                )
    return None
