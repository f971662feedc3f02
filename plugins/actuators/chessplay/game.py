"""One chess game played by the robot: the state and the steps the game tree's behaviours run.

The tree (``trees/chess_game.yaml``) says *when* things happen; this module
says *what* each of the game's steps does, as plain blocking methods that the
behaviours run on a worker thread (:mod:`.behaviours`), so they can be tested
and timed on their own. The game sees the board only through the beliefs of
the chess perception plugin (:mod:`groundling.plugins.perception.chess.api`),
which the behaviours read from the blackboard and hand to these methods:

* :meth:`ChessGame.setup` (gripper open, arm parked out of the camera's view,
  engine open) and :meth:`ChessGame.start` (from the board and the set
  perception learned on the initial position: the manipulator, the off-board
  slots, the greeting);
* :meth:`ChessGame.choose_reply`, :meth:`ChessGame.execute` (the transfers of
  :func:`~.plans.plan_move`), :meth:`ChessGame.regrasp` (a grasp that closed
  on nothing, tried once more when the piece is still seen on its square),
  :meth:`ChessGame.verify`, :meth:`ChessGame.ask_for_help` /
  :meth:`ChessGame.board_restored` (say what is wrong, publish the wanted
  placement, until the camera sees it) and :meth:`ChessGame.commit`;
* :meth:`ChessGame.take_opponent_move` (the move perception inferred, checked
  against the record), :meth:`ChessGame.correct_illegal` and
  :meth:`ChessGame.restore_own_pieces`.

Everything the robot knows comes from beliefs, joint states and its own game
record; the only door to the simulator is the optional ``referee`` an
evaluation passes in, which looks at the world after each move the robot
believes it made, to count silent failures honestly.

Every manipulation (one transfer) is recorded as a :class:`ManipulationRecord`:
``success`` (done without help, a retry allowed), ``intervention`` (the robot
noticed and asked) or ``silent_failure`` (it believed it had succeeded, the
referee saw otherwise), with a cause: ``manipulation``, ``perception`` or
``other``.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import typing
from pathlib import Path

import chess
import chess.pgn
import numpy as np

from groundling.bus.codec import encode
from groundling.plugins.actuators.chessplay.clearing import ASIDE, BACK, apply_transfer, plan_clearing
from groundling.plugins.actuators.chessplay.engines import Engine, EngineSettings, open_engine
from groundling.plugins.actuators.chessplay.events import CHESS_EVENT_KEY, ChessEvent
from groundling.plugins.actuators.chessplay.placement import check_placements, placed_squares
from groundling.plugins.actuators.chessplay.plans import Place, Transfer, plan_move
from groundling.plugins.dialogue import narration
from groundling.plugins.perception.chess.api import EMPTY, BoardBelief, MoveBelief, OccupancyBelief, PiecesBelief

if typing.TYPE_CHECKING:
    from groundling.bus.session import Bus
    from groundling.plugins.actuators.chessplay.manipulation import ManipulationOutcome, Manipulator, OffBoardSlots
    from groundling.plugins.perception.chess.board import BoardEstimate
    from groundling.robot.client import Arm

__all__ = ["ChessGame", "GameError", "GameSettings", "ManipulationRecord", "tally"]

log = logging.getLogger("groundling.chess")

SIDES = ("white", "black", "both")


class GameError(RuntimeError):
    """The game cannot go on (no board in view, an engine that died ...); the message says why in one line."""


@dataclasses.dataclass
class GameSettings:
    """How the robot plays: its side(s), engine, servoing, patience, and where the PGN goes."""

    robot_plays: str = "white"
    engine: EngineSettings = dataclasses.field(default_factory=EngineSettings)
    servo: bool = True
    max_plies: int = 0
    pgn_path: str | None = None
    event: str = "groundling game"
    clearing: bool = True  # move a blocking neighbour aside when the hand has no room, rather than ask (see .clearing)

    def __post_init__(self) -> None:
        if self.robot_plays not in SIDES:
            raise ValueError(f"robot_plays must be one of {', '.join(SIDES)}, not {self.robot_plays!r}")
        if self.max_plies < 0:
            raise ValueError("max_plies must be >= 0 (0: no limit)")

    def plays(self, colour: chess.Color) -> bool:
        return self.robot_plays == "both" or (self.robot_plays == "white") == (colour == chess.WHITE)


@dataclasses.dataclass
class ManipulationRecord:
    """One transfer the robot made and how it ended."""

    ply: int
    move: str
    transfer: str
    result: str  # success | intervention | silent_failure
    cause: str = ""  # manipulation | perception | other ("" for a success)
    detail: str = ""
    retried: bool = False
    sim_seconds: float = 0.0
    target: str = ""  # where the piece was put: a square name, or an off-board slot


def tally(records: typing.Iterable[ManipulationRecord]) -> dict[str, typing.Any]:
    """The original's table: successes, interventions and silent failures, in all and by cause."""
    records = list(records)
    n = len(records)
    out: dict[str, typing.Any] = {"manipulations": n}
    for result in ("success", "intervention", "silent_failure"):
        chosen = [r for r in records if r.result == result]
        out[f"{result}s" if result != "success" else "successes"] = len(chosen)
        if result != "success":
            out[f"{result}s_by_cause"] = {c: sum(r.cause == c for r in chosen) for c in ("manipulation", "perception", "other")}
    out["retried"] = sum(r.retried for r in records)
    out["autonomous_rate"] = out["successes"] / n if n else math.nan
    return out


class ChessGame:
    """The robot's side of one game; see the module docstring for the steps.

    ``say`` speaks (the runtime's dialogue plugins); ``bus`` carries the
    :class:`ChessEvent` requests to the people at the board; the manipulator
    and the off-board slots are made in :meth:`start`. ``referee``, when
    given, is called with the placement the robot believes is on the board
    after each of its moves and returns whether the world really holds it
    (an evaluation's check; it also puts the board right when it does not).
    ``servo`` replaces the palm-camera servo the game makes (None: its own,
    when ``settings.servo``).
    """

    def __init__(
        self,
        arm: Arm,
        *,
        say: typing.Callable[[str], None],
        bus: Bus | None = None,
        settings: GameSettings | None = None,
        referee: typing.Callable[[chess.BaseBoard], bool] | None = None,
        servo: typing.Callable[..., typing.Any] | None = None,
    ) -> None:
        self.arm = arm
        self.say = say
        self.bus = bus
        self.settings = settings or GameSettings()
        self.referee = referee
        self.servo = servo
        self.board = chess.Board()
        self.engine: Engine | None = None
        self.manipulator: Manipulator | None = None
        self.slots: OffBoardSlots | None = None
        self.board_seen: BoardBelief | None = None  # the latest board belief a step was given
        self._estimate: tuple[BoardBelief, BoardEstimate] | None = None
        self.records: list[ManipulationRecord] = []
        self.move_seconds: list[float] = []  # sim seconds per robot move, choice to verified board
        self.illegal_caught = 0
        self.reply: chess.Move | None = None
        self.graveyard_used = 0
        self.spares_used: dict[chess.Piece, int] = {}
        self.problem = ""
        self.inference: MoveBelief | None = None
        self.astray: list[int] = []
        self.wanted = chess.Board()  # what the board should look like when help is asked for
        self.pgn_text = ""
        self._pending: list[Transfer] = []
        self._pending_records: list[ManipulationRecord] = []
        self._done: list[Transfer] = []  # this move's transfers made so far (the board as it stands is the record plus these)
        self._put_back: dict[int, int] = {}  # squares a clearing move put a piece back on, with its type: checked with the move's
        self._cleared: set[Transfer] = set()  # this move's transfers a clearing move was made for
        self._regrasp: ManipulationOutcome | None = None  # a grasp that closed on nothing, to try once more
        self._move_started = 0.0
        self._corrected = False  # a piece off centre was put right during this move
        self._look_again = False  # ... and the board is to be looked at again before the move is believed
        self._hidden = 0  # looks in a row that found the board hidden while waiting for help
        self._parked_again = False
        self._thank = True  # say "Thank you." when the board is put right (else hand the turn over)

    # -- what perception believes -------------------------------------------------------

    def believe(self, board: BoardBelief | None) -> None:
        """Take the latest board belief (a step's behaviour read it from the blackboard)."""
        if board is not None and board.found:
            self.board_seen = board

    def board_estimate(self) -> BoardEstimate | None:
        """The latest board belief as the manipulator's and the servo's geometry (made once per belief)."""
        belief = self.board_seen
        if belief is None:
            return None
        if self._estimate is None or self._estimate[0] is not belief:
            self._estimate = (belief, belief.estimate())
        return self._estimate[1]

    def expected_placement(self) -> str:
        """What the camera should show now: the position after the chosen move, else the position."""
        return (self.expected_after() if self.reply is not None else self.board).board_fen()

    def _now(self) -> float:
        return self.arm.state().stamp

    # -- start -----------------------------------------------------------------------

    def setup(self) -> None:
        """Open the gripper, park the arm out of the camera's view, open the engine."""
        self.arm.open_gripper()
        if not self.arm.tuck(timeout=60):
            raise GameError("the arm did not reach its parking pose out of the camera's view")
        self.engine = open_engine(self.settings.engine)

    def start(self, board: BoardBelief | None, pieces: PiecesBelief | None, seen: OccupancyBelief | None) -> None:
        """From the board and the set perception learned on the initial position: manipulator, slots, greeting."""
        from groundling.plugins.actuators.chessplay.manipulation import Manipulator, OffBoardSlots

        if board is None or not board.found:
            raise GameError("cannot start the game: the board has not been found")
        if pieces is None or seen is None:
            raise GameError("cannot start the game: the set has not been learned from the initial position")
        if not seen.shows(self.board):
            raise GameError(f"the board does not show the initial position (squares {', '.join(seen.differing(self.board)[:6])} differ)")
        self.believe(board)
        estimate = self.board_estimate()
        assert estimate is not None
        heights = pieces.height_table()
        servo = self.servo
        if servo is None and self.settings.servo:
            from groundling.plugins.actuators.chessplay.servoing import VisualServo

            servo = VisualServo(self.arm, board=self.board_estimate, height_of=heights.height)
        self.manipulator = Manipulator(self.arm, heights, servo=servo if self.settings.servo else None)
        self.manipulator.set_board(estimate)
        # the table's height, measured in depth beside the board, for the off-board slots
        self.slots = OffBoardSlots.from_frame(self.arm.request_frame("shoulder"), estimate)
        refused = self.slots.reorder(self.manipulator.reaches)
        if refused:
            log.info("graveyard slots %s are out of the hand's reach for this board pose: they fill last", refused)
        log.info("board %s; heights %s; engine %s", estimate, heights, self.engine.name if self.engine else None)
        self.say(narration.greeting(chess.WHITE if self.settings.plays(chess.WHITE) else chess.BLACK))
        if not self.robot_to_move():
            self.hand_over()

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    # -- whose turn, the end ---------------------------------------------------------

    def robot_to_move(self) -> bool:
        return self.settings.plays(self.board.turn)

    def over(self) -> bool:
        """Mate, stalemate, a draw by rule (claimable draws are claimed), or the ply limit."""
        limit = self.settings.max_plies and len(self.board.move_stack) >= self.settings.max_plies
        return bool(self.board.is_game_over(claim_draw=True) or limit)

    def finish(self) -> str:
        """Say how the game ended, tell the board, write the PGN; returns the PGN text."""
        if self.board.is_game_over(claim_draw=True):
            text = narration.game_over(self.board, None if self.settings.robot_plays == "both" else (self.settings.robot_plays == "white"))
        else:
            text = f"That's {len(self.board.move_stack)} moves; let's stop here."
        self.say(text)
        self._publish(ChessEvent("game_over", fen=self.board.fen(), text=text))
        pgn = self.pgn_text = self.pgn()
        if self.settings.pgn_path:
            path = Path(self.settings.pgn_path)
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("a", encoding="utf-8") as out:
                out.write(pgn + "\n\n")
        return pgn

    def pgn(self) -> str:
        game = chess.pgn.Game.from_board(self.board)
        game.headers["Event"] = self.settings.event
        game.headers["White"] = "groundling" if self.settings.plays(chess.WHITE) else "opponent"
        game.headers["Black"] = "groundling" if self.settings.plays(chess.BLACK) else "opponent"
        outcome = self.board.outcome(claim_draw=True)
        game.headers["Result"] = outcome.result() if outcome else "*"
        out = io.StringIO()
        print(game, file=out, end="")
        return out.getvalue()

    # -- the robot's move --------------------------------------------------------------

    def choose_reply(self) -> chess.Move:
        """The engine's move, said aloud; the manipulations it takes are planned here."""
        if self.engine is None:
            raise GameError("the game was not set up (no engine)")
        self._move_started = self._now()
        move = self.engine.play(self.board)
        self.reply = move
        self._pending = plan_move(self.board, move, graveyard_used=self.graveyard_used, spares_used=self.spares_used)
        self._pending_records = []
        self._done, self._put_back, self._cleared = [], {}, set()
        self._corrected = self._look_again = False
        log.info("ply %d: %s plays %s: %s", len(self.board.move_stack) + 1, self.engine.name, move.uci(), "; ".join(str(t) for t in self._pending))
        self.say(narration.describe_move(self.board, move, speaker="robot"))
        return move

    def _where(self, place: Place) -> np.ndarray:
        assert self.slots is not None and self.board_seen is not None
        if place.kind == "square":
            return self.board_seen.square_centre(place.square)
        if place.kind == "graveyard":
            return np.asarray(self.slots.graveyard(place.index), dtype=float)
        assert place.piece is not None
        if place.index > 0:
            raise GameError(f"there is no second spare {chess.piece_name(place.piece.piece_type)} in the spare area")
        return np.asarray(self.slots.spare(place.piece.color, place.piece.piece_type), dtype=float)

    def _record(self, transfer: Transfer, result: str, cause: str = "", detail: str = "", retried: bool = False, seconds: float = 0.0) -> ManipulationRecord:
        assert self.reply is not None
        record = ManipulationRecord(
            len(self.board.move_stack) + 1, self.reply.uci(), str(transfer), result, cause, detail, retried, seconds, str(transfer.target)
        )
        self.records.append(record)
        self._pending_records.append(record)
        return record

    def execute(self) -> bool:
        """Make the transfers still to do for the chosen move; False (with ``problem`` set) when help is needed.

        A grasp from a square that closes on nothing leaves the transfer to
        :meth:`regrasp` (the tree looks at the board first: the piece must
        still be there); one from off the board is tried again at once. A
        piece lost on the way, or a second failed grasp, needs a person.
        """
        return self._transfers(regrasp_allowed=True)

    def look_again(self) -> bool:
        """Did the last check put a piece right, so the board must be seen again (occupancy, then :meth:`verify`)? Asked once."""
        flag, self._look_again = self._look_again, False
        return flag

    def grasp_failed(self) -> bool:
        """Is there a transfer whose grasp closed on nothing, waiting for :meth:`regrasp`?"""
        return self._regrasp is not None

    def regrasp(self, seen: OccupancyBelief | None) -> bool:
        """Try the failed grasp once more if ``seen`` shows the piece still on its square, then the rest of the move."""
        failed, self._regrasp = self._regrasp, None
        if failed is None or not self._pending or self.manipulator is None:
            return False
        transfer = self._pending[0]
        if seen is None or not seen.ok or seen.squares[transfer.source.square] == EMPTY:
            self._give_up(transfer, failed, retried=False)
            return False
        source, target = self._where(transfer.source), self._where(transfer.target)
        outcome = self.manipulator.transfer(source, target, transfer.piece.piece_type)
        if not self._finish_transfer(transfer, outcome, retried=True):
            return False
        return self._transfers(regrasp_allowed=False)

    def _transfers(self, *, regrasp_allowed: bool) -> bool:
        if self.manipulator is None:
            raise GameError("the game was not set up (no manipulator)")
        while self._pending:
            transfer = self._pending[0]
            try:
                source, target = self._where(transfer.source), self._where(transfer.target)
            except GameError as exc:
                self._record(transfer, "intervention", "other", str(exc))
                self.problem = f"I need a {chess.piece_name(transfer.piece.piece_type)} for {transfer.target}: {exc}"
                self._pending.pop(0)
                return False
            outcome = self.manipulator.transfer(source, target, transfer.piece.piece_type)
            if not outcome.ok and self._clear_for(transfer, outcome):
                continue  # a neighbour goes aside first: the transfer is made again after it
            retried = False
            if not outcome.ok and outcome.cause == "grasp":
                self.manipulator.park()
                if transfer.source.kind == "square" and regrasp_allowed:
                    log.info("  %s: grasp: %s; looking again before a second grasp", transfer, outcome.detail)
                    self._regrasp = outcome
                    self.problem = self._problem_text(transfer, outcome)
                    return False
                if transfer.source.kind != "square":
                    retried = True
                    outcome = self.manipulator.transfer(source, target, transfer.piece.piece_type)
            if not self._finish_transfer(transfer, outcome, retried):
                return False
        started = self._now()
        self.manipulator.park()
        log.debug("  parked in %.1f s", self._now() - started)
        return True

    def _finish_transfer(self, transfer: Transfer, outcome: ManipulationOutcome, retried: bool) -> bool:
        """Record a transfer's outcome and take it off the list; False (help needed) when it failed."""
        log.info(
            "  %s: %s%s (%.1f s)",
            transfer,
            "ok" if outcome.ok else f"{outcome.cause}: {outcome.detail}",
            " after a retry" if retried else "",
            outcome.sim_seconds,
        )
        if not outcome.ok:
            self._give_up(transfer, outcome, retried)
            return False
        self._record(transfer, "success", retried=retried, seconds=outcome.sim_seconds)
        self._pending.pop(0)
        self._done.append(transfer)
        if transfer.why == BACK:
            self._put_back[transfer.target.square] = transfer.piece.piece_type
        if transfer.why == ASIDE:
            return self._aside_standing(transfer)
        return True

    def placement_now(self) -> chess.BaseBoard:
        """The board as it stands during a move: the record, with this move's transfers made so far."""
        placement = chess.BaseBoard(self.board.board_fen())
        for transfer in self._done:
            apply_transfer(placement, transfer)
        return placement

    def _clear_for(self, transfer: Transfer, outcome: ManipulationOutcome) -> bool:
        """When the hand had no room at a square, put a clearing move (aside, the transfer, back) in front; False if none fits."""
        m = self.manipulator
        if not self.settings.clearing or m is None or self.board_seen is None or outcome.cause != "unreachable" or outcome.stage not in ("pick", "place"):
            return False
        end = transfer.source if outcome.stage == "pick" else transfer.target
        if "could not put it back" in outcome.detail or end.kind != "square" or transfer.why in (ASIDE, BACK) or transfer in self._cleared:
            return False
        m.park()  # a parked view for the obstacle map the room is judged on
        board = self.board_seen

        def room(square: int, piece_type: int, without: tuple[int, ...]) -> bool:
            return m.has_room(board.square_centre(square), piece_type, without=[board.square_centre(w) for w in without])

        busy = {p.square for t in self._pending for p in (t.source, t.target) if p.kind == "square"}
        plan = plan_clearing(self.placement_now(), end.square, transfer.piece.piece_type, busy, room)
        if plan is None:
            log.info("  %s: %s; no neighbour to move aside gives the hand room", transfer, outcome.detail)
            return False
        aside, back = plan
        log.info("  %s: %s; clearing: %s first, back after", transfer, outcome.detail, aside)
        self._pending[0:1] = [aside, transfer, back]
        self._cleared.add(transfer)  # once per transfer: if the room was misjudged, a person is asked
        return True

    def _aside_standing(self, aside: Transfer) -> bool:
        """Does the piece moved aside stand on its square, as depth shows it with the arm parked? Else help is needed."""
        m = self.manipulator
        if m is None:
            return True
        m.park()
        if m.estimate is None or not m.observe() or m.obstacles is None:
            return True  # no fresh view in depth: the move's check at the end sees the board
        problems = check_placements(m.obstacles, m.estimate, {aside.target.square: aside.piece.piece_type}, m.heights.height)
        if not problems:
            return True
        record = self._record_for(aside.target.square)
        if record is not None:
            record.result, record.cause, record.detail = "intervention", "manipulation", str(problems[0])
        self.problem = f"I moved my {chess.piece_name(aside.piece.piece_type)} aside, but I see my {problems[0]}. Could you finish my move for me?"
        self._pending = []
        return False

    def _give_up(self, transfer: Transfer, outcome: ManipulationOutcome, retried: bool) -> None:
        assert self.manipulator is not None
        self.manipulator.park()
        cause = "manipulation" if outcome.cause in ("grasp", "dropped") else "other"
        self._record(transfer, "intervention", cause, f"{outcome.cause}: {outcome.detail}", retried, outcome.sim_seconds)
        self.problem = self._problem_text(transfer, outcome)
        self._pending.pop(0)
        if self._pending and self._pending[0].why == BACK and outcome.cause == "unreachable":
            self._undo_aside(self._pending.pop(0))

    def _undo_aside(self, back: Transfer) -> None:
        """The transfer a neighbour was moved aside for failed all the same: put the neighbour back before asking for help."""
        assert self.manipulator is not None
        outcome = self.manipulator.transfer(self._where(back.source), self._where(back.target), back.piece.piece_type)
        log.info("  %s: %s (%.1f s)", back, "ok" if outcome.ok else f"{outcome.cause}: {outcome.detail}", outcome.sim_seconds)
        if outcome.ok:
            self._record(back, "success", seconds=outcome.sim_seconds)
            self._done.append(back)
            self._put_back[back.target.square] = back.piece.piece_type
        else:
            self._record(back, "intervention", "other", f"{outcome.cause}: {outcome.detail}", seconds=outcome.sim_seconds)
        self.manipulator.park()

    def _problem_text(self, transfer: Transfer, outcome: ManipulationOutcome) -> str:
        name = chess.piece_name(transfer.piece.piece_type)
        if transfer.why in (ASIDE, BACK) and self.reply is not None:  # the person is asked for the whole move, as the board should end
            where = transfer.source if transfer.why == ASIDE else transfer.target
            return f"I couldn't move my {name} on {where} out of the way and back. Could you make my move {self.reply.uci()} for me?"
        if outcome.cause == "grasp":
            return f"I couldn't pick up my {name} on {transfer.source}. Could you put it on {transfer.target} for me?"
        if outcome.cause == "dropped":
            return f"I dropped my {name} on the way to {transfer.target}. Could you put it there for me?"
        return f"I can't move my {name} from {transfer.source} to {transfer.target} ({outcome.detail}). Could you do it for me?"

    def expected_after(self) -> chess.Board:
        assert self.reply is not None
        after = self.board.copy(stack=False)
        after.push(self.reply)
        return after

    def verify(self, seen: OccupancyBelief | None) -> bool:
        """Does ``seen`` (the board after the move) show the chosen move made? If not, ``problem`` says which squares are wrong."""
        expected = self.expected_after()
        if seen is not None and seen.shows(expected):
            return self._standing_right()
        if seen is None or not seen.ok:
            status, reason = (seen.status, seen.reason) if seen is not None else ("unseen", "no occupancy belief")
            log.info("  cannot check the move: board %s (%s)", status, reason)
            self._blame("perception", f"board {status}: {reason}")
            self.problem = "I can't see the board properly. Could you check that it is set up as my move left it?"
            return False
        wrong = seen.differing(expected)
        log.info("  the board looks wrong after the move on %s", ", ".join(wrong))
        self._blame("manipulation", f"squares {', '.join(wrong)} look wrong after the move")
        self.problem = f"Something went wrong on {', '.join(wrong)}. Could you put the pieces as my move should have left them?"
        return False

    def _standing_right(self) -> bool:
        """Do the pieces this move put down stand on their squares' centres? One off centre is put right, once.

        Occupancy has just agreed with the move; depth (the manipulator's
        obstacle map, refreshed from the latest shoulder frame) also shows a
        piece leaning into the next square, or lying down, which occupancy
        takes for a piece on its square (:mod:`.placement`). A piece off
        centre is picked up from where it is seen and put down again (the
        transfer that put it there counts as retried); then the move is not
        believed until the board has been seen again (:meth:`look_again`: the
        tree takes a fresh occupancy look and verifies once more, where no
        second correction is made), for a correction among crowded neighbours
        may knock one. A fallen piece, or one still wrong after that, needs a
        person.
        """
        m = self.manipulator
        if m is None or m.estimate is None or not m.observe() or m.obstacles is None:
            return True  # no fresh view in depth: occupancy's word stands
        placed = {**placed_squares(self.board, self.expected_after()), **self._put_back}
        problems = check_placements(m.obstacles, m.estimate, placed, m.heights.height)
        if not problems:
            return True
        log.info("  the board looks right, but %s", "; ".join(str(p) for p in problems))
        if not self._corrected and all(p.kind == "off_centre" for p in problems) and self.board_seen is not None:
            self._corrected = True
            for problem in problems:
                record = self._record_for(problem.square)
                if record is not None:
                    record.retried = True
                target = self.board_seen.square_centre(problem.square)
                outcome = m.transfer(problem.seen_base, target, problem.piece_type)
                log.info("  put right: %s", "ok" if outcome.ok else f"{outcome.cause}: {outcome.detail}")
                if not outcome.ok:
                    break
            else:
                m.park()
                self._look_again = True  # a correction among crowded neighbours may have disturbed one: look before believing
                self.problem = "a piece was put right; the board must be looked at again"
                return False
            m.park()
        for problem in problems:
            record = self._record_for(problem.square)
            if record is not None and record.result == "success":
                record.result, record.cause, record.detail = "intervention", "manipulation", str(problem)
        wrong = ", ".join(f"my {p}" for p in problems)
        self.problem = f"I see {wrong}. Could you stand it up in the middle of its square?"
        return False

    def _record_for(self, square: int) -> ManipulationRecord | None:
        """This move's transfer that put a piece on ``square``."""
        name = chess.square_name(square)
        return next((r for r in reversed(self._pending_records) if r.target == name), None)

    def _blame(self, cause: str, detail: str) -> None:
        """The move's last successful transfer becomes an intervention: the robot noticed the board is wrong."""
        for record in reversed(self._pending_records):
            if record.result == "success":
                record.result, record.cause, record.detail = "intervention", cause, detail
                return

    def ask_for_help(self) -> bool:
        """Say what is wrong and publish the placement wanted; :meth:`board_restored` then waits for it."""
        wanted = self.expected_after() if self.reply is not None else self.board.copy(stack=False)
        self._pending = []
        self._regrasp = None
        if self.manipulator is not None:
            self.manipulator.park()
        text = narration.intervention(self.problem or "The board is not as it should be.")
        self.say(text)
        log.info("  asked for help: %s", self.problem)
        self._await(wanted, thank=True)
        self._publish(ChessEvent("intervention", fen=wanted.fen(), placement=wanted.board_fen(), text=text))
        return True

    def _await(self, wanted: chess.Board, *, thank: bool) -> None:
        self.wanted, self._thank = wanted, thank
        self._hidden, self._parked_again = 0, False

    def board_restored(self, seen: OccupancyBelief | None) -> bool:
        """Does ``seen`` show the placement asked for? Then thank (or hand the turn over) and True.

        A board that stays hidden ("paused": something tall over it) may be
        hidden by the robot's own arm, when a park after a failure did not get
        it out of view: it parks again, once, rather than wait for ever.
        """
        if seen is not None and seen.shows(self.wanted):
            log.info("  the board is right again")
            if self._thank:
                self.say("Thank you.")
            else:
                self.hand_over()
            return True
        self._hidden = self._hidden + 1 if seen is not None and seen.status == "paused" else 0
        if self._hidden >= 2 and not self._parked_again and self.manipulator is not None:
            log.info("  the board stays hidden: parking the arm again")
            self.manipulator.park()
            self._parked_again = True
        status = seen.status if seen is not None else "unseen"
        log.info("  still waiting for the board: %s%s", status, f", {len(seen.differing(self.wanted))} squares differ" if seen is not None and seen.ok else "")
        self.problem = "nobody put the board right"
        return False

    def commit(self) -> None:
        """The chosen move is on the board: record it, let the referee look, hand the turn over."""
        assert self.reply is not None
        move, mover = self.reply, self.board.piece_at(self.reply.from_square)
        captures = self.board.is_capture(move)
        self.graveyard_used += int(captures) + int(bool(move.promotion))
        if move.promotion and mover is not None:
            new = chess.Piece(move.promotion, mover.color)
            self.spares_used[new] = self.spares_used.get(new, 0) + 1
        self.board.push(move)
        self.move_seconds.append(self._now() - self._move_started)
        if self.referee is not None and not self.referee(chess.BaseBoard(self.board.board_fen())):
            for record in self._pending_records:
                if record.result == "success":
                    record.result, record.cause, record.detail = "silent_failure", "manipulation", "the referee found the board wrong"
        self.reply = None
        self._pending_records = []
        if not self.over() and not self.robot_to_move():
            self.hand_over()

    def hand_over(self) -> None:
        """Tell the opponent it is their turn."""
        self.say(narration.your_move())
        self._publish(ChessEvent("turn", fen=self.board.fen(), placement=self.board.board_fen()))

    # -- the opponent's move -----------------------------------------------------------

    def take_opponent_move(self, inferred: MoveBelief | None) -> bool:
        """The opponent's move as perception inferred it: a legal one is said and played on the record.

        False (``problem`` says what was seen) when it is not a legal move, or
        was inferred from another position than the game's.
        """
        self.inference, self.astray = inferred, []
        if inferred is None or inferred.position != self.board.fen():
            self.problem = "cannot_tell: no move inferred from this position"
            log.info(
                "ply %d: no move inferred from the game's position (%s)",
                len(self.board.move_stack) + 1,
                "none" if inferred is None else f"inferred from {inferred.position}",
            )
            return False
        log.info(
            "ply %d: the opponent's move: %s%s",
            len(self.board.move_stack) + 1,
            inferred.verdict,
            f" {inferred.move}" if inferred.move else f" ({inferred.seen})",
        )
        move = inferred.chess_move()
        if not inferred.ok or move is None or not self.board.is_legal(move):
            self.problem = f"{inferred.verdict}: {inferred.seen}"
            return False
        self.say(narration.describe_move(self.board, move, speaker="opponent"))
        self.board.push(move)
        self.astray = list(inferred.astray)
        return True

    def own_pieces_in_place(self) -> bool:
        """No piece of the robot's was seen astray when the opponent's move was inferred."""
        return not self.astray

    def restore_own_pieces(self) -> bool:
        """The robot's own pieces are not where they stand on the record: ask for them back (:meth:`board_restored` waits).

        Seen after the opponent's move, this is most likely a piece the robot
        put down that fell over since, so the transfer that put it there
        becomes an intervention (the robot noticed, late); a piece the robot
        had not moved is only asked for.
        """
        squares, self.astray = self.astray, []
        missing = [s for s in squares if self.board.piece_at(s) is not None]
        extra = [s for s in squares if self.board.piece_at(s) is None]
        parts = [f"my {chess.piece_name(self.board.piece_type_at(s) or chess.PAWN)} on {chess.square_name(s)}" for s in missing]
        problem = f"I can't see {' or '.join(parts)} any more. Could you stand it back up on its square?" if parts else ""
        if extra:
            where = ", ".join(chess.square_name(s) for s in extra)
            problem += (" " if problem else "") + f"There's a piece of mine on {where} that shouldn't be there. Could you take it off?"
        for s in missing:
            last = next((r for r in reversed(self.records) if r.target == chess.square_name(s)), None)
            if last is not None and last.result == "success" and last.ply == len(self.board.move_stack) - 1:
                last.result, last.cause, last.detail = "intervention", "manipulation", "seen gone from its square after the opponent's move"
        self.problem = problem
        text = narration.intervention(problem)
        self.say(text)
        log.info("  asked for help: %s", problem)
        self._await(self.board.copy(stack=False), thank=True)
        self._publish(ChessEvent("intervention", fen=self.board.fen(), placement=self.board.board_fen(), text=text))
        return True

    def correct_illegal(self) -> bool:
        """Say the move was not legal and ask for the position back; :meth:`board_restored` waits, then hands the turn over."""
        self.illegal_caught += 1
        inferred = self.inference
        text = narration.illegal_move((inferred.seen or inferred.verdict) if inferred is not None else "cannot_tell")
        self.say(text)
        self._await(self.board.copy(stack=False), thank=False)
        self._publish(ChessEvent("illegal", fen=self.board.fen(), placement=self.board.board_fen(), text=text))
        return True

    # -- the bus -------------------------------------------------------------------------

    def _publish(self, event: ChessEvent) -> None:
        if self.bus is not None:
            self.bus.put(CHESS_EVENT_KEY, encode(event))

    def summary(self) -> dict[str, typing.Any]:
        out = tally(self.records)
        out["plies"] = len(self.board.move_stack)
        out["sim_seconds_per_move"] = float(np.mean(self.move_seconds)) if self.move_seconds else math.nan
        out["illegal_caught"] = self.illegal_caught
        return out
