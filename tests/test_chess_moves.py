"""Move inference from colour occupancy: every kind of move, and what is not a move."""

from __future__ import annotations

import random

import chess
import numpy as np
import pytest

from groundling.plugins.perception.chess.moves import BLACK, EMPTY, WHITE, explain_with_own_pieces_astray, infer_move, infer_opponent_move, occupancy_of


def after(board: chess.Board, uci: str) -> np.ndarray:
    b = board.copy()
    b.push_uci(uci)
    return occupancy_of(b)


@pytest.mark.parametrize(
    "fen, uci",
    [
        (chess.STARTING_FEN, "e2e4"),  # normal
        ("rnbqkbnr/ppp1pppp/8/3p4/4P3/8/PPPP1PPP/RNBQKBNR w KQkq - 0 2", "e4d5"),  # capture
        ("r3k2r/8/8/8/8/8/8/R3K2R w KQkq - 0 1", "e1g1"),  # castling short
        ("r3k2r/8/8/8/8/8/8/R3K2R b KQkq - 0 1", "e8c8"),  # castling long
        ("rnbqkbnr/ppp1p1pp/8/3pPp2/8/8/PPPP1PPP/RNBQKBNR w KQkq f6 0 3", "e5f6"),  # en passant
    ],
)
def test_each_kind_of_move_is_inferred(fen, uci):
    board = chess.Board(fen)
    found = infer_move(board, after(board, uci))
    assert found.kind == "move" and found.move == chess.Move.from_uci(uci)
    assert board.fen() == fen  # the board is not changed


def test_promotions_need_the_recognised_type():
    board = chess.Board("8/4P3/8/8/8/8/k7/7K w - - 0 1")
    seen = after(board, "e7e8n")
    found = infer_move(board, seen)
    assert found.kind == "ambiguous" and {m.promotion for m in found.candidates} == {chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT}
    typed = infer_move(board, seen, types={chess.E8: chess.KNIGHT})
    assert typed.kind == "move" and typed.move == chess.Move.from_uci("e7e8n")


def test_no_change_illegal_and_cannot_tell():
    board = chess.Board()
    assert infer_move(board, occupancy_of(board)).kind == "none"
    illegal = occupancy_of(board)
    illegal[chess.E2], illegal[chess.E5] = EMPTY, WHITE  # a pawn three squares on
    found = infer_move(board, illegal)
    assert found.kind == "illegal" and "e2 white -> empty" in found.seen and "e5 empty -> white" in found.seen
    wrong_side = occupancy_of(board)
    wrong_side[chess.E7], wrong_side[chess.E5] = EMPTY, BLACK  # black moves when white is to move
    assert infer_move(board, wrong_side).kind == "cannot_tell"
    chaos = occupancy_of(board)
    chaos[[chess.A1, chess.B1, chess.H8]] = EMPTY
    assert infer_move(board, chaos).kind == "cannot_tell"


def test_unsure_squares_are_left_out():
    board = chess.Board()
    seen = after(board, "g1f3")
    seen[chess.A7] = EMPTY  # a misread square far from the move
    assert infer_move(board, seen).kind == "cannot_tell"
    assert infer_move(board, seen, unsure=[chess.A7]).move == chess.Move.from_uci("g1f3")


def test_bad_states_are_refused():
    with pytest.raises(ValueError, match="64 values"):
        infer_move(chess.Board(), [0] * 63)


def test_every_move_of_twenty_random_games_is_inferred():
    """Random legal games of up to 80 plies; each kind of move has its own test above."""
    rng = random.Random(7)
    for _ in range(20):
        board = chess.Board()
        while not board.is_game_over() and board.ply() < 80:
            move = rng.choice(list(board.legal_moves))
            seen = after(board, move.uci())
            types = {move.to_square: move.promotion} if move.promotion else None
            found = infer_move(board, seen, types=types)
            assert found.kind == "move" and found.move == move, (board.fen(), move)
            board.push(move)


# -- the game's reading: promotions, the other side's pieces astray -------------------------


def _seen_after(board: chess.Board, uci: str, *, gone: tuple[int, ...] = ()) -> np.ndarray:
    squares = after(board, uci)
    squares[list(gone)] = EMPTY
    return squares


def test_a_fallen_robot_piece_does_not_hide_the_opponents_move():
    board = chess.Board()
    board.push_uci("g1f3")
    seen = _seen_after(board, "e7e5", gone=(chess.F3,))
    assert not infer_move(board, seen).ok  # the knight's absence alone makes the move unexplainable
    inference, astray = infer_opponent_move(board, seen)
    assert inference.ok and inference.move == chess.Move.from_uci("e7e5") and astray == [chess.F3]


def test_a_robot_piece_knocked_onto_another_square_is_both_missing_and_extra():
    board = chess.Board()
    board.push_uci("g1f3")
    seen = _seen_after(board, "d7d5", gone=(chess.F3,))
    seen[chess.G5] = WHITE
    inference, astray = infer_opponent_move(board, seen)
    assert inference.move == chess.Move.from_uci("d7d5") and sorted(astray) == [chess.F3, chess.G5]


def test_a_plain_illegal_move_is_still_illegal():
    board = chess.Board()
    board.push_uci("e2e4")
    seen = occupancy_of(board)
    seen[chess.D7], seen[chess.D4] = EMPTY, BLACK  # a pawn three ranks on
    first = infer_move(board, seen)
    assert not first.ok
    assert explain_with_own_pieces_astray(board, seen, first) == (first, [])
    assert infer_opponent_move(board, seen) == (first, [])


def test_an_en_passant_capture_is_not_taken_for_a_fallen_pawn():
    board = chess.Board()
    for uci in ("a2a3", "e7e5", "a3a4", "e5e4", "d2d4"):
        board.push_uci(uci)
    inference, astray = infer_opponent_move(board, after(board, "e4d3"))  # en passant empties the robot's d4
    assert inference.ok and inference.move == chess.Move.from_uci("e4d3") and astray == []


def test_a_promotion_whose_type_is_not_seen_is_taken_for_a_queen():
    board = chess.Board("8/4P3/8/8/8/8/k7/7K w - - 0 1")
    inference, _ = infer_opponent_move(board, after(board, "e7e8q"))
    assert inference.ok and inference.move == chess.Move.from_uci("e7e8q") and len(inference.candidates) == 4
