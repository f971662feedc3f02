"""The game tree's behaviours: each step of :class:`~.game.ChessGame` as a py_trees leaf.

A game step can take seconds (an engine search, a transfer), and a behaviour
must never block a tick. So a step is a
:class:`~groundling.trees.threaded.ThreadedStep` on the task's one worker
thread: RUNNING until it is done, then SUCCESS or FAILURE by its answer; an
exception (a :class:`~.game.GameError`, a dead engine) is a FAILURE whose
feedback message says why. Quick checks (whose turn, is it over) answer at
once on the tick. A step interrupted while it works (a cancelled task,
SIGTERM) aborts the arm: its moves fail at once, with the arm holding.

What the game sees comes from the chess perception plugin's beliefs
(:mod:`groundling.plugins.perception.chess.api`): a step reads the keys it
registered on the tick, in ``initialise``, and hands the values to its work;
what the game tells perception (the position so far, the placement it expects
to see) is written in ``publish``, on the tick, once the work succeeded.

The game is one object per runtime (``runtime.shared("chessplay.game")``):
``chessplay.setup`` makes it from its parameters unless an evaluation has put
one there already (with a referee, say).
"""

from __future__ import annotations

import logging
import typing

import py_trees
from py_trees.common import Access, Status

from groundling.plugins.actuators.arm.behaviours import arm_of
from groundling.plugins.actuators.arm.steps import AbortsArm
from groundling.plugins.actuators.chessplay.engines import EngineSettings
from groundling.plugins.actuators.chessplay.game import ChessGame, GameSettings
from groundling.plugins.perception.chess import api
from groundling.trees.threaded import ThreadedStep

__all__ = ["BEHAVIOURS", "GAME_KEY", "game_of"]

log = logging.getLogger("groundling.chess")

GAME_KEY = "chessplay.game"


def game_of(runtime: typing.Any, settings: GameSettings | None = None) -> ChessGame:
    """The runtime's game, made (with ``settings``) on first use."""
    if runtime is None:
        raise RuntimeError("chess behaviours need the groundling runtime (run them with groundling run or the daemon)")
    return runtime.shared(GAME_KEY, lambda: ChessGame(arm_of(runtime), say=runtime.say, bus=runtime.bus, settings=settings or GameSettings()))


class _GameBehaviour(AbortsArm, ThreadedStep):
    """A step of the runtime's game, on the task's worker thread unless ``threaded`` is False.

    ``reads`` and ``writes`` name the default keys (of :mod:`~groundling.plugins.perception.chess.api`)
    the step registers on its blackboard client.
    """

    reads: typing.ClassVar[tuple[str, ...]] = ()
    writes: typing.ClassVar[tuple[str, ...]] = ()

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=self.name)
        for key in self.reads:
            self.bb.register_key(key=key, access=Access.READ)
        for key in self.writes:
            self.bb.register_key(key=key, access=Access.WRITE)
        self.given: dict[str, typing.Any] = {}

    def subject(self) -> ChessGame:
        return self.game

    @property
    def game(self) -> ChessGame:
        return game_of(self.runtime)

    def initialise(self) -> None:
        self.given = {key: self.bb.get(key) if self.bb.exists(key) else None for key in self.reads}
        super().initialise()

    def work(self, game: ChessGame) -> bool:
        raise NotImplementedError

    def update(self) -> Status:
        status = super().update()
        if status == Status.FAILURE and self.threaded:
            log.info("%s failed: %s", self.name, self.feedback_message or "no reason given")
        return status

    def publish(self, game: ChessGame) -> None:
        """Tell perception what the game now expects: the position and the placement to see."""
        if api.POSITION in self.writes:
            self.bb.set(api.POSITION, game.board.fen(), overwrite=True)
        if api.EXPECTED in self.writes:
            self.bb.set(api.EXPECTED, game.expected_placement() if not self.expects_wanted else game.wanted.board_fen(), overwrite=True)

    expects_wanted = False  # publish the placement asked for (help, putting back) rather than the expected one


class Setup(_GameBehaviour):
    """Start the game: who the robot plays (``white`` / ``black`` / ``both``), the engine and its skill, servoing, limits, PGN file.

    Opens the gripper, parks the arm out of the camera's view and opens the engine.
    """

    writes = (api.POSITION, api.EXPECTED)

    def __init__(
        self,
        name: str,
        robot_plays: str = "white",
        engine: str = "auto",
        skill: int = 5,
        movetime_s: float = 0.2,
        servo: bool = True,
        max_plies: int = 0,
        pgn: str = "",
        clearing: bool = True,
    ) -> None:
        super().__init__(name)
        self.settings = GameSettings(
            robot_plays=robot_plays,
            engine=EngineSettings(name=engine, skill=skill, movetime_s=movetime_s),
            servo=servo,
            max_plies=max_plies,
            pgn_path=pgn or None,
            clearing=clearing,
        )

    @property
    def game(self) -> ChessGame:
        return game_of(self.runtime, self.settings)

    def work(self, game: ChessGame) -> bool:
        game.setup()
        return True


class Start(_GameBehaviour):
    """From the board and the set perception learned on the initial position: the manipulator, the slots, the greeting."""

    reads = (api.BOARD, api.PIECES, api.OCCUPANCY)

    def work(self, game: ChessGame) -> bool:
        game.start(self.given[api.BOARD], self.given[api.PIECES], self.given[api.OCCUPANCY])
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
    """Ask the engine for a move and say it; the placement after it is what perception should see next."""

    writes = (api.EXPECTED,)

    def work(self, game: ChessGame) -> bool:
        game.choose_reply()
        return True


class Execute(_GameBehaviour):
    """Make the chosen move's transfers (FAILURE when a grasp closed on nothing, or help is needed)."""

    reads = (api.BOARD,)

    def work(self, game: ChessGame) -> bool:
        game.believe(self.given[api.BOARD])
        return game.execute()


class GraspFailed(_GameBehaviour):
    """SUCCESS when a grasp from a square closed on nothing and waits for a second try."""

    threaded = False

    def work(self, game: ChessGame) -> bool:
        return game.grasp_failed()


class LookAgain(_GameBehaviour):
    """SUCCESS when the check of the move put a piece right and the board must be looked at again before it is believed."""

    threaded = False

    def work(self, game: ChessGame) -> bool:
        return game.look_again()


class Regrasp(_GameBehaviour):
    """The failed grasp once more, if the occupancy still shows the piece on its square, then the rest of the move."""

    reads = (api.BOARD, api.OCCUPANCY)

    def work(self, game: ChessGame) -> bool:
        game.believe(self.given[api.BOARD])
        return game.regrasp(self.given[api.OCCUPANCY])


class Verify(_GameBehaviour):
    """Does the occupancy show the chosen move made, and do the pieces stand on their squares (depth)?"""

    reads = (api.BOARD, api.OCCUPANCY)

    def work(self, game: ChessGame) -> bool:
        game.believe(self.given[api.BOARD])
        return game.verify(self.given[api.OCCUPANCY])


class AskForHelp(_GameBehaviour):
    """Say what went wrong and publish the placement wanted (``board_restored`` then waits for it)."""

    writes = (api.EXPECTED,)
    expects_wanted = True

    def work(self, game: ChessGame) -> bool:
        return game.ask_for_help()


class BoardRestored(_GameBehaviour):
    """SUCCESS once the occupancy shows the placement asked for (thanks, or the turn handed over)."""

    reads = (api.OCCUPANCY,)

    def work(self, game: ChessGame) -> bool:
        return game.board_restored(self.given[api.OCCUPANCY])


class Commit(_GameBehaviour):
    """The move is on the board: record it and hand the turn over."""

    writes = (api.POSITION, api.EXPECTED)

    def work(self, game: ChessGame) -> bool:
        game.commit()
        return True


class TakeOpponentMove(_GameBehaviour):
    """The move perception inferred, played on the record; FAILURE when it is not legal (or cannot be told)."""

    reads = (api.MOVE,)
    writes = (api.POSITION, api.EXPECTED)

    def work(self, game: ChessGame) -> bool:
        return game.take_opponent_move(self.given[api.MOVE])


class CorrectIllegal(_GameBehaviour):
    """Say the move was illegal and ask for the position back (``board_restored`` waits, then hands the turn over)."""

    writes = (api.EXPECTED,)
    expects_wanted = True

    def work(self, game: ChessGame) -> bool:
        return game.correct_illegal()


class OwnPiecesInPlace(_GameBehaviour):
    """SUCCESS unless a piece of the robot's was seen astray when the opponent's move was inferred."""

    threaded = False

    def work(self, game: ChessGame) -> bool:
        return game.own_pieces_in_place()


class RestoreOwnPieces(_GameBehaviour):
    """Ask for the robot's astray pieces to be put back (``board_restored`` waits)."""

    writes = (api.EXPECTED,)
    expects_wanted = True

    def work(self, game: ChessGame) -> bool:
        return game.restore_own_pieces()


class Finish(_GameBehaviour):
    """Say how the game ended and write the PGN; FAILURE if it ended for another reason than the rules or the ply limit."""

    def work(self, game: ChessGame) -> bool:
        ended = game.over()
        game.finish()
        return ended


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "setup": Setup,
    "start": Start,
    "game_over": GameOver,
    "robot_to_move": RobotToMove,
    "choose_reply": ChooseReply,
    "execute": Execute,
    "grasp_failed": GraspFailed,
    "look_again": LookAgain,
    "regrasp": Regrasp,
    "verify": Verify,
    "ask_for_help": AskForHelp,
    "board_restored": BoardRestored,
    "commit": Commit,
    "take_opponent_move": TakeOpponentMove,
    "correct_illegal": CorrectIllegal,
    "own_pieces_in_place": OwnPiecesInPlace,
    "restore_own_pieces": RestoreOwnPieces,
    "finish": Finish,
}
