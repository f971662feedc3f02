"""The game tree's behaviours: each step of :class:`~.game.ChessGame` as a py_trees leaf.

A game step can take seconds (a transfer, waiting for the opponent), and a
behaviour must never block a tick. So a step is a
:class:`~groundling.trees.threaded.ThreadedStep` on the game's one worker
thread: RUNNING until it is done, then SUCCESS or FAILURE by its answer; an
exception (a :class:`~.game.GameError`, a dead engine) is a FAILURE whose
feedback message says why. Quick checks (whose turn, is it over) answer at
once on the tick. A step interrupted while it works (a cancelled task,
SIGTERM) aborts the arm: its moves fail at once and its camera requests raise,
so even a wait for the opponent ends in moments, with the arm holding.

The game is one object per runtime (``runtime.shared("chessplay.game")``):
``chessplay.setup`` makes it from its parameters unless an evaluation has put
one there already (with a referee, say).
"""

from __future__ import annotations

import typing

import py_trees

from groundling.plugins.actuators.arm.steps import AbortsArm
from groundling.plugins.actuators.chessplay.engines import EngineSettings
from groundling.plugins.actuators.chessplay.game import ChessGame, GameSettings
from groundling.trees.threaded import ThreadedStep

__all__ = ["BEHAVIOURS", "GAME_KEY", "game_of"]

GAME_KEY = "chessplay.game"
WORKER_KEY = "chessplay.worker"


def game_of(runtime: typing.Any, settings: GameSettings | None = None) -> ChessGame:
    """The runtime's game, made (with ``settings``) on first use."""
    if runtime is None:
        raise RuntimeError("chess behaviours need the groundling runtime (run them with groundling run or the daemon)")

    def make() -> ChessGame:
        from groundling.plugins.actuators.arm.behaviours import arm_of

        return ChessGame(arm_of(runtime), say=runtime.say, bus=runtime.bus, settings=settings or GameSettings())

    return runtime.shared(GAME_KEY, make)


class _GameBehaviour(AbortsArm, ThreadedStep):
    """A step of the runtime's game, on the game's worker thread unless ``threaded`` is False."""

    worker_key = WORKER_KEY

    def subject(self) -> ChessGame:
        return self.game

    @property
    def game(self) -> ChessGame:
        return game_of(self.runtime)

    def work(self, game: ChessGame) -> bool:
        raise NotImplementedError


class Setup(_GameBehaviour):
    """Start the game: who the robot plays (``white`` / ``black`` / ``both``), the engine and its skill, servoing, limits, PGN file."""

    def __init__(self, name: str, robot_plays: str = "white", engine: str = "auto", skill: int = 5, movetime_s: float = 0.2,
                 servo: bool = True, max_plies: int = 0, pgn: str = "") -> None:
        super().__init__(name)
        self.settings = GameSettings(robot_plays=robot_plays, engine=EngineSettings(name=engine, skill=skill, movetime_s=movetime_s),
                                     servo=servo, max_plies=max_plies, pgn_path=pgn or None)

    @property
    def game(self) -> ChessGame:
        return game_of(self.runtime, self.settings)

    def work(self, game: ChessGame) -> bool:
        game.setup()
        return True


class GameOver(_GameBehaviour):
    """SUCCESS once the game has ended (mate, stalemate, a draw by rule, the ply limit)."""

    threaded = False

    def work(self, game: ChessGame) -> bool:
        return game.over()


class RobotToMove(_GameBehaviour):
    """SUCCESS when the side to move is one the robot plays."""

    threaded = False

    def work(self, game: ChessGame) -> bool:
        return game.robot_to_move()


class ChooseReply(_GameBehaviour):
    """Ask the engine for a move and say it."""

    def work(self, game: ChessGame) -> bool:
        game.choose_reply()
        return True


class Execute(_GameBehaviour):
    """Make the chosen move's transfers and check the board; FAILURE when help is needed."""

    def work(self, game: ChessGame) -> bool:
        return game.execute()


class AskForHelp(_GameBehaviour):
    """Say what went wrong and wait until a person has put the board right."""

    def work(self, game: ChessGame) -> bool:
        return game.ask_for_help()


class Commit(_GameBehaviour):
    """The move is on the board: record it and hand the turn over."""

    def work(self, game: ChessGame) -> bool:
        game.commit()
        return True


class WaitForOpponent(_GameBehaviour):
    """RUNNING until the opponent's hand has come and gone and the board changed."""

    def work(self, game: ChessGame) -> bool:
        game.seen = game.wait_for_opponent()
        return True


class TakeOpponentMove(_GameBehaviour):
    """Infer the opponent's move from what was seen; FAILURE when it is not legal (or cannot be told)."""

    def work(self, game: ChessGame) -> bool:
        assert game.seen is not None
        game.inference = game.take_opponent_move(game.seen)
        if not game.inference.ok:
            game.problem = f"{game.inference.kind}: {game.inference.seen}"
        return game.inference.ok


class CorrectIllegal(_GameBehaviour):
    """Say the move was illegal and wait for the position to be put back."""

    def work(self, game: ChessGame) -> bool:
        assert game.inference is not None
        return game.correct_illegal(game.inference)


class Finish(_GameBehaviour):
    """Say how the game ended and write the PGN; FAILURE if it ended for another reason than the rules or the ply limit."""

    def work(self, game: ChessGame) -> bool:
        ended = game.over()
        game.finish()
        return ended


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "setup": Setup,
    "game_over": GameOver,
    "robot_to_move": RobotToMove,
    "choose_reply": ChooseReply,
    "execute": Execute,
    "ask_for_help": AskForHelp,
    "commit": Commit,
    "wait_for_opponent": WaitForOpponent,
    "take_opponent_move": TakeOpponentMove,
    "correct_illegal": CorrectIllegal,
    "finish": Finish,
}
