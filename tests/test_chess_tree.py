"""The shipped chess game tree's control flow: a scripted game and a scripted camera, through the real behaviours.

The perception behaviours (``chess.*``) run as shipped on a perception whose
camera shows a scripted world; the game (``chessplay.*``) is a script that
records the order of its steps and moves the world as the arm and the
opponent would. Between them only the blackboard carries what is believed.
"""

from __future__ import annotations

import types

import chess
import numpy as np
import py_trees
import pytest

from groundling.plugins.actuators.chessplay.behaviours import GAME_KEY
from groundling.plugins.perception.chess import api
from groundling.plugins.perception.chess.behaviours import PERCEPTION_KEY, ChessPerception
from groundling.plugins.perception.chess.occupancy import BoardState
from groundling.resources import find_tree
from groundling.runtime import Runtime
from groundling.trees.loader import load_tree
from groundling.trees.runner import TreeRunner


class ScriptedCamera(ChessPerception):
    """Chess perception whose every look shows ``world`` (64 colours); the board stands where it always does."""

    def __init__(self) -> None:
        super().__init__(types.SimpleNamespace(abort=lambda reason: None, resume=lambda: None))
        self.world = api.occupancy_of(chess.Board())
        self.looks = 0

    def find_board(self, camera: str) -> api.BoardBelief:
        return api.BoardBelief("found", 0.0, np.eye(4), 0.05)

    def board(self, camera: str) -> api.BoardBelief:
        return self.find_board(camera)

    def learn_set(self, camera: str, height_frames: int = 3) -> tuple[api.PiecesBelief, api.OccupancyBelief]:
        state = self.look(camera)
        return (api.PiecesBelief(0.0, 0.05, {"pawn": 0.04}), api.OccupancyBelief("ok", 0.0, state.squares, np.ones(64), settled=True))

    def look(self, camera: str) -> BoardState:
        self.looks += 1
        return BoardState("ok", self.world.copy(), np.ones(64))


class ScriptedGame:
    """Answers the tree's steps from a script, records their order and moves the camera's world."""

    problem = ""

    def __init__(self, camera: ScriptedCamera, *, illegal: int = 0, failed_executes: int = 0, corrections: int = 0, plies: int = 3) -> None:
        self.camera, self.calls = camera, list[str]()
        self.board, self.limit = chess.Board(), plies
        self.illegal, self.failed_executes = illegal, failed_executes
        self.corrections, self._look_again = corrections, False  # checks that put a piece right, and one pending
        self.reply: chess.Move | None = None
        self.wanted = chess.Board()
        self.after_restored: chess.Board | None = None
        self.arm = camera.arm

    def _log(self, name: str) -> None:
        self.calls.append(name)

    def _after(self, move: chess.Move) -> chess.Board:
        after = self.board.copy()
        after.push(move)
        return after

    def _first(self) -> chess.Move:
        return min(self.board.legal_moves, key=lambda m: m.uci())

    def believe(self, board: api.BoardBelief | None) -> None:
        assert board is not None and board.found

    def setup(self) -> None:
        self._log("setup")

    def over(self) -> bool:
        return len(self.board.move_stack) >= self.limit

    def robot_to_move(self) -> bool:
        return self.board.turn == chess.WHITE

    def grasp_failed(self) -> bool:
        return False

    def look_again(self) -> bool:
        flag, self._look_again = self._look_again, False
        return flag

    def own_pieces_in_place(self) -> bool:
        return True

    def finish(self) -> None:
        self._log("finish")

    def close(self) -> None:
        pass

    def start(self, board: api.BoardBelief, pieces: api.PiecesBelief, seen: api.OccupancyBelief) -> None:
        assert board.found and pieces.heights and seen.shows(self.board)
        self._log("start")

    def expected_placement(self) -> str:
        return (self._after(self.reply) if self.reply else self.board).board_fen()

    def choose_reply(self) -> None:
        self._log("choose")
        self.reply = self._first()

    def execute(self) -> bool:
        self._log("execute")
        if self.failed_executes:
            self.failed_executes -= 1
            return False
        assert self.reply is not None
        self.camera.world = api.occupancy_of(self._after(self.reply))
        return True

    def verify(self, seen: api.OccupancyBelief) -> bool:
        self._log("verify")
        assert self.reply is not None
        if self.corrections and seen.shows(self._after(self.reply)):  # a piece off centre put right: not believed yet
            self.corrections -= 1
            self._look_again = True
            return False
        return seen.shows(self._after(self.reply))

    def ask_for_help(self) -> bool:
        self._log("help")
        assert self.reply is not None
        self.wanted = self._after(self.reply)
        self.camera.world = api.occupancy_of(self.wanted)  # a person makes the move for the robot
        return True

    def board_restored(self, seen: api.OccupancyBelief) -> bool:
        if not seen.shows(self.wanted):
            return False
        if self.after_restored is not None:  # the person, having put the position back, makes a legal move
            self.camera.world, self.after_restored = api.occupancy_of(self.after_restored), None
        return True

    def commit(self) -> None:
        self._log("commit")
        assert self.reply is not None
        self.board.push(self.reply)
        self.reply = None
        if self.over():
            return
        if self.illegal:  # the opponent's king walks two squares
            self.illegal -= 1
            world = api.occupancy_of(self.board)
            world[chess.E8], world[chess.E6] = api.EMPTY, api.BLACK
            self.camera.world = world
        else:
            self.camera.world = api.occupancy_of(self._after(self._first()))

    def take_opponent_move(self, inferred: api.MoveBelief) -> bool:
        self._log("take")
        if not inferred.ok or inferred.position != self.board.fen():
            return False
        self.board.push_uci(inferred.move)
        return True

    def correct_illegal(self) -> bool:
        self._log("correct")
        self.wanted = self.board.copy()
        self.camera.world = api.occupancy_of(self.board)
        self.after_restored = self._after(self._first())
        return True

    def restore_own_pieces(self) -> bool:
        raise AssertionError("no piece of the robot's went astray")


def play(game: ScriptedGame) -> tuple[str, dict[str, object]]:
    with Runtime.create() as runtime:
        runtime.shared(GAME_KEY, lambda: game)
        runtime.shared(PERCEPTION_KEY, lambda: game.camera)
        tree = load_tree(find_tree("chess_game"), runtime.behaviours(), runtime.plugins.unavailable())
        result = TreeRunner(tree, runtime, rate_hz=0).run()
        reader = py_trees.blackboard.Client(name="test reader")
        wanted = (api.POSITION, api.MOVE, api.OCCUPANCY)
        for key in wanted:
            reader.register_key(key=key, access=py_trees.common.Access.READ)
        return result.status, {k: reader.get(k) if reader.exists(k) else None for k in wanted}


def test_moves_alternate_through_perception_and_the_game_ends_with_finish():
    game = ScriptedGame(ScriptedCamera())
    status, keys = play(game)
    assert status == "success"
    assert game.calls == ["setup", "start", "choose", "execute", "verify", "commit", "take", "choose", "execute", "verify", "commit", "finish"]
    assert keys[api.POSITION] == game.board.fen()
    move = keys[api.MOVE]
    assert isinstance(move, api.MoveBelief) and move.ok and chess.Move.from_uci(move.move) == game.board.move_stack[1]
    seen = keys[api.OCCUPANCY]
    assert isinstance(seen, api.OccupancyBelief) and seen.shows(game.board)


def test_after_an_illegal_move_is_put_back_the_robot_waits_for_a_new_move():
    game = ScriptedGame(ScriptedCamera(), illegal=1)
    status, _ = play(game)
    assert status == "success"
    assert game.calls[5:9] == ["commit", "take", "correct", "take"]
    assert len(game.board.move_stack) == 3


def test_a_failed_move_asks_for_help_once_and_goes_on():
    game = ScriptedGame(ScriptedCamera(), failed_executes=1)
    status, _ = play(game)
    assert status == "success"
    assert game.calls[:5] == ["setup", "start", "choose", "execute", "help"] and game.calls[5] == "commit"


def test_a_move_whose_check_put_a_piece_right_is_seen_again_before_it_is_believed():
    game = ScriptedGame(ScriptedCamera(), corrections=1)
    looks = game.camera.looks
    status, _ = play(game)
    assert status == "success"
    assert game.calls[:6] == ["setup", "start", "choose", "execute", "verify", "verify"] and game.calls[6] == "commit"  # no help asked
    assert "help" not in game.calls and game.camera.looks > looks


@pytest.mark.parametrize("key", ["chess.find_board", "chess.pieces", "chess.occupancy", "chess.moves", "chessplay.verify"])
def test_every_chess_behaviour_declares_its_keys(key):
    with Runtime.create() as runtime:
        behaviour = runtime.behaviours()[key]("node")
    declared = set(behaviour.bb.read) | set(behaviour.bb.write)
    assert declared and all(k.startswith("/beliefs/chess/") or k.startswith("/chess/") for k in declared), declared


def test_a_frame_that_comes_too_late_is_a_look_that_saw_nothing_new():
    from groundling.robot.client import ArmTimeout

    def late(camera: str) -> object:
        raise ArmTimeout("no shoulder frame within 10s")

    perception = ChessPerception(types.SimpleNamespace(request_frame=late))
    state = perception.look("shoulder")
    assert state.status == "cannot_tell" and not state.fresh and "no shoulder frame" in state.reason
    seen, settled = perception.settled("shoulder", settle_frames=2, timeout_s=0.1)
    assert not settled and not seen.ok
