"""The simulated human opponent: a person across the board, on the world side.

It does what the robot's opponent does at a real board, through the world
client (it may read the simulator: it is the person, not the robot):

* when the game says it is the opponent's turn (a ``turn``
  :class:`~groundling.plugins.actuators.chessplay.events.ChessEvent`), it
  picks a move with its own engine and makes it with its hand: the hand comes
  over the board (hiding part of it from the robot's camera) while pieces are
  lifted and set down, a little off their squares' centres and turned, as
  people put them;
* at ``illegal_rate`` it makes an illegal move instead, one that no legal move
  could be mistaken for from the squares' colours alone (a person moving a
  bishop like a rook) — the robot must catch every one;
* when asked (``intervention``, ``illegal``) it makes the board look like the
  placement it is given, again with its hand over the board.

:func:`world_placement` reads the position the world really holds (for
referees and evaluations: which piece stands upright on which square).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import queue
import threading
import time
import typing

import chess
import numpy as np

from groundling.bus.codec import decode
from groundling.bus.session import Bus
from groundling.plugins.actuators.simarm import chess_sets
from groundling.plugins.actuators.simarm.chess_sets import BoardPose, ChessSetSpec
from groundling.plugins.actuators.simarm.world import WorldClient

__all__ = ["HumanSettings", "SimHuman", "illegal_moves", "world_placement"]

log = logging.getLogger("groundling.simhuman")

# When asked to put the board right, a person also centres a piece standing this far (in squares) from its
# square's centre: a rook pushed to the edge of a1 by a finger leans over b1, and the camera rightly sees b1 taken.
FIX_CENTRE_FRACTION = 0.25


@dataclasses.dataclass
class HumanSettings:
    """How the simulated person plays: strength, care in placing, and how often it cheats by mistake."""

    illegal_rate: float = 0.0
    illegal_first: int = 0  # the first N moves are illegal whatever the rate (tests, demonstrations)
    offset_m: float = 0.008
    turn_rad: float = 0.6
    hand_seconds: float = 0.6
    skill: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.illegal_rate <= 1.0:
            raise ValueError(f"illegal_rate must be between 0 and 1, got {self.illegal_rate}")
        if not 0.0 <= self.offset_m <= 0.02:
            raise ValueError(f"offset_m must be between 0 and 0.02 m, got {self.offset_m}")


def _upright(orientation: typing.Sequence[float], max_tilt_rad: float = 0.35) -> bool:
    x, y, _, _ = orientation
    return 1.0 - 2.0 * (x * x + y * y) > math.cos(max_tilt_rad)


def _letter(oid: str) -> str:
    return oid.rsplit("_", 1)[-1]


def world_placement(world: WorldClient, spec: ChessSetSpec, pose: BoardPose) -> chess.BaseBoard:
    """The position the world holds: each upright piece on the square under its foot (fallen pieces are not on a square)."""
    board = chess.BaseBoard(None)
    s = spec.board.square_m
    for item in world.list():
        if not item["id"].startswith("piece_") or not _upright(item["orientation"]):
            continue
        x, y, z = pose.to_board(np.asarray(item["position"], dtype=float))[0]
        f, r = int(np.floor(x / s + 4)), int(np.floor(y / s + 4))
        if 0 <= f < 8 and 0 <= r < 8 and abs(z) < 0.01:
            board.set_piece_at(chess.square(f, r), chess.Piece.from_symbol(_letter(item["id"])))
    return board


def _occupancy(board: chess.BaseBoard) -> tuple[int, int]:
    return int(board.occupied_co[chess.WHITE]), int(board.occupied_co[chess.BLACK])


def illegal_moves(board: chess.Board, *, max_distance: int = 2) -> list[chess.Move]:
    """Moves of the side to move that are not legal and whose squares' colours match no legal move's.

    Short moves only (at most ``max_distance`` files and ranks), as a person's
    slip would be; the robot sees colours, not types, so an illegal move that
    looks like a legal one would not be a fair test.
    """
    legal = set()
    for move in board.legal_moves:
        after = board.copy(stack=False)
        after.push(move)
        legal.add(_occupancy(after))
    own = board.occupied_co[board.turn]
    out = []
    for source in chess.scan_forward(own):
        piece = board.piece_at(source)
        assert piece is not None
        for target in chess.SQUARES:
            if target == source or own & chess.BB_SQUARES[target]:
                continue
            if max(abs(chess.square_file(target) - chess.square_file(source)), abs(chess.square_rank(target) - chess.square_rank(source))) > max_distance:
                continue
            move = chess.Move(source, target)
            if board.is_legal(move) or (piece.piece_type == chess.PAWN and chess.square_rank(target) in (0, 7)):
                continue
            slipped = chess.BaseBoard(board.board_fen())
            slipped.remove_piece_at(source)
            slipped.set_piece_at(target, piece)
            if _occupancy(slipped) not in legal:
                out.append(move)
    return out


class SimHuman:
    """A person playing the robot through the world client, driven by the game's chess events.

    ``start()`` subscribes to ``event/chess`` on ``bus`` and handles events in
    order on its own thread; ``stop()`` ends it. ``log`` records what it did
    (``("move", uci)``, ``("illegal", uci)``, ``("fix", placement)``).
    """

    def __init__(self, bus: Bus, world: WorldClient, spec: ChessSetSpec, pose: BoardPose, settings: HumanSettings | None = None) -> None:
        from groundling.plugins.actuators.chessplay.engines import BuiltinEngine

        self.bus, self.world, self.spec, self.pose = bus, world, spec, pose
        self.settings = settings or HumanSettings()
        self.rng = np.random.default_rng(self.settings.seed)
        self.engine = BuiltinEngine(skill=self.settings.skill, seed=self.settings.seed)
        self.log: list[tuple[str, str]] = []
        self.errors: list[str] = []
        self._events: queue.Queue[typing.Any] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._subscriber: typing.Any = None
        self._spawned = 0

    # -- running ----------------------------------------------------------------------

    def start(self) -> SimHuman:
        from groundling.plugins.actuators.chessplay.events import CHESS_EVENT_KEY

        self._subscriber = self.bus.subscribe(CHESS_EVENT_KEY, lambda _key, payload: self._events.put(payload))
        self._thread = threading.Thread(target=self._run, name="groundling-simhuman", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._events.put(None)
        if self._thread is not None:
            self._thread.join(timeout=30)
        if self._subscriber is not None:
            self._subscriber.undeclare()

    def _run(self) -> None:
        from groundling.plugins.actuators.chessplay.events import ChessEvent

        while (payload := self._events.get()) is not None:
            try:
                event = decode(payload, ChessEvent)
                log.info("the person hears %s (%s)", event.kind, event.placement or event.fen)
                if event.kind == "turn":
                    self.play(chess.Board(event.fen))
                elif event.kind in ("intervention", "illegal"):
                    self.fix(event.placement)
            except Exception as exc:  # a person who fails just stops; the game times out and says so
                self.errors.append(f"{type(exc).__name__}: {exc}")
                log.warning("the simulated person could not act: %s", exc)

    # -- playing ----------------------------------------------------------------------

    def choose(self, board: chess.Board) -> tuple[chess.Move, bool]:
        """The move to make and whether it is (on purpose, at ``illegal_rate``) illegal."""
        slip = self.rng.random() < self.settings.illegal_rate if self.settings.illegal_rate > 0 else False
        if slip or sum(kind == "illegal" for kind, _ in self.log) < self.settings.illegal_first:
            candidates = illegal_moves(board)
            if candidates:
                return candidates[int(self.rng.integers(len(candidates)))], True
        return self.engine.play(board), False

    def play(self, board: chess.Board) -> chess.Move:
        """Choose a move in ``board`` and make it on the physical board."""
        move, illegal = self.choose(board)
        self.make(board, move)
        self.log.append(("illegal" if illegal else "move", move.uci()))
        log.info("the person made %s move %s", "an illegal" if illegal else "the", move.uci())
        return move

    def _hand(self, square: int) -> None:
        self._clear_hand()
        height = max(chess_sets.piece_height(self.spec, t) for t in chess.PIECE_TYPES) + 0.03
        self.world.spawn(*chess_sets.hand_objects(self.spec, self.pose, square, height=height))

    def _clear_hand(self) -> None:
        hand = [o["id"] for o in self.world.list() if o["id"].startswith("hand_")]
        if hand:
            self.world.remove(*hand)

    def _pause(self) -> None:
        time.sleep(self.settings.hand_seconds)

    def _new_id(self, symbol: str, taken: set[str]) -> str:
        for square in chess.SQUARES:
            oid = chess_sets.piece_id(square, symbol)
            if oid not in taken:
                return oid
        raise RuntimeError(f"no free object id for another {symbol}")

    def _set_down(self, oid: str, square: int, symbol: str) -> None:
        """Put piece ``oid`` on ``square`` the way a person does: near the centre, turned a little."""
        offset = self.rng.uniform(-self.settings.offset_m, self.settings.offset_m, 2)
        turn = float(self.rng.uniform(-self.settings.turn_rad, self.settings.turn_rad))
        spec = chess_sets.piece_spec(self.spec, self.pose, square, symbol, offset_board=offset, turn=turn, oid=oid)
        self.world.move(oid, spec.position, spec.orientation)

    def make(self, board: chess.Board, move: chess.Move) -> None:
        """Make ``move`` (legal or not) with the hand over the board: captures off, castling's rook, promotion's new piece."""
        listing = self.world.list()
        at = chess_sets.pieces_by_square(self.spec, self.pose, listing)
        taken = {o["id"] for o in listing}
        mover = board.piece_at(move.from_square)
        if mover is None or move.from_square not in at:
            raise RuntimeError(f"there is no piece on {chess.square_name(move.from_square)} to move")
        self._hand(move.from_square)
        self._pause()
        captured = move.to_square
        if board.is_legal(move) and board.is_en_passant(move):
            captured = move.to_square + (-8 if board.turn == chess.WHITE else 8)
        if captured in at:
            self.world.remove(at[captured])
        if move.promotion:
            self.world.remove(at[move.from_square])
            symbol = chess.Piece(move.promotion, mover.color).symbol()
            new = chess_sets.piece_spec(self.spec, self.pose, move.to_square, symbol, oid=self._new_id(symbol, taken))
            self.world.spawn(new)
        else:
            self._set_down(at[move.from_square], move.to_square, mover.symbol())
        if board.is_legal(move) and board.is_castling(move):
            rank = chess.square_rank(move.from_square)
            kingside = board.is_kingside_castling(move)
            rook_from, rook_to = chess.square(7 if kingside else 0, rank), chess.square(5 if kingside else 3, rank)
            self._set_down(at[rook_from], rook_to, chess.Piece(chess.ROOK, mover.color).symbol())
        self._hand(move.to_square)
        self._pause()
        self._clear_hand()

    def fix(self, placement: str) -> None:
        """Make the board look like ``placement`` (a FEN placement field): what a person does when the robot asks."""
        wanted = chess.BaseBoard(placement.split()[0])
        self._hand(chess.E4)
        self._pause()
        listing = self.world.list()
        s = self.spec.board.square_m
        reach = 4 * s + self.spec.board.border_m + 0.02
        wrong, at = [], {}
        for item in listing:
            oid = item["id"]
            if not oid.startswith("piece_"):
                continue
            x, y, z = self.pose.to_board(np.asarray(item["position"], dtype=float))[0]
            if abs(x) > reach or abs(y) > reach:
                continue  # off the board: the robot's graveyard and spares are its own business
            f, r = int(np.floor(x / s + 4)), int(np.floor(y / s + 4))
            square = chess.square(f, r) if 0 <= f < 8 and 0 <= r < 8 else None
            piece = wanted.piece_at(square) if square is not None else None
            off_centre = math.hypot(x - (f - 3.5) * s, y - (r - 3.5) * s) > FIX_CENTRE_FRACTION * s  # a person centres it
            if (
                square is None
                or not _upright(item["orientation"])
                or abs(z) > 0.01
                or piece is None
                or piece.symbol() != _letter(oid)
                or square in at
                or off_centre
            ):
                wrong.append(oid)
            else:
                at[square] = oid
        if wrong:
            self.world.remove(*wrong)
        taken = {o["id"] for o in listing} - set(wrong)
        spawns = []
        for square, piece in wanted.piece_map().items():
            if square not in at:
                oid = self._new_id(piece.symbol(), taken)
                taken.add(oid)
                spawns.append(chess_sets.piece_spec(self.spec, self.pose, square, piece.symbol(), oid=oid))
        if spawns:
            self.world.spawn(*spawns)
        self._pause()
        self._clear_hand()
        self.log.append(("fix", wanted.board_fen()))
        log.info("the person set the board to %s (%d pieces taken off, %d put on)", wanted.board_fen(), len(wrong), len(spawns))
