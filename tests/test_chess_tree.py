"""The shipped chess game tree's control flow, on a scripted game (no arm, no camera)."""

from __future__ import annotations

import types

from groundling.plugins.actuators.chessplay.behaviours import GAME_KEY
from groundling.resources import find_tree
from groundling.runtime import Runtime
from groundling.trees.loader import load_tree
from groundling.trees.runner import TreeRunner


class ScriptedGame:
    """Answers the tree's steps from a script and records the order they were called in."""

    problem = ""

    def __init__(self, *, illegal: int = 0, failed_executes: int = 0, plies: int = 3) -> None:
        self.calls: list[str] = []
        self.robot_turn, self.plies, self.limit = True, 0, plies
        self.illegal, self.failed_executes = illegal, failed_executes
        self.seen = self.inference = None

    def _log(self, name: str) -> None:
        self.calls.append(name)

    def setup(self) -> None: self._log("setup")
    def over(self) -> bool: return self.plies >= self.limit
    def robot_to_move(self) -> bool: return self.robot_turn
    def choose_reply(self) -> None: self._log("choose")
    def ask_for_help(self) -> bool: self._log("help"); return True
    def correct_illegal(self, inference) -> bool: self._log("correct"); return True
    def finish(self) -> None: self._log("finish")
    def close(self) -> None: pass

    def execute(self) -> bool:
        self._log("execute")
        if self.failed_executes:
            self.failed_executes -= 1
            return False
        return True

    def commit(self) -> None:
        self._log("commit")
        self.robot_turn, self.plies = False, self.plies + 1

    def wait_for_opponent(self) -> str:
        self._log("wait")
        return "seen"

    def take_opponent_move(self, seen):
        self._log("take")
        if self.illegal:
            self.illegal -= 1
            return types.SimpleNamespace(ok=False, kind="illegal", seen="d7 black -> empty")
        self.robot_turn, self.plies = True, self.plies + 1
        return types.SimpleNamespace(ok=True, kind="move", seen="")


def play(game: ScriptedGame) -> str:
    with Runtime.create() as runtime:
        runtime.shared(GAME_KEY, lambda: game)
        tree = load_tree(find_tree("chess_game"), runtime.behaviours(), runtime.plugins.unavailable())
        return TreeRunner(tree, runtime, rate_hz=0).run().status


def test_moves_alternate_and_the_game_ends_with_finish():
    game = ScriptedGame()
    assert play(game) == "success"
    assert game.calls == ["setup", "choose", "execute", "commit", "wait", "take", "choose", "execute", "commit", "finish"]


def test_after_an_illegal_move_is_put_back_the_robot_waits_for_a_new_move():
    game = ScriptedGame(illegal=1)
    assert play(game) == "success"
    assert game.calls[4:9] == ["wait", "take", "correct", "wait", "take"]


def test_a_failed_move_asks_for_help_once_and_goes_on():
    game = ScriptedGame(failed_executes=1)
    assert play(game) == "success"
    assert game.calls[:5] == ["setup", "choose", "execute", "help", "commit"]
