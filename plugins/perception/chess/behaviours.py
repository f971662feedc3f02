"""The chess perception behaviours: frames from the shoulder camera in, beliefs on the blackboard out.

``chess.find_board``, ``chess.pieces``, ``chess.occupancy`` and ``chess.moves``
(keys and belief types: :mod:`.api`). Each takes its frames through the
runtime's one :class:`~groundling.robot.client.Arm` client (shared under
``arm.client``, as the arm plugin makes it), does its work on the task's
worker thread (a :class:`~groundling.trees.threaded.ThreadedStep`: locating a
board or waiting for a board to settle takes many frames) and writes its
beliefs in ``publish``, on the tick. The blackboard is read on the tick too,
in ``initialise``, before the work is handed to the worker.

The tracker and the colour model live on :class:`ChessPerception`, one per
runtime: ``chess.find_board`` resets the tracker, ``chess.pieces`` fits the
colours on the initial position, ``chess.occupancy`` follows the board from
frame to frame.
"""

from __future__ import annotations

import logging
import time
import typing

import chess
import numpy as np
import py_trees
from py_trees.common import Access, Status

from groundling.plugins.perception.chess import api
from groundling.plugins.perception.chess.board import CANNOT_TELL
from groundling.plugins.perception.chess.heights import measure_heights, median_heights
from groundling.plugins.perception.chess.moves import infer_opponent_move
from groundling.plugins.perception.chess.occupancy import BoardState, ChessPerceiver
from groundling.robot.client import Arm, ArmTimeout, shared_arm
from groundling.trees.threaded import ThreadedStep

if typing.TYPE_CHECKING:
    from groundling.bus.sensors import RGBDFrame

__all__ = ["BEHAVIOURS", "PERCEPTION_KEY", "ChessPerception", "FindBoard", "Moves", "Occupancy", "Pieces", "belief_of"]

log = logging.getLogger("groundling.chess")

PERCEPTION_KEY = "chess.perception"
WAITS = ("settled", "expected", "change")


class ChessPerception:
    """What chess perception keeps between frames in one runtime: the arm client, the tracker, the colours."""

    def __init__(self, arm: Arm, perceiver: ChessPerceiver | None = None) -> None:
        self.arm = arm
        self.perceiver = perceiver or ChessPerceiver()
        self.problem = ""

    def frame(self, camera: str) -> RGBDFrame:
        return self.arm.request_frame(camera)

    def find_board(self, camera: str) -> api.BoardBelief:
        """Find the board afresh in one frame (of the initial position, whose colours settle its half-turn)."""
        return api.BoardBelief.of(self.perceiver.find_board(self.frame(camera)), camera)

    def board(self, camera: str) -> api.BoardBelief | None:
        """Where the tracker last saw the board (None before it was found)."""
        estimate = self.perceiver.tracker.estimate
        return api.BoardBelief.of(estimate, camera) if estimate is not None else None

    def learn_set(self, camera: str, height_frames: int = 3) -> tuple[api.PiecesBelief, api.OccupancyBelief] | None:
        """The set learned from the initial position, and the state seen; None (``problem`` says why) when it cannot be.

        Colours are fitted on one frame; each type's height is the median over
        ``height_frames`` frames (one frame's depth noise moves it by millimetres,
        and a grasp among tall neighbours turns on millimetres).
        """
        frame = self.frame(camera)
        state = self.perceiver.learn_colours(frame)
        if not state.ok:
            self.problem = f"cannot start the game: {state.status.replace('_', ' ')} ({state.reason})"
            return None
        initial = chess.Board()
        expected = api.occupancy_of(initial)
        if not np.array_equal(state.squares, expected):
            wrong = [chess.square_name(int(s)) for s in np.flatnonzero(state.squares != expected)]
            self.problem = f"the board does not show the initial position (squares {', '.join(wrong[:6])} differ)"
            return None
        assert state.estimate is not None
        tables = [measure_heights(frame, state.estimate, initial)]
        tables += [measure_heights(self.frame(camera), state.estimate, initial) for _ in range(height_frames - 1)]
        heights = median_heights(tables)
        return api.PiecesBelief.of(heights, float(frame.stamp), self.perceiver.colours.medians_), belief_of(state, settled=True)

    def look(self, camera: str) -> BoardState:
        """One frame through the tracker: the board state now (maybe ``paused``).

        A frame that does not come in time (a loaded simulator, a slow link) is
        a look that saw nothing new: the last state, not fresh, so a wait goes
        on rather than ends; an aborted arm still raises.
        """
        try:
            frame = self.frame(camera)
        except ArmTimeout as exc:
            last = self.perceiver.last
            squares = last.squares if last is not None else np.zeros(64, np.int8)
            return BoardState(CANNOT_TELL, squares, np.zeros(64), str(exc), last.stamp if last is not None else 0.0, False)
        return self.perceiver.update(frame)

    def settled(
        self, camera: str, *, settle_frames: int, timeout_s: float, expected: np.ndarray | None = None, stop: typing.Callable[[], bool] = lambda: False
    ) -> tuple[BoardState, bool]:
        """The first state seen ``settle_frames`` times in a row with nothing over the board, and whether it settled.

        With ``expected`` (64 colours), returns as soon as one fresh look shows
        it (a look that matches all 64 squares of what is expected is not a
        flicker; a look that differs needs the full run to be believed), or
        the last settled state when ``timeout_s`` runs out.
        """
        deadline = time.monotonic() + timeout_s
        run: list[BoardState] = []
        last: BoardState | None = None
        while True:
            state = self.look(camera)
            if state.ok and state.fresh:
                if expected is not None and np.array_equal(state.squares, expected):
                    return state, True
                run = [s for s in run if np.array_equal(s.squares, state.squares)] + [state]
                if len(run) >= settle_frames:
                    last = state
                    if expected is None or np.array_equal(state.squares, expected):
                        return state, True
            else:
                run = []
            if time.monotonic() > deadline or stop():
                return (last, True) if last is not None else (state, False)
            time.sleep(0.05)


def perception_of(runtime: typing.Any) -> ChessPerception:
    """The runtime's chess perception, made on first use around the shared arm client."""
    if runtime is None:
        raise RuntimeError("chess perception behaviours need the groundling runtime (run them with groundling run or the daemon)")
    arm = shared_arm(runtime)
    return runtime.shared(PERCEPTION_KEY, lambda: ChessPerception(arm))


def belief_of(state: BoardState, settled: bool = False) -> api.OccupancyBelief:
    """The occupancy belief of a perceived board state."""
    return api.OccupancyBelief(
        state.status,
        float(state.stamp),
        np.asarray(state.squares, dtype=np.int8),
        np.asarray(state.confidence, dtype=float),
        state.reason,
        bool(state.fresh),
        settled,
    )


class _PerceptionStep(ThreadedStep):
    """A perception step on the task's worker (with the game's steps: they never overlap); interrupting it
    aborts the arm, so its frame requests end at once."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=self.name)

    def subject(self) -> ChessPerception:
        return perception_of(self.runtime)

    def read(self, key: str) -> typing.Any:
        """The value at ``key`` (a registered key), or None when it is not set."""
        return self.bb.get(key) if self.bb.exists(key) else None

    def update(self) -> Status:
        status = super().update()
        if status == Status.FAILURE:
            log.info("%s failed: %s", self.name, self.feedback_message or "no reason given")
        return status

    def on_cancel(self, subject: typing.Any) -> None:
        subject.arm.abort(f"{self.name} was interrupted")

    def on_resume(self, subject: typing.Any) -> None:
        subject.arm.resume()


class FindBoard(_PerceptionStep):
    """Find the board afresh in a ``camera`` frame (on the initial position, whose colours settle its half-turn)."""

    def __init__(self, name: str, camera: str = "shoulder", board_key: str = api.BOARD) -> None:
        super().__init__(name)
        self.camera, self.board_key = camera, board_key
        self.bb.register_key(key=board_key, access=Access.WRITE)
        self.found: api.BoardBelief | None = None

    def work(self, subject: ChessPerception) -> bool:
        self.found = found = subject.find_board(self.camera)
        if not found.found:
            subject.problem = f"no board in view: {found.status.replace('_', ' ')} ({found.reason})"
        return found.found

    def publish(self, subject: ChessPerception) -> None:
        self.bb.set(self.board_key, self.found, overwrite=True)


class Pieces(_PerceptionStep):
    """Learn the set from the initial position: each side's colour and each piece type's height (from depth).

    FAILURE when the board was not found or does not show the initial position.
    """

    def __init__(
        self,
        name: str,
        camera: str = "shoulder",
        height_frames: int = 3,
        board_key: str = api.BOARD,
        pieces_key: str = api.PIECES,
        occupancy_key: str = api.OCCUPANCY,
    ) -> None:
        super().__init__(name)
        if height_frames < 1:
            raise ValueError("height_frames must be >= 1")
        self.camera, self.height_frames = camera, height_frames
        self.board_key, self.pieces_key, self.occupancy_key = board_key, pieces_key, occupancy_key
        self.bb.register_key(key=board_key, access=Access.READ)
        self.bb.register_key(key=pieces_key, access=Access.WRITE)
        self.bb.register_key(key=occupancy_key, access=Access.WRITE)
        self.board: api.BoardBelief | None = None
        self.learned: api.PiecesBelief | None = None
        self.seen: api.OccupancyBelief | None = None

    def initialise(self) -> None:
        self.board = self.read(self.board_key)
        super().initialise()

    def work(self, subject: ChessPerception) -> bool:
        if self.board is None or not self.board.found:
            subject.problem = "cannot learn the set: the board has not been found"
            return False
        learned = subject.learn_set(self.camera, self.height_frames)
        if learned is None:
            return False
        self.learned, self.seen = learned
        return True

    def publish(self, subject: ChessPerception) -> None:
        self.bb.set(self.pieces_key, self.learned, overwrite=True)
        self.bb.set(self.occupancy_key, self.seen, overwrite=True)


class Occupancy(_PerceptionStep):
    """Which squares hold a white or a black piece, once the view has settled; the tracked board too.

    ``wait_for``: ``settled`` (the first state seen ``settle_frames`` times in
    a row, or at once when it matches ``expected_key``; the last state seen
    after ``timeout_s``), ``expected`` (looks until the board shows
    ``expected_key``, or ``timeout_s`` runs out: the belief says which) or
    ``change`` (a hand came and went and the board settled into something
    other than ``expected_key``, seen twice; FAILURE after ``timeout_s``).
    """

    def __init__(
        self,
        name: str,
        camera: str = "shoulder",
        wait_for: str = "settled",
        settle_frames: int = 2,
        timeout_s: float = 20.0,
        expected_key: str = "",
        occupancy_key: str = api.OCCUPANCY,
        board_key: str = api.BOARD,
    ) -> None:
        super().__init__(name)
        if wait_for not in WAITS:
            raise ValueError(f"wait_for must be one of {', '.join(WAITS)}, not {wait_for!r}")
        if wait_for != "settled" and not expected_key:
            raise ValueError(f"wait_for: {wait_for} needs expected_key (the placement to wait for, or to see change)")
        if settle_frames < 1 or timeout_s < 0:
            raise ValueError("settle_frames must be >= 1 and timeout_s >= 0")
        self.camera, self.wait_for, self.settle_frames, self.timeout_s = camera, wait_for, settle_frames, timeout_s
        self.expected_key, self.occupancy_key, self.board_key = expected_key, occupancy_key, board_key
        if expected_key:
            self.bb.register_key(key=expected_key, access=Access.READ)
        self.bb.register_key(key=occupancy_key, access=Access.WRITE)
        self.bb.register_key(key=board_key, access=Access.WRITE)
        self.expected: np.ndarray | None = None
        self.seen: api.OccupancyBelief | None = None
        self.board: api.BoardBelief | None = None

    def initialise(self) -> None:
        placement = self.read(self.expected_key) if self.expected_key else None
        self.expected = api.occupancy_of(placement) if placement else None
        super().initialise()

    def work(self, subject: ChessPerception) -> bool:
        state, settled = self._wait(subject)
        self.seen = belief_of(state, settled)
        self.board = subject.board(self.camera)
        if self.wait_for == "change" and not settled:
            subject.problem = f"the opponent has not moved for {self.timeout_s:.0f} s"
            return False
        return True

    def _wait(self, subject: ChessPerception) -> tuple[BoardState, bool]:
        stop = self.cancelled.is_set
        if self.wait_for == "settled":
            return subject.settled(self.camera, settle_frames=self.settle_frames, timeout_s=self.timeout_s, expected=self.expected, stop=stop)
        deadline = time.monotonic() + self.timeout_s
        assert self.expected is not None
        while True:
            if self.wait_for == "expected":
                state, settled = subject.settled(
                    self.camera, settle_frames=self.settle_frames, timeout_s=min(5.0, self.timeout_s), expected=self.expected, stop=stop
                )
                if (state.ok and np.array_equal(state.squares, self.expected)) or time.monotonic() > deadline or stop():
                    return state, settled
            else:
                state, settled = subject.settled(self.camera, settle_frames=self.settle_frames, timeout_s=5.0, stop=stop)
                if state.ok and settled and not np.array_equal(state.squares, self.expected):
                    again, settled = subject.settled(self.camera, settle_frames=self.settle_frames, timeout_s=5.0, stop=stop)
                    if again.ok and settled and np.array_equal(again.squares, state.squares):  # a piece half set down flickers
                        return again, True
                if time.monotonic() > deadline or stop():
                    return state, False

    def publish(self, subject: ChessPerception) -> None:
        self.bb.set(self.occupancy_key, self.seen, overwrite=True)
        if self.board is not None:
            self.bb.set(self.board_key, self.board, overwrite=True)


class Moves(_PerceptionStep):
    """The move that turned ``position_key`` (the game so far, a FEN) into the occupancy seen (quick: on the tick)."""

    threaded = False

    def __init__(self, name: str, occupancy_key: str = api.OCCUPANCY, position_key: str = api.POSITION, move_key: str = api.MOVE) -> None:
        super().__init__(name)
        self.occupancy_key, self.position_key, self.move_key = occupancy_key, position_key, move_key
        self.bb.register_key(key=occupancy_key, access=Access.READ)
        self.bb.register_key(key=position_key, access=Access.READ)
        self.bb.register_key(key=move_key, access=Access.WRITE)
        self.inferred: api.MoveBelief | None = None

    def work(self, subject: ChessPerception) -> bool:
        seen, fen = self.read(self.occupancy_key), self.read(self.position_key)
        if seen is None or not fen:
            self.feedback_message = f"needs {self.occupancy_key} and {self.position_key} on the blackboard"
            return False
        board = chess.Board(fen)
        inference, astray = infer_opponent_move(board, seen.squares)
        self.inferred = api.MoveBelief(
            inference.kind,
            fen,
            seen.stamp,
            inference.move.uci() if inference.move else "",
            tuple(m.uci() for m in inference.candidates),
            inference.seen,
            tuple(astray),
        )
        return True

    def publish(self, subject: ChessPerception) -> None:
        self.bb.set(self.move_key, self.inferred, overwrite=True)


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "find_board": FindBoard,
    "pieces": Pieces,
    "occupancy": Occupancy,
    "moves": Moves,
}
