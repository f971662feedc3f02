"""Move plans (the transfers a move takes), the simulated person's illegal moves, and the manipulation tally."""

from __future__ import annotations

import random

import chess
import pytest

from groundling.plugins.actuators.chessplay.game import ManipulationRecord, tally
from groundling.plugins.actuators.chessplay.plans import Place, plan_move
from groundling.plugins.actuators.simarm.simhuman import illegal_moves
from groundling.plugins.perception.chess.moves import infer_move, occupancy_of


def plan(fen: str, uci: str, **kwargs):
    return plan_move(chess.Board(fen), chess.Move.from_uci(uci), **kwargs)


def test_a_quiet_move_is_one_transfer():
    (t,) = plan(chess.STARTING_FEN, "g1f3")
    assert (t.source, t.target, t.piece) == (Place.on(chess.G1), Place.on(chess.F3), chess.Piece.from_symbol("N"))


def test_a_capture_clears_the_square_first_into_the_next_graveyard_slot():
    fen = "rnbqkbnr/ppp1pppp/8/3p4/4P3/8/PPPP1PPP/RNBQKBNR w KQkq - 0 2"
    first, second = plan(fen, "e4d5", graveyard_used=3)
    assert first.source == Place.on(chess.D5) and first.target == Place("graveyard", index=3) and first.piece.symbol() == "p"
    assert second.source == Place.on(chess.E4) and second.target == Place.on(chess.D5)


def test_castling_moves_the_king_then_the_rook():
    fen = "r3k2r/pppqbppp/2np1n2/4p3/4P3/2NP1N2/PPPQBPPP/R3K2R b KQkq - 0 1"
    king, rook = plan(fen, "e8c8")
    assert (king.source, king.target) == (Place.on(chess.E8), Place.on(chess.C8))
    assert (rook.source, rook.target, rook.piece.symbol()) == (Place.on(chess.A8), Place.on(chess.D8), "r")


def test_en_passant_takes_the_pawn_beside_not_the_target_square():
    fen = "rnbqkbnr/ppp1p1pp/8/3pPp2/8/8/PPPP1PPP/RNBQKBNR w KQkq f6 0 3"
    captured, mover = plan(fen, "e5f6")
    assert captured.source == Place.on(chess.F5) and captured.target.kind == "graveyard"
    assert (mover.source, mover.target) == (Place.on(chess.E5), Place.on(chess.F6))


def test_a_promotion_retires_the_pawn_and_brings_the_spare():
    fen = "1n2k3/P7/8/8/8/8/8/4K3 w - - 0 1"
    taken, pawn, new = plan(fen, "a7b8q", spares_used={chess.Piece(chess.QUEEN, chess.WHITE): 1})
    assert taken.source == Place.on(chess.B8) and taken.target.index == 0
    assert pawn.source == Place.on(chess.A7) and pawn.target == Place("graveyard", index=1)
    assert new.source == Place("spare", index=1, piece=chess.Piece(chess.QUEEN, chess.WHITE)) and new.target == Place.on(chess.B8)


def test_an_illegal_move_is_refused():
    with pytest.raises(ValueError, match="not a legal move"):
        plan(chess.STARTING_FEN, "e2e5")


def test_the_simulated_persons_illegal_moves_never_look_legal_from_colours():
    rng = random.Random(4)
    for _ in range(12):
        board = chess.Board()
        for _ in range(rng.randint(0, 40)):
            if board.is_game_over():
                break
            board.push(rng.choice(list(board.legal_moves)))
        candidates = illegal_moves(board)
        assert candidates, board.fen()
        for move in rng.sample(candidates, min(5, len(candidates))):
            after = chess.BaseBoard(board.board_fen())
            piece = after.remove_piece_at(move.from_square)
            after.set_piece_at(move.to_square, piece)
            assert not board.is_legal(move)
            assert infer_move(board, occupancy_of(after)).kind == "illegal"


def test_tally_counts_by_result_and_cause():
    records = [
        ManipulationRecord(1, "e2e4", "P e2 -> e4", "success"),
        ManipulationRecord(2, "e7e5", "p e7 -> e5", "intervention", "manipulation", retried=True),
        ManipulationRecord(3, "g1f3", "N g1 -> f3", "silent_failure", "manipulation"),
        ManipulationRecord(4, "b8c6", "n b8 -> c6", "success", retried=True),
    ]
    t = tally(records)
    assert (t["manipulations"], t["successes"], t["interventions"], t["silent_failures"]) == (4, 2, 1, 1)
    assert t["interventions_by_cause"] == {"manipulation": 1, "perception": 0, "other": 0}
    assert t["retried"] == 2 and t["autonomous_rate"] == 0.5
