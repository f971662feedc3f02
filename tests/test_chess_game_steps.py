"""ChessGame's steps on their own, given the beliefs perception would write (no arm, no camera, no simulator)."""

from __future__ import annotations

import types

import chess
import numpy as np

from groundling.plugins.actuators.chessplay.game import ChessGame, GameSettings, ManipulationRecord
from groundling.plugins.perception.chess.api import EMPTY, MoveBelief, OccupancyBelief, occupancy_of
from groundling.plugins.perception.chess.moves import infer_opponent_move


def game_after(*moves: str) -> tuple[ChessGame, list[str]]:
    said: list[str] = []
    arm = types.SimpleNamespace(request_frame=lambda name: None)
    game = ChessGame(arm, say=said.append, settings=GameSettings(robot_plays="white"))
    for uci in moves:
        game.board.push_uci(uci)
    return game, said


def seen(squares: np.ndarray, status: str = "ok") -> OccupancyBelief:
    return OccupancyBelief(status, 1.0, squares.astype(np.int8), np.ones(64), fresh=status == "ok", settled=status == "ok")


def inferred(board: chess.Board, squares: np.ndarray) -> MoveBelief:
    """What chess.moves writes for ``squares`` seen on ``board``."""
    inference, astray = infer_opponent_move(board, squares)
    return MoveBelief(
        inference.kind,
        board.fen(),
        1.0,
        inference.move.uci() if inference.move else "",
        tuple(m.uci() for m in inference.candidates),
        inference.seen,
        tuple(astray),
    )


def test_the_robot_takes_the_opponents_move_then_asks_for_its_fallen_knight():
    game, said = game_after("g1f3")
    game.records.append(ManipulationRecord(1, "g1f3", "N g1 -> f3 (move)", "success", target="f3"))
    after = game.board.copy()
    after.push_uci("e7e5")
    fallen = occupancy_of(after)
    fallen[chess.F3] = EMPTY
    assert game.take_opponent_move(inferred(game.board, fallen))
    assert game.board.peek() == chess.Move.from_uci("e7e5") and not game.own_pieces_in_place()
    assert game.restore_own_pieces() and any("knight on f3" in text for text in said)
    assert game.records[0].result == "intervention" and game.records[0].cause == "manipulation"
    assert not game.board_restored(seen(fallen))  # still down
    assert game.board_restored(seen(occupancy_of(after))) and said[-1] == "Thank you."


def test_an_illegal_move_put_back_is_waited_for_through_a_hidden_board_and_the_turn_handed_over():
    game, said = game_after("e2e4")
    illegal = occupancy_of(game.board)
    illegal[chess.F8], illegal[chess.F5] = EMPTY, illegal[chess.F8]
    assert not game.take_opponent_move(inferred(game.board, illegal))
    assert game.inference is not None and game.inference.verdict == "illegal" and game.problem.startswith("illegal")
    assert game.correct_illegal() and game.wanted.board_fen() == game.board.board_fen()
    assert not game.board_restored(seen(illegal, "paused"))
    assert game.board_restored(seen(occupancy_of(game.board)))
    assert game.illegal_caught == 1 and said[0].startswith("That move isn't legal") and said[-1] == "Your move."


def test_a_move_inferred_from_another_position_is_not_taken():
    game, _ = game_after("e2e4")
    stale = chess.Board()
    belief = inferred(stale, occupancy_of(game.board))  # e2e4 seen, but from the position before it
    assert belief.ok and not game.take_opponent_move(belief)
    assert len(game.board.move_stack) == 1


def test_verify_names_the_squares_that_look_wrong_and_blames_the_transfer():
    game, _ = game_after()
    game.reply = chess.Move.from_uci("e2e4")
    game.records.append(ManipulationRecord(1, "e2e4", "P e2 -> e4 (move)", "success", target="e4"))
    game._pending_records = [game.records[-1]]
    wrong = occupancy_of(game.expected_after())
    wrong[chess.E4], wrong[chess.E3] = EMPTY, wrong[chess.E4]
    assert not game.verify(seen(wrong))
    assert "e3, e4" in game.problem and game.records[0].result == "intervention" and game.records[0].cause == "manipulation"
    assert not game.verify(seen(wrong, "paused")) and "can't see the board" in game.problem
    assert game.verify(seen(occupancy_of(game.expected_after())))  # no manipulator: occupancy's word stands


class Hand:
    """A manipulator whose transfers answer from a script: ``"grasp"`` closes on nothing, ``"ok"`` succeeds."""

    def __init__(self, *answers: str) -> None:
        self.answers, self.transfers, self.parks = list(answers), 0, 0

    def transfer(self, source: np.ndarray, target: np.ndarray, piece_type: int) -> types.SimpleNamespace:
        self.transfers += 1
        answer = self.answers.pop(0)
        return types.SimpleNamespace(ok=answer == "ok", cause="" if answer == "ok" else answer, detail="closed on nothing", sim_seconds=5.0)

    def park(self) -> bool:
        self.parks += 1
        return True


def playing(hand: Hand) -> ChessGame:
    from groundling.plugins.perception.chess.api import BoardBelief

    game, _ = game_after()
    game.manipulator, game.slots = hand, types.SimpleNamespace()
    game.believe(BoardBelief("found", 1.0, np.eye(4), 0.05))
    game.arm = types.SimpleNamespace(state=lambda: types.SimpleNamespace(stamp=0.0))
    game.reply = chess.Move.from_uci("e2e4")
    from groundling.plugins.actuators.chessplay.plans import plan_move

    game._pending = plan_move(game.board, game.reply, graveyard_used=0, spares_used={})
    return game


def test_a_failed_grasp_is_tried_again_when_the_piece_is_still_seen():
    hand = Hand("grasp", "ok")
    game = playing(hand)
    assert not game.execute() and game.grasp_failed() and hand.transfers == 1
    assert game.regrasp(seen(occupancy_of(game.board)))  # the pawn still stands on e2
    assert hand.transfers == 2 and [r.result for r in game.records] == ["success"] and game.records[0].retried


def test_a_failed_grasp_is_not_tried_again_when_the_piece_is_gone():
    hand = Hand("grasp")
    game = playing(hand)
    assert not game.execute()
    gone = occupancy_of(game.board)
    gone[chess.E2] = EMPTY
    assert not game.regrasp(seen(gone)) and hand.transfers == 1 and not game.grasp_failed()
    assert game.records[0].result == "intervention" and "couldn't pick up my pawn" in game.problem
