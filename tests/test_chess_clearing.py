"""Clearing moves: which neighbour goes aside, and where, when the hand has no room at a square."""

from __future__ import annotations

import chess

from groundling.plugins.actuators.chessplay.clearing import ASIDE, BACK, apply_transfer, plan_clearing
from groundling.plugins.actuators.chessplay.plans import Place, Transfer

E2, E4 = chess.E2, chess.E4


def _room_only_without(blockers: dict[int, set[int]], ungraspable: frozenset[int] = frozenset(), full: frozenset[int] = frozenset()):
    """A room oracle: ``square`` has room only with one of ``blockers[square]`` gone; other squares have room unless listed."""
    asked: list[tuple[int, int, tuple[int, ...]]] = []

    def room(square: int, piece_type: int, without: tuple[int, ...]) -> bool:
        asked.append((square, piece_type, without))
        if square in blockers:
            return bool(blockers[square] & set(without))
        return square not in ungraspable and square not in full

    return room, asked


def test_a_pawn_in_a_full_row_gets_room_from_the_neighbour_that_gives_it() -> None:
    board = chess.BaseBoard()  # the initial position: e2 between d2 and f2
    room, _ = _room_only_without({E2: {chess.F2}})
    plan = plan_clearing(board, E2, chess.PAWN, {E2, E4}, room)
    assert plan is not None
    aside, back = plan
    assert (aside.source, aside.why, back.target, back.why) == (Place.on(chess.F2), ASIDE, Place.on(chess.F2), BACK)
    assert aside.piece == back.piece == chess.Piece(chess.PAWN, chess.WHITE)
    assert back.source == aside.target
    spot = aside.target.square
    assert board.piece_at(spot) is None
    assert chess.square_distance(spot, E2) > 1 and chess.square_distance(spot, E4) > 1  # in nobody's way
    assert chess.square_distance(spot, chess.F2) == min(  # the nearest such square to where the blocker stood
        chess.square_distance(s, chess.F2)
        for s in chess.SQUARES
        if board.piece_at(s) is None and chess.square_distance(s, E2) > 1 and chess.square_distance(s, E4) > 1
    )


def test_a_blocker_the_hand_cannot_grasp_itself_is_passed_over_for_another() -> None:
    room, _ = _room_only_without({E2: {chess.D2, chess.F2}}, ungraspable=frozenset({chess.D2}))
    plan = plan_clearing(chess.BaseBoard(), E2, chess.PAWN, {E2, E4}, room)
    assert plan is not None and plan[0].source == Place.on(chess.F2)


def test_no_plan_when_no_single_neighbour_gives_room() -> None:
    room, asked = _room_only_without({E2: set()})
    assert plan_clearing(chess.BaseBoard(), E2, chess.PAWN, {E2, E4}, room) is None
    assert {w for _, _, w in asked if w} == {(s,) for s in (chess.D1, chess.E1, chess.F1, chess.D2, chess.F2)}  # every neighbour was asked about


def test_no_plan_when_nowhere_free_has_room_for_the_blocker() -> None:
    board = chess.BaseBoard()
    everywhere_else = frozenset(s for s in chess.SQUARES if board.piece_at(s) is None)
    room, _ = _room_only_without({E2: {chess.F2}}, full=everywhere_else)
    assert plan_clearing(board, E2, chess.PAWN, {E2, E4}, room) is None


def test_the_squares_of_the_move_are_neither_cleared_nor_used() -> None:
    board = chess.BaseBoard("8/8/8/8/3pP3/8/8/8")  # a pawn on d4 beside e4, where the move goes
    room, _ = _room_only_without({E4: {chess.D4}})
    assert plan_clearing(board, E4, chess.PAWN, {E2, E4, chess.D4}, room) is None  # d4 takes part in the move: left alone


def test_applying_the_three_transfers_leaves_the_board_as_the_move_alone() -> None:
    board = chess.BaseBoard()
    room, _ = _room_only_without({E2: {chess.F2}})
    plan = plan_clearing(board, E2, chess.PAWN, {E2, E4}, room)
    assert plan is not None
    move = Transfer(Place.on(E2), Place.on(E4), chess.Piece(chess.PAWN, chess.WHITE), "move")
    for transfer in (plan[0], move, plan[1]):
        apply_transfer(board, transfer)
    expected = chess.Board()
    expected.push(chess.Move.from_uci("e2e4"))
    assert board.board_fen() == expected.board_fen()
