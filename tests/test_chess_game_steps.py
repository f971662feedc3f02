"""ChessGame's steps on their own, with a camera that shows scripted board states (no arm, no simulator)."""

from __future__ import annotations

import types

import chess
import numpy as np

from groundling.plugins.actuators.chessplay.game import ChessGame, GameSettings, ManipulationRecord, explain_with_own_pieces_astray
from groundling.plugins.perception.chess.moves import EMPTY, infer_move, occupancy_of
from groundling.plugins.perception.chess.occupancy import BoardState


class ScriptedCamera:
    """A perceiver that shows the given states one per look, then keeps showing the last."""

    def __init__(self, *states: BoardState) -> None:
        self.states = list(states)
        self.looks = 0

    def update(self, frame: object) -> BoardState:
        self.looks += 1
        return self.states.pop(0) if len(self.states) > 1 else self.states[0]


def game_after(*moves: str, shows: list[BoardState]) -> tuple[ChessGame, list[str]]:
    said: list[str] = []
    arm = types.SimpleNamespace(request_frame=lambda name: None)
    game = ChessGame(arm, say=said.append, settings=GameSettings(robot_plays="white", help_timeout_s=5.0),  # type: ignore[arg-type]
                     perceiver=ScriptedCamera(*shows))  # type: ignore[arg-type]
    for uci in moves:
        game.board.push_uci(uci)
    return game, said


def seen_after(board: chess.Board, uci: str, *, gone: tuple[str, ...] = ()) -> np.ndarray:
    after = board.copy()
    after.push_uci(uci)
    squares = occupancy_of(after)
    for name in gone:
        squares[chess.parse_square(name)] = EMPTY
    return squares


def test_a_fallen_robot_piece_does_not_hide_the_opponents_move():
    board = chess.Board()
    board.push_uci("g1f3")
    seen = seen_after(board, "e7e5", gone=("f3",))
    assert not infer_move(board, seen).ok  # as it was: the knight's absence made the move unexplainable
    inference, astray = explain_with_own_pieces_astray(board, seen, infer_move(board, seen))
    assert inference.ok and inference.move == chess.Move.from_uci("e7e5")
    assert astray == [chess.parse_square("f3")]


def test_a_robot_piece_knocked_onto_another_square_is_both_missing_and_extra():
    board = chess.Board()
    board.push_uci("g1f3")
    seen = seen_after(board, "d7d5", gone=("f3",))
    seen[chess.parse_square("g5")] = occupancy_of(board)[chess.parse_square("f3")]
    inference, astray = explain_with_own_pieces_astray(board, seen, infer_move(board, seen))
    assert inference.move == chess.Move.from_uci("d7d5")
    assert sorted(astray) == sorted(chess.parse_square(s) for s in ("f3", "g5"))


def test_a_plain_illegal_move_is_still_illegal():
    board = chess.Board()
    board.push_uci("e2e4")
    seen = occupancy_of(board)
    seen[chess.parse_square("d7")], seen[chess.parse_square("d4")] = EMPTY, seen[chess.parse_square("d8")]  # a pawn jumps two ranks and more
    first = infer_move(board, seen)
    assert not first.ok
    assert explain_with_own_pieces_astray(board, seen, first) == (first, [])


def test_an_en_passant_capture_is_not_taken_for_a_fallen_pawn():
    board = chess.Board()
    for uci in ("a2a3", "e7e5", "a3a4", "e5e4", "d2d4"):
        board.push_uci(uci)
    seen = seen_after(board, "e4d3")  # en passant empties the robot's d4
    inference = infer_move(board, seen)
    assert inference.ok
    assert explain_with_own_pieces_astray(board, seen, inference) == (inference, [])


def test_the_robot_takes_the_opponents_move_then_asks_for_its_fallen_knight():
    board = chess.Board()
    board.push_uci("g1f3")
    fallen = BoardState("ok", seen_after(board, "e7e5", gone=("f3",)), np.ones(64))
    mended_after = board.copy()
    mended_after.push_uci("e7e5")
    game, said = game_after("g1f3", shows=[BoardState.from_placement(mended_after.fen())])
    game.records.append(ManipulationRecord(1, "g1f3", "N g1 -> f3 (move)", "success", target="f3"))
    inference = game.take_opponent_move(fallen)
    assert inference.ok and game.board.peek() == chess.Move.from_uci("e7e5")
    assert any("knight on f3" in text for text in said) and said[-1] == "Thank you."
    assert game.records[0].result == "intervention" and game.records[0].cause == "manipulation"


def test_an_illegal_move_put_back_is_waited_for_through_a_hidden_board_and_the_turn_handed_over():
    board = chess.Board()
    board.push_uci("e2e4")
    illegal = occupancy_of(board)
    illegal[chess.parse_square("f8")], illegal[chess.parse_square("f5")] = EMPTY, illegal[chess.parse_square("f8")]
    hidden = BoardState("paused", illegal, fresh=False)
    game, said = game_after("e2e4", shows=[hidden, BoardState.from_placement(board.fen())])
    inference = game.take_opponent_move(BoardState("ok", illegal, np.ones(64)))
    assert inference.kind == "illegal"
    assert game.correct_illegal(inference)
    assert game.illegal_caught == 1 and said[0].startswith("That move isn't legal") and said[-1] == "Your move."
