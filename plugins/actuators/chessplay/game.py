"""One chess game played by the robot: the state and the steps the game tree's behaviours run.

The tree (``trees/chess_game.yaml``) says *when* things happen; this module
says *what* each step does, as plain blocking methods that the behaviours run
on a worker thread (:mod:`.behaviours`), so they can be tested and timed on
their own:

* :meth:`ChessGame.setup` finds the board in the shoulder camera, learns the
  piece colours from the initial position, measures the pieces' heights from
  depth and opens the engine;
* :meth:`ChessGame.choose_reply`, :meth:`ChessGame.execute` (the transfers of
  :func:`~.plans.plan_move`, each grasp retried once), :meth:`ChessGame.verify`,
  :meth:`ChessGame.ask_for_help` (say what is wrong, publish the wanted
  placement, wait until the camera sees it) and :meth:`ChessGame.commit`;
* :meth:`ChessGame.wait_for_opponent` (a hand came and went and the board
  changed), :meth:`ChessGame.take_opponent_move` (infer and check it) and
  :meth:`ChessGame.correct_illegal`.

Everything the robot knows comes from camera frames, joint states and its
own game record; the only door to the simulator is the optional ``referee``
an evaluation passes in, which looks at the world after each move the robot
believes it made, to count silent failures honestly.

Every manipulation (one transfer) is recorded as a :class:`ManipulationRecord`:
``success`` (done without help, a retry allowed), ``intervention`` (the robot
noticed and asked) or ``silent_failure`` (it believed it had succeeded, the
referee saw otherwise), with a cause: ``manipulation``, ``perception`` or
``other``, as the original's tables.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import time
import typing
from pathlib import Path

import chess
import chess.pgn
import numpy as np

from groundling.bus.codec import encode
from groundling.plugins.actuators.chessplay.engines import Engine, EngineSettings, open_engine
from groundling.plugins.actuators.chessplay.events import CHESS_EVENT_KEY, ChessEvent
from groundling.plugins.actuators.chessplay.placement import check_placements, placed_squares
from groundling.plugins.actuators.chessplay.plans import Place, Transfer, plan_move
from groundling.plugins.dialogue import narration
from groundling.plugins.perception.chess.moves import BLACK as BLACK_COLOUR, EMPTY as EMPTY_COLOUR, WHITE as WHITE_COLOUR
from groundling.plugins.perception.chess.moves import MoveInference, infer_move, occupancy_of
from groundling.plugins.perception.chess.occupancy import BoardState, ChessPerceiver

if typing.TYPE_CHECKING:
    from groundling.bus.session import Bus
    from groundling.robot.client import Arm
    from groundling.plugins.actuators.chessplay.manipulation import Manipulator, ManipulationOutcome, OffBoardSlots

__all__ = ["ChessGame", "GameError", "GameSettings", "ManipulationRecord", "explain_with_own_pieces_astray", "tally"]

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
    opponent_timeout_s: float = 300.0
    help_timeout_s: float = 300.0
    settle_frames: int = 2
    pgn_path: str | None = None
    event: str = "groundling game"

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


def explain_with_own_pieces_astray(board: chess.Board, seen: np.ndarray,
                                   inference: MoveInference) -> tuple[MoveInference, list[int]]:
    """The opponent's move when some of the *other* side's pieces are not where they should be.

    No move of the side to move empties a square of the other side (but en
    passant) or fills an empty square with the other side's colour, so such
    squares cannot be part of the move: they are compared last. When the rest
    is exactly one legal move, that is the move, and the squares it leaves
    unexplained are returned: a piece that fell over, or was knocked aside.
    Otherwise ``inference`` is returned unchanged with no squares.
    """
    before = occupancy_of(board)
    other = WHITE_COLOUR if board.turn == chess.BLACK else BLACK_COLOUR
    odd = [int(s) for s in np.flatnonzero(((before == other) & (seen == EMPTY_COLOUR)) | ((seen == other) & (before != other)))]
    if not odd:
        return inference, []
    masked = infer_move(board, seen, unsure=odd)
    if not masked.ok:
        return inference, []
    assert masked.move is not None
    after = board.copy(stack=False)
    after.push(masked.move)
    expected = occupancy_of(after)
    astray = [s for s in odd if expected[s] != seen[s]]
    return (masked, astray) if astray else (inference, [])


class ChessGame:
    """The robot's side of one game; see the module docstring for the steps.

    ``say`` speaks (the runtime's dialogue plugins); ``bus`` carries the
    :class:`ChessEvent` requests to the people at the board; ``manipulator``
    and ``slots`` are made in :meth:`setup` unless given. ``referee``, when
    given, is called with the placement the robot believes is on the board
    after each of its moves and returns whether the world really holds it
    (an evaluation's check; it also puts the board right when it does not).
    """

    def __init__(self, arm: Arm, *, say: typing.Callable[[str], None], bus: Bus | None = None,
                 settings: GameSettings | None = None, perceiver: ChessPerceiver | None = None,
                 referee: typing.Callable[[chess.BaseBoard], bool] | None = None,
                 servo: typing.Callable[..., typing.Any] | None = None) -> None:
        self.arm = arm
        self.say = say
        self.bus = bus
        self.settings = settings or GameSettings()
        self.perceiver = perceiver or ChessPerceiver()
        self.referee = referee
        self.servo = servo
        self.board = chess.Board()
        self.engine: Engine | None = None
        self.manipulator: Manipulator | None = None
        self.slots: OffBoardSlots | None = None
        self.records: list[ManipulationRecord] = []
        self.move_seconds: list[float] = []  # sim seconds per robot move, choice to verified board
        self.illegal_caught = 0
        self.reply: chess.Move | None = None
        self.graveyard_used = 0
        self.spares_used: dict[chess.Piece, int] = {}
        self.problem = ""
        self.seen: BoardState | None = None
        self.inference: MoveInference | None = None
        self.pgn_text = ""
        self._pending: list[Transfer] = []
        self._pending_records: list[ManipulationRecord] = []
        self._move_started = 0.0
        self._corrected = False  # a piece off centre was put right during this move

    # -- perception ------------------------------------------------------------------

    def look(self) -> BoardState:
        """One shoulder frame through the tracker: the board state now (maybe ``paused``)."""
        return self.perceiver.update(self.arm.request_frame("shoulder"))

    def settled(self, *, timeout_s: float = 20.0, expected: np.ndarray | None = None) -> BoardState:
        """The first state seen ``settle_frames`` times in a row with nothing over the board.

        With ``expected`` (64 colours), returns as soon as one fresh look shows
        it (a look that matches all 64 squares of what the robot expects is
        not a flicker; a look that differs needs the full run to be believed),
        or the last settled state when ``timeout_s`` runs out.
        """
        deadline = time.monotonic() + timeout_s
        run: list[BoardState] = []
        last: BoardState | None = None
        while True:
            state = self.look()
            log.debug("look: %s%s %s", state.status, "" if state.fresh else " (held)", state.placement())
            if state.ok and state.fresh:
                if expected is not None and np.array_equal(state.squares, expected):
                    return state
                run = [s for s in run if np.array_equal(s.squares, state.squares)] + [state]
                if len(run) >= self.settings.settle_frames:
                    last = state
                    if expected is None or np.array_equal(state.squares, expected):
                        return state
            else:
                run = []
            if time.monotonic() > deadline:
                if last is not None:
                    return last
                return state
            time.sleep(0.05)

    def _now(self) -> float:
        return self.arm.state().stamp

    # -- start -----------------------------------------------------------------------

    def setup(self) -> None:
        """Find the board and the initial position, learn colours and heights, open the engine, greet."""
        from groundling.plugins.actuators.chessplay.manipulation import Manipulator, OffBoardSlots
        from groundling.plugins.perception.chess.heights import measure_heights

        self.arm.open_gripper()
        if not self.arm.tuck(timeout=60):
            raise GameError("the arm did not reach its parking pose out of the camera's view")
        frame = self.arm.request_frame("shoulder")
        state = self.perceiver.start(frame)
        if not state.ok:
            raise GameError(f"cannot start the game: {state.status.replace('_', ' ')} ({state.reason})")
        expected = occupancy_of(self.board)
        if not np.array_equal(state.squares, expected):
            wrong = [chess.square_name(int(s)) for s in np.flatnonzero(state.squares != expected)]
            raise GameError(f"the board does not show the initial position (squares {', '.join(wrong[:6])} differ)")
        assert state.estimate is not None
        heights = measure_heights(frame, state.estimate, self.board)
        servo = self.servo
        if servo is None and self.settings.servo:
            from groundling.plugins.actuators.chessplay.servoing import VisualServo

            servo = VisualServo(self.arm, board=lambda: self.perceiver.tracker.estimate, height_of=heights.height)
        self.manipulator = Manipulator(self.arm, heights, servo=servo if self.settings.servo else None)
        self.manipulator.set_board(state.estimate)
        self.slots = OffBoardSlots.from_frame(frame, state.estimate)  # the table's height measured beside the board
        self.engine = open_engine(self.settings.engine)
        log.info("board found (%s); heights %s; engine %s", state.estimate, heights, self.engine.name)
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
        self._corrected = False
        log.info("ply %d: %s plays %s: %s", len(self.board.move_stack) + 1, self.engine.name, move.uci(),
                 "; ".join(str(t) for t in self._pending))
        self.say(narration.describe_move(self.board, move, speaker="robot"))
        return move

    def _where(self, place: Place) -> np.ndarray:
        assert self.slots is not None and self.perceiver.tracker.estimate is not None
        if place.kind == "square":
            return self.perceiver.tracker.estimate.square_centre(place.square)
        if place.kind == "graveyard":
            return np.asarray(self.slots.graveyard(place.index), dtype=float)
        assert place.piece is not None
        if place.index > 0:
            raise GameError(f"there is no second spare {chess.piece_name(place.piece.piece_type)} in the spare area")
        return np.asarray(self.slots.spare(place.piece.color, place.piece.piece_type), dtype=float)

    def _record(self, transfer: Transfer, result: str, cause: str = "", detail: str = "", retried: bool = False,
                seconds: float = 0.0) -> ManipulationRecord:
        assert self.reply is not None
        record = ManipulationRecord(len(self.board.move_stack) + 1, self.reply.uci(), str(transfer), result, cause, detail, retried,
                                    seconds, str(transfer.target))
        self.records.append(record)
        self._pending_records.append(record)
        return record

    def execute(self) -> bool:
        """Make the transfers still to do for the chosen move; False (with ``problem`` set) when help is needed.

        A grasp that closes on nothing is tried once more, after looking at
        the board again (the piece must still be where it was); a piece lost
        on the way, or a second failed grasp, needs a person.
        """
        if self.manipulator is None:
            raise GameError("the game was not set up (no manipulator)")
        while self._pending:
            transfer = self._pending[0]
            try:
                source, target = self._where(transfer.source), self._where(transfer.target)
            except GameError as exc:
                self._record(transfer, "intervention", "other", str(exc))
                self.problem = f"I need a {chess.piece_name(transfer.piece.piece_type)} for {transfer.target}: {exc}"
                return False
            outcome = self.manipulator.transfer(source, target, transfer.piece.piece_type)
            retried = False
            if not outcome.ok and outcome.cause == "grasp":
                self.manipulator.park()
                state = self.settled(timeout_s=10.0)
                if transfer.source.kind != "square" or (state.ok and state.squares[transfer.source.square] != 0):
                    retried = True
                    outcome = self.manipulator.transfer(source, target, transfer.piece.piece_type)
            log.info("  %s: %s%s (%.1f s)", transfer, "ok" if outcome.ok else f"{outcome.cause}: {outcome.detail}",
                     " after a retry" if retried else "", outcome.sim_seconds)
            if not outcome.ok:
                self.manipulator.park()
                cause = "manipulation" if outcome.cause in ("grasp", "dropped") else "other"
                self._record(transfer, "intervention", cause, f"{outcome.cause}: {outcome.detail}", retried, outcome.sim_seconds)
                self.problem = self._problem_text(transfer, outcome)
                self._pending.pop(0)
                return False
            self._record(transfer, "success", retried=retried, seconds=outcome.sim_seconds)
            self._pending.pop(0)
        started = self._now()
        self.manipulator.park()
        parked = self._now()
        verified = self.verify()
        log.debug("  parked in %.1f s, checked in %.1f s", parked - started, self._now() - parked)
        return verified

    def _problem_text(self, transfer: Transfer, outcome: ManipulationOutcome) -> str:
        name = chess.piece_name(transfer.piece.piece_type)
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

    def verify(self) -> bool:
        """Look: does the board show the chosen move made? If not, ``problem`` says which squares are wrong."""
        expected = occupancy_of(self.expected_after())
        state = self.settled(timeout_s=8.0, expected=expected)
        if state.ok and np.array_equal(state.squares, expected):
            return self._standing_right()
        if not state.ok:
            log.info("  cannot check the move: board %s (%s)", state.status, state.reason)
            self._blame("perception", f"board {state.status}: {state.reason}")
            self.problem = "I can't see the board properly. Could you check that it is set up as my move left it?"
            return False
        wrong = [chess.square_name(int(s)) for s in np.flatnonzero(state.squares != expected)]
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
        transfer that put it there counts as retried); a fallen one, or one
        still wrong after that, needs a person.
        """
        m = self.manipulator
        if m is None or m.estimate is None or not m.observe() or m.obstacles is None:
            return True  # no fresh view in depth: occupancy's word stands
        placed = placed_squares(self.board, self.expected_after())
        problems = check_placements(m.obstacles, m.estimate, placed, m.heights.height)
        if not problems:
            return True
        log.info("  the board looks right, but %s", "; ".join(str(p) for p in problems))
        if not self._corrected and all(p.kind == "off_centre" for p in problems):
            self._corrected = True
            for problem in problems:
                record = self._record_for(problem.square)
                if record is not None:
                    record.retried = True
                target = self.perceiver.tracker.estimate.square_centre(problem.square)
                outcome = m.transfer(problem.seen_base, target, problem.piece_type)
                log.info("  put right: %s", "ok" if outcome.ok else f"{outcome.cause}: {outcome.detail}")
                if not outcome.ok:
                    break
            else:
                m.park()
                return self.verify()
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
        """Say what is wrong, publish the placement wanted, and wait until the camera sees it."""
        wanted = self.expected_after() if self.reply is not None else self.board
        self._pending = []
        if self.manipulator is not None:
            self.manipulator.park()
        text = narration.intervention(self.problem or "The board is not as it should be.")
        self.say(text)
        log.info("  asked for help: %s", self.problem)
        self._publish(ChessEvent("intervention", fen=wanted.fen(), placement=wanted.board_fen(), text=text))
        if self._wait_for(wanted):
            self.say("Thank you.")
            log.info("  the board is right again")
            return True
        self.problem = "nobody put the board right"
        return False

    def _wait_for(self, wanted: chess.BaseBoard) -> bool:
        """Wait (up to ``help_timeout_s``) until the camera sees ``wanted``'s colours on the board.

        A board that stays hidden ("paused": something tall over it) may be
        hidden by the robot's own arm, when a park after a failure did not get
        it out of view: it parks again, once, rather than wait for ever.
        """
        expected = occupancy_of(wanted)
        deadline = time.monotonic() + self.settings.help_timeout_s
        hidden, parked_again = 0, False
        while time.monotonic() < deadline:
            state = self.settled(timeout_s=5.0, expected=expected)
            if state.ok and np.array_equal(state.squares, expected):
                return True
            hidden = hidden + 1 if state.status == "paused" else 0
            if hidden >= 2 and not parked_again and self.manipulator is not None:
                log.info("  the board stays hidden: parking the arm again")
                parked_again = self.manipulator.park() or True
            log.info("  still waiting for the board: %s%s", state.status,
                     "" if not state.ok else f", {int(np.sum(state.squares != expected))} squares differ")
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

    def wait_for_opponent(self) -> BoardState:
        """Block until a hand has come and gone and the board settled into a different state."""
        current = occupancy_of(self.board)
        deadline = time.monotonic() + self.settings.opponent_timeout_s
        while time.monotonic() < deadline:
            state = self.settled(timeout_s=5.0)
            if state.ok and not np.array_equal(state.squares, current):
                again = self.settled(timeout_s=5.0)  # one more look: a piece half set down can flicker
                if again.ok and np.array_equal(again.squares, state.squares):
                    return again
        raise GameError(f"the opponent has not moved for {self.settings.opponent_timeout_s:.0f} s")

    def take_opponent_move(self, state: BoardState) -> MoveInference:
        """Infer the opponent's move from ``state``; a legal one is said and played on the record."""
        inference = infer_move(self.board, state.squares)
        if inference.kind == "ambiguous" and inference.candidates and all(m.promotion for m in inference.candidates):
            queen = [m for m in inference.candidates if m.promotion == chess.QUEEN]  # no type seen: people promote to queens
            inference = MoveInference("move", queen[0], inference.candidates, inference.seen) if queen else inference
        astray: list[int] = []
        if inference.kind in ("illegal", "cannot_tell"):
            inference, astray = explain_with_own_pieces_astray(self.board, state.squares, inference)
        log.info("ply %d: the opponent's move: %s%s", len(self.board.move_stack) + 1, inference.kind,
                 f" {inference.move.uci()}" if inference.move else f" ({inference.seen})")
        if inference.ok:
            assert inference.move is not None
            self.say(narration.describe_move(self.board, inference.move, speaker="opponent"))
            self.board.push(inference.move)
            if astray:
                self._restore_own_pieces(astray)
        return inference

    def _restore_own_pieces(self, squares: list[int]) -> None:
        """The robot's own pieces are not where they stand on the record: ask for them back and wait.

        Seen after the opponent's move, this is most likely a piece the robot
        put down that fell over since, so the transfer that put it there
        becomes an intervention (the robot noticed, late); a piece the robot
        had not moved is only asked for.
        """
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
        self._publish(ChessEvent("intervention", fen=self.board.fen(), placement=self.board.board_fen(), text=text))
        if self._wait_for(self.board):
            self.say("Thank you.")
        else:  # the opponent's move stands; the robot's next check of the board asks again
            log.warning("nobody put back %s", ", ".join(chess.square_name(s) for s in squares))

    def correct_illegal(self, inference: MoveInference) -> bool:
        """Say the move was not legal, ask for the position back, wait for it, then ask for a move again."""
        self.illegal_caught += 1
        text = narration.illegal_move(inference.seen or inference.kind)
        self.say(text)
        self._publish(ChessEvent("illegal", fen=self.board.fen(), placement=self.board.board_fen(), text=text))
        if self._wait_for(self.board):
            self.hand_over()
            return True
        self.problem = "the board was not put back after an illegal move"
        return False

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
