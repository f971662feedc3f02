"""Chess engines the robot plays with: Stockfish or GNU Chess over UCI, or our own.

The robot needs one thing from an engine: given the position on the board, a
legal move, soon, at a strength that suits the person across the table. Debian
ships Stockfish and GNU Chess in ``/usr/games`` (which is often not on
``PATH``); when neither is installed, or one crashes mid-game, the robot keeps
playing with :class:`BuiltinEngine`, a small alpha-beta searcher written here,
rather than stopping the game. Every fall-back says so in one ``notice:`` line
on standard error.

This module holds:

- :class:`EngineSettings` — which engine, how strong, how long to think;
- :func:`open_engine` — settings to a running :class:`Engine`;
- :class:`Engine` — the interface: ``name``, ``play(board)``, ``close()``,
  usable as a context manager;
- :class:`UciEngine` — an external UCI engine through python-chess;
- :class:`BuiltinEngine` — negamax with alpha-beta, iterative deepening,
  quiescence on captures, MVV-LVA ordering, material and piece-square tables.

Strength is one scale, ``skill`` 0..20 (Stockfish's own ``Skill Level``
range), mapped onto each engine: Stockfish takes it as ``Skill Level``;
GNU Chess has no strength option, so skill limits its search depth; the
built-in engine searches shallower and adds seeded noise to its choice.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import Self

import chess
import chess.engine

ENGINE_NAMES = ("auto", "stockfish", "gnuchess", "builtin")
"""The engine names :class:`EngineSettings` accepts besides a path to a UCI binary."""

GAMES_DIR = Path("/usr/games")
"""Where Debian installs chess engines; searched after ``PATH``."""

MAX_SKILL = 20


def notice(text: str) -> None:
    """Tell the operator, in one line on standard error, that something was substituted."""
    print(f"notice: {text}", file=sys.stderr, flush=True)


# -- settings ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class EngineSettings:
    """Which engine to play with and how strongly.

    ``name`` is ``auto`` (Stockfish, else GNU Chess, else built-in),
    ``stockfish``, ``gnuchess``, ``builtin`` or a path to a UCI binary.
    ``skill`` runs from 0 (a beginner) to 20 (full strength); ``movetime_s``
    is the thinking time per move; ``depth``, when set, also caps the search
    depth in plies. ``seed`` makes the built-in engine's choices repeatable.

    The built-in engine bounds its work per move by a node budget that grows
    with skill, not by the clock, so that a seed gives the same move on a busy
    machine as on an idle one; for it ``movetime_s`` only sets the wall-clock
    safety net (five times ``movetime_s``, at least 1.5 s).
    """

    name: str = "auto"
    skill: int = 5
    movetime_s: float = 0.2
    depth: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError("engine name must be a non-empty string")
        if self.name not in ENGINE_NAMES and not _looks_like_path(self.name):
            raise ValueError(f"unknown engine {self.name!r}: expected one of {', '.join(ENGINE_NAMES)} or a path to a UCI engine")
        if isinstance(self.skill, bool) or not isinstance(self.skill, int) or not 0 <= self.skill <= MAX_SKILL:
            raise ValueError(f"skill must be an integer from 0 to {MAX_SKILL}, got {self.skill!r}")
        if isinstance(self.movetime_s, bool) or not isinstance(self.movetime_s, (int, float)) or not math.isfinite(self.movetime_s) or self.movetime_s <= 0:
            raise ValueError(f"movetime_s must be a positive number of seconds, got {self.movetime_s!r}")
        if self.depth is not None and (isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1):
            raise ValueError(f"depth must be a positive integer or None, got {self.depth!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")


def _looks_like_path(name: str) -> bool:
    return os.sep in name or name.startswith(".") or Path(name).is_file()


# -- the interface ---------------------------------------------------------------------------


class Engine(abc.ABC):
    """Something that answers a position with a legal move; close it when the game ends."""

    name: str

    @abc.abstractmethod
    def play(self, board: chess.Board) -> chess.Move:
        """Return a legal move for the side to move; ``board`` is left as it was.

        Raises ``ValueError`` when the side to move has no legal move.
        """

    def close(self) -> None:  # noqa: B027 - optional: an engine without a process has nothing to release
        """Release the engine (stop its process); closing twice is harmless."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"


def _require_moves(board: chess.Board) -> None:
    if not any(board.legal_moves):
        raise ValueError(f"no legal move in {board.fen()!r}: the game is over")


# -- opening an engine --------------------------------------------------------------------------


def find_binary(program: str) -> str | None:
    """The path of ``program`` on ``PATH`` or in ``/usr/games``, or None."""
    found = shutil.which(program)
    if found:
        return found
    candidate = GAMES_DIR / program
    if candidate.is_file() and os.access(candidate, os.X_OK):
        return str(candidate)
    return None


def open_engine(settings: EngineSettings | None = None) -> Engine:
    """Start the engine ``settings`` names; fall back to the built-in one, with a notice, when it is absent.

    A path that is not an executable UCI engine is a mistake worth stopping
    for, so it raises ``ValueError``; a well-known engine that is simply not
    installed (or fails to start) is replaced by :class:`BuiltinEngine`.
    """
    settings = settings or EngineSettings()
    name = settings.name
    if name == "builtin":
        return _builtin(settings)
    if name == "auto":
        for program in ("stockfish", "gnuchess"):
            path = find_binary(program)
            if path is not None:
                engine = _start_known(program, path, settings)
                if engine is not None:
                    return engine
        notice("no stockfish or gnuchess found; using the built-in engine")
        return _builtin(settings)
    if name in ("stockfish", "gnuchess"):
        path = find_binary(name)
        if path is None:
            notice(f"{name} not found; using the built-in engine")
            return _builtin(settings)
        return _start_known(name, path, settings) or _builtin(settings)
    return _start_path(name, settings)


def _builtin(settings: EngineSettings) -> BuiltinEngine:
    return BuiltinEngine(skill=settings.skill, seed=settings.seed, depth=settings.depth, movetime_s=settings.movetime_s)


def _start_known(program: str, path: str, settings: EngineSettings) -> UciEngine | None:
    """Start Stockfish or GNU Chess; None, after a notice, when it will not start."""
    command = [path, "--uci"] if program == "gnuchess" else [path]
    try:
        return UciEngine(program, command, settings)
    except (chess.engine.EngineError, OSError, TimeoutError) as exc:
        notice(f"{program} at {path} did not start ({_reason(exc)}); using the built-in engine")
        return None


def _start_path(path: str, settings: EngineSettings) -> UciEngine:
    binary = Path(path)
    if not binary.is_file() or not os.access(binary, os.X_OK):
        raise ValueError(f"no executable UCI engine at {path!r}")
    command = [str(binary), "--uci"] if binary.name.startswith("gnuchess") else [str(binary)]
    try:
        return UciEngine(binary.name, command, settings)
    except (chess.engine.EngineError, OSError, TimeoutError) as exc:
        raise ValueError(f"{path!r} did not start as a UCI engine: {_reason(exc)}") from None


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


# -- UCI engines ------------------------------------------------------------------------------------


def uci_options(skill: int, available: set[str]) -> dict[str, int | bool]:
    """The UCI options that set ``skill``, limited to the options it announces.

    Stockfish's ``Skill Level`` covers 0..20 directly (``UCI_Elo`` starts at
    1350, too strong for a beginner, so it is not used). GNU Chess has no
    strength option; its strength is limited through depth instead.
    """
    options: dict[str, int | bool] = {}
    if "Skill Level" in available:
        options["Skill Level"] = skill
    if "Threads" in available:
        options["Threads"] = 1  # the machine is shared with the simulator and perception
    return options


def uci_limit(settings: EngineSettings, has_skill_option: bool) -> chess.engine.Limit:
    """The search limit for one move: the thinking time, and a depth cap where skill needs one."""
    depth = settings.depth
    if not has_skill_option and settings.skill < MAX_SKILL:
        skill_depth = 1 + settings.skill // 2  # skill 0 -> 1 ply, 10 -> 6 plies, 19 -> 10 plies
        depth = skill_depth if depth is None else min(depth, skill_depth)
    return chess.engine.Limit(time=settings.movetime_s, depth=depth)


class UciEngine(Engine):
    """An external UCI engine; if its process dies mid-game the built-in engine takes over."""

    def __init__(self, name: str, command: list[str], settings: EngineSettings, *, timeout_s: float = 10.0) -> None:
        self.name = name
        self.command = command
        self.settings = settings
        # GNU Chess 6.2.7 answers UCI "quit" with a segmentation fault (a core file where
        # cores are enabled), or hangs when quit comes early: it is stopped by a signal instead.
        self.polite_quit = not Path(command[0]).name.startswith("gnuchess")
        self._uci: chess.engine.SimpleEngine | None = chess.engine.SimpleEngine.popen_uci(
            command, timeout=timeout_s, stderr=subprocess.DEVNULL
        )  # GNU Chess chatters on stderr
        self._fallback: BuiltinEngine | None = None
        try:
            announced = set(self._uci.options)
            self._uci.configure(uci_options(settings.skill, announced))
        except (chess.engine.EngineError, TimeoutError):
            self._uci.close()
            raise
        self.limit = uci_limit(settings, "Skill Level" in announced)

    @property
    def pid(self) -> int | None:
        """The engine's process id, while it runs."""
        return None if self._uci is None else self._uci.transport.get_pid()

    def play(self, board: chess.Board) -> chess.Move:
        _require_moves(board)
        if self._fallback is None:
            if self._uci is None:
                raise RuntimeError(f"the {self.name} engine is closed")
            try:
                move = self._uci.play(board, self.limit).move
            except (chess.engine.EngineError, TimeoutError, OSError) as exc:
                self._give_up(f"{self.name} stopped answering ({_reason(exc)})")
            else:
                if move is not None and board.is_legal(move):
                    return move
                self._give_up(f"{self.name} answered {move} which is not a legal move")
        assert self._fallback is not None
        return self._fallback.play(board)

    def _give_up(self, why: str) -> None:
        notice(f"{why}; the built-in engine plays on")
        self.close()
        self._fallback = _builtin(self.settings)
        self.name = f"builtin (after {self.name})"

    def close(self) -> None:
        uci, self._uci = self._uci, None
        if uci is None:
            return
        try:
            if self.polite_quit:
                uci.quit()
        except (chess.engine.EngineError, TimeoutError, OSError, RuntimeError):
            pass
        finally:
            uci.close()  # kills the process if it is still there


# -- the built-in engine -------------------------------------------------------------------------

MATE = 100_000
"""Score of being mated at the root; a mate ``n`` plies away scores ``MATE - n``."""

_INF = 10 * MATE

PIECE_VALUE = {chess.PAWN: 100, chess.KNIGHT: 320, chess.BISHOP: 330, chess.ROOK: 500, chess.QUEEN: 900, chess.KING: 0}

# Piece-square tables (Michniewski's "simplified evaluation function"), written as a
# board diagram from White's side: the first row is rank 8. White's square s reads
# entry s ^ 56, Black's reads entry s (the diagram mirrored).
_PST_DIAGRAMS: dict[int, tuple[int, ...]] = {
    chess.PAWN: (
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        50,
        50,
        50,
        50,
        50,
        50,
        50,
        50,
        10,
        10,
        20,
        30,
        30,
        20,
        10,
        10,
        5,
        5,
        10,
        25,
        25,
        10,
        5,
        5,
        0,
        0,
        0,
        20,
        20,
        0,
        0,
        0,
        5,
        -5,
        -10,
        0,
        0,
        -10,
        -5,
        5,
        5,
        10,
        10,
        -20,
        -20,
        10,
        10,
        5,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    ),
    chess.KNIGHT: (
        -50,
        -40,
        -30,
        -30,
        -30,
        -30,
        -40,
        -50,
        -40,
        -20,
        0,
        0,
        0,
        0,
        -20,
        -40,
        -30,
        0,
        10,
        15,
        15,
        10,
        0,
        -30,
        -30,
        5,
        15,
        20,
        20,
        15,
        5,
        -30,
        -30,
        0,
        15,
        20,
        20,
        15,
        0,
        -30,
        -30,
        5,
        10,
        15,
        15,
        10,
        5,
        -30,
        -40,
        -20,
        0,
        5,
        5,
        0,
        -20,
        -40,
        -50,
        -40,
        -30,
        -30,
        -30,
        -30,
        -40,
        -50,
    ),
    chess.BISHOP: (
        -20,
        -10,
        -10,
        -10,
        -10,
        -10,
        -10,
        -20,
        -10,
        0,
        0,
        0,
        0,
        0,
        0,
        -10,
        -10,
        0,
        5,
        10,
        10,
        5,
        0,
        -10,
        -10,
        5,
        5,
        10,
        10,
        5,
        5,
        -10,
        -10,
        0,
        10,
        10,
        10,
        10,
        0,
        -10,
        -10,
        10,
        10,
        10,
        10,
        10,
        10,
        -10,
        -10,
        5,
        0,
        0,
        0,
        0,
        5,
        -10,
        -20,
        -10,
        -10,
        -10,
        -10,
        -10,
        -10,
        -20,
    ),
    chess.ROOK: (
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        5,
        10,
        10,
        10,
        10,
        10,
        10,
        5,
        -5,
        0,
        0,
        0,
        0,
        0,
        0,
        -5,
        -5,
        0,
        0,
        0,
        0,
        0,
        0,
        -5,
        -5,
        0,
        0,
        0,
        0,
        0,
        0,
        -5,
        -5,
        0,
        0,
        0,
        0,
        0,
        0,
        -5,
        -5,
        0,
        0,
        0,
        0,
        0,
        0,
        -5,
        0,
        0,
        0,
        5,
        5,
        0,
        0,
        0,
    ),
    chess.QUEEN: (
        -20,
        -10,
        -10,
        -5,
        -5,
        -10,
        -10,
        -20,
        -10,
        0,
        0,
        0,
        0,
        0,
        0,
        -10,
        -10,
        0,
        5,
        5,
        5,
        5,
        0,
        -10,
        -5,
        0,
        5,
        5,
        5,
        5,
        0,
        -5,
        0,
        0,
        5,
        5,
        5,
        5,
        0,
        -5,
        -10,
        5,
        5,
        5,
        5,
        5,
        0,
        -10,
        -10,
        0,
        5,
        0,
        0,
        0,
        0,
        -10,
        -20,
        -10,
        -10,
        -5,
        -5,
        -10,
        -10,
        -20,
    ),
    chess.KING: (  # middle game: stay castled
        -30,
        -40,
        -40,
        -50,
        -50,
        -40,
        -40,
        -30,
        -30,
        -40,
        -40,
        -50,
        -50,
        -40,
        -40,
        -30,
        -30,
        -40,
        -40,
        -50,
        -50,
        -40,
        -40,
        -30,
        -30,
        -40,
        -40,
        -50,
        -50,
        -40,
        -40,
        -30,
        -20,
        -30,
        -30,
        -40,
        -40,
        -30,
        -30,
        -20,
        -10,
        -20,
        -20,
        -20,
        -20,
        -20,
        -20,
        -10,
        20,
        20,
        0,
        0,
        0,
        0,
        20,
        20,
        20,
        30,
        10,
        0,
        0,
        10,
        30,
        20,
    ),
}
_KING_ENDGAME_DIAGRAM = (  # end game: walk to the centre
    -50,
    -40,
    -30,
    -20,
    -20,
    -30,
    -40,
    -50,
    -30,
    -20,
    -10,
    0,
    0,
    -10,
    -20,
    -30,
    -30,
    -10,
    20,
    30,
    30,
    20,
    -10,
    -30,
    -30,
    -10,
    30,
    40,
    40,
    30,
    -10,
    -30,
    -30,
    -10,
    30,
    40,
    40,
    30,
    -10,
    -30,
    -30,
    -10,
    20,
    30,
    30,
    20,
    -10,
    -30,
    -30,
    -30,
    0,
    0,
    0,
    0,
    -30,
    -30,
    -50,
    -30,
    -30,
    -30,
    -30,
    -30,
    -30,
    -50,
)


def _tables(piece_type: int, diagram: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Material plus placement for every square, for White and for Black."""
    value = PIECE_VALUE[piece_type]
    white = tuple(value + diagram[square ^ 56] for square in chess.SQUARES)
    black = tuple(value + diagram[square] for square in chess.SQUARES)
    return white, black


_MIDDLE = {pt: _tables(pt, diagram) for pt, diagram in _PST_DIAGRAMS.items()}
_END = {**_MIDDLE, chess.KING: _tables(chess.KING, _KING_ENDGAME_DIAGRAM)}
_ENDGAME_MATERIAL = 2 * (PIECE_VALUE[chess.ROOK] + PIECE_VALUE[chess.BISHOP])
"""Below this much non-pawn material on the board (both sides together) kings come out."""


def evaluate(board: chess.Board) -> int:
    """Material and placement in centipawns, from the side to move's point of view.

    This runs at every leaf, so it walks bitboards inline instead of calling
    ``piece_map()``: it is most of the engine's time.
    """
    popcount = chess.popcount
    officers = (
        PIECE_VALUE[chess.KNIGHT] * popcount(board.knights)
        + PIECE_VALUE[chess.BISHOP] * popcount(board.bishops)
        + PIECE_VALUE[chess.ROOK] * popcount(board.rooks)
        + PIECE_VALUE[chess.QUEEN] * popcount(board.queens)
    )
    tables = _END if officers <= _ENDGAME_MATERIAL else _MIDDLE
    white_men, black_men = board.occupied_co[chess.WHITE], board.occupied_co[chess.BLACK]
    score = 0
    for piece_type, mask in (
        (chess.PAWN, board.pawns),
        (chess.KNIGHT, board.knights),
        (chess.BISHOP, board.bishops),
        (chess.ROOK, board.rooks),
        (chess.QUEEN, board.queens),
        (chess.KING, board.kings),
    ):
        white_table, black_table = tables[piece_type]
        bits = mask & white_men
        while bits:
            low = bits & -bits
            score += white_table[low.bit_length() - 1]
            bits ^= low
        bits = mask & black_men
        while bits:
            low = bits & -bits
            score -= black_table[low.bit_length() - 1]
            bits ^= low
    return score if board.turn == chess.WHITE else -score


@dataclasses.dataclass(frozen=True)
class SearchBudget:
    """How hard the built-in engine thinks at one skill.

    ``nodes`` bounds the work deterministically, so a seeded engine plays the
    same move on a busy machine as on an idle one; ``seconds`` is only the
    safety net that keeps the robot from stalling when the machine is very slow.
    ``noise_cp`` is the spread of the seeded random bonus added to each root
    move's score: the weaker the skill, the likelier a slightly worse move.
    """

    depth: int
    nodes: int
    seconds: float
    noise_cp: int
    quiescence_plies: int = 6

    @classmethod
    def for_skill(cls, skill: int, depth: int | None = None, movetime_s: float = 0.2) -> SearchBudget:
        skill_depth = 1 if skill <= 2 else 2 if skill <= 9 else 3 if skill <= 15 else 4
        return cls(
            depth=skill_depth if depth is None else depth,
            nodes=2_000 + 600 * skill,
            seconds=max(1.5, 5 * movetime_s),
            noise_cp=(MAX_SKILL - skill) * 4,
        )


class _OutOfBudget(Exception):
    """Raised inside the search when the node or time budget is spent."""


class BuiltinEngine(Engine):
    """A small alpha-beta engine in pure Python, always available, repeatable for a seed.

    Strong enough to punish a hanging piece and to see short mates, weak
    enough (at low skill) for a beginner, and quick: a few thousand nodes per
    move, because python-chess move generation is the bottleneck. Choices are
    a function of the position, the skill and the seed only — not of the
    order of earlier calls — so a replayed game replays exactly.
    """

    def __init__(self, skill: int = 5, seed: int = 0, *, depth: int | None = None, movetime_s: float = 0.2) -> None:
        EngineSettings(name="builtin", skill=skill, movetime_s=movetime_s, depth=depth, seed=seed)  # validates
        self.name = "builtin"
        self.skill = skill
        self.seed = seed
        self.budget = SearchBudget.for_skill(skill, depth, movetime_s)
        self.nodes = 0
        self.depth_reached = 0
        self._deadline = 0.0
        self._killers: list[list[chess.Move]] = []

    def play(self, board: chess.Board) -> chess.Move:
        _require_moves(board)
        return self.search(board.copy())[0]

    def search(self, board: chess.Board) -> tuple[chess.Move, int]:
        """Best move and its score (centipawns, side to move) by iterative deepening; ``board`` is searched in place."""
        budget = self.budget
        rng = random.Random(f"{self.seed}:{board.fen()}")
        moves = list(board.legal_moves)
        noise = {move: rng.randint(-budget.noise_cp, budget.noise_cp) for move in moves}
        self.nodes = 0
        self.depth_reached = 0
        self._deadline = time.monotonic() + budget.seconds
        self._killers = [[] for _ in range(budget.depth + budget.quiescence_plies + 8)]
        order = self._ordered(board, moves, 0)
        scores: dict[chess.Move, int] = {}
        for depth in range(1, budget.depth + 1):
            done: dict[chess.Move, int] = {}
            try:
                self._root(board, order, depth, budget.noise_cp, done)
            except _OutOfBudget:
                if done:  # the previous best is searched first, so a partial iteration still improves on it
                    scores = done
                break
            scores = done
            self.depth_reached = depth
            order = sorted(order, key=lambda m: -scores[m])
            if scores[order[0]] >= MATE - depth:
                break  # a forced mate is found: nothing deeper can beat it
        if not scores:  # not even one root move fitted into the budget
            return order[0], 0
        best = max(scores, key=lambda m: scores[m] + noise[m])
        return best, scores[best]

    def _root(self, board: chess.Board, order: list[chess.Move], depth: int, noise_cp: int, scores: dict[chess.Move, int]) -> None:
        """Score root moves into ``scores``, exactly for every move that noise could still make the choice."""
        best = -_INF
        for move in order:
            floor = best - 2 * noise_cp if best > -_INF else -_INF
            board.push(move)
            try:
                score = -self._negamax(board, depth - 1, -_INF, -floor, 1, allow_abort=depth > 1)
            finally:
                board.pop()
            scores[move] = score
            best = max(best, score)

    def _tick(self, allow_abort: bool) -> None:
        self.nodes += 1
        if allow_abort and (self.nodes > self.budget.nodes or (self.nodes & 255 == 0 and time.monotonic() > self._deadline)):
            raise _OutOfBudget

    def _negamax(self, board: chess.Board, depth: int, alpha: int, beta: int, ply: int, allow_abort: bool) -> int:
        self._tick(allow_abort)
        if _is_draw(board):
            return 0
        in_check = board.is_check()
        if in_check and ply < 2 * self.budget.depth:
            depth += 1  # a check is answered in few ways: look one ply further
        if depth <= 0:
            return self._quiesce(board, alpha, beta, ply, self.budget.quiescence_plies, allow_abort)
        moves = list(board.legal_moves)
        if not moves:
            return -(MATE - ply) if in_check else 0
        best = -_INF
        for move in self._ordered(board, moves, ply):
            board.push(move)
            try:
                score = -self._negamax(board, depth - 1, -beta, -alpha, ply + 1, allow_abort)
            finally:
                board.pop()
            if score > best:
                best = score
                if score > alpha:
                    alpha = score
                    if alpha >= beta:
                        self._remember_killer(board, move, ply)
                        break
        return best

    def _quiesce(self, board: chess.Board, alpha: int, beta: int, ply: int, plies_left: int, allow_abort: bool) -> int:
        """Search captures only, so a position is not judged in the middle of an exchange."""
        self._tick(allow_abort)
        if board.is_check():
            moves = list(board.legal_moves)
            if not moves:
                return -(MATE - ply)
            if plies_left <= 0:
                return evaluate(board)
            best = stand = -_INF
        else:
            best = stand = evaluate(board)
            if best >= beta or plies_left <= 0:
                return best
            alpha = max(alpha, best)
            moves = list(board.generate_legal_captures())
        for move in self._ordered(board, moves, ply):
            if stand > -_INF and stand + _capture_gain(board, move) + DELTA_MARGIN <= alpha:
                continue  # even winning this piece for free would not lift the score to alpha
            board.push(move)
            try:
                score = -self._quiesce(board, -beta, -alpha, ply + 1, plies_left - 1, allow_abort)
            finally:
                board.pop()
            if score > best:
                best = score
                if score > alpha:
                    alpha = score
                    if alpha >= beta:
                        break
        return best

    def _ordered(self, board: chess.Board, moves: list[chess.Move], ply: int) -> list[chess.Move]:
        """Promising moves first: captures by victim value less attacker value, promotions, killer moves."""
        killers = self._killers[ply] if ply < len(self._killers) else []

        def key(move: chess.Move) -> int:
            score = 0
            if move.promotion:
                score += PIECE_VALUE[move.promotion] * 10
            victim = board.piece_type_at(move.to_square)
            if victim is not None:
                attacker = board.piece_type_at(move.from_square) or chess.PAWN
                score += 10 * PIECE_VALUE[victim] + 1000 - PIECE_VALUE[attacker] // 10
            elif board.is_en_passant(move):
                score += 10 * PIECE_VALUE[chess.PAWN] + 1000 - PIECE_VALUE[chess.PAWN] // 10
            elif move in killers:
                score += 500
            return -score

        return sorted(moves, key=key)

    def _remember_killer(self, board: chess.Board, move: chess.Move, ply: int) -> None:
        """A quiet move that refuted a line is likely to refute its siblings too."""
        if ply >= len(self._killers) or board.is_capture(move):
            return
        killers = self._killers[ply]
        if move not in killers:
            killers.insert(0, move)
            del killers[2:]


DELTA_MARGIN = 200
"""Centipawns of positional swing a capture may bring beyond the captured piece's value."""


def _capture_gain(board: chess.Board, move: chess.Move) -> int:
    """Material a capture (or promotion) wins at most."""
    victim = chess.PAWN if board.is_en_passant(move) else board.piece_type_at(move.to_square)
    gain = PIECE_VALUE[victim] if victim else 0
    if move.promotion:
        gain += PIECE_VALUE[move.promotion] - PIECE_VALUE[chess.PAWN]
    return gain


def _is_draw(board: chess.Board) -> bool:
    """Draws the search must see: fifty moves, repetition, bare kings (cheap checks first)."""
    if board.halfmove_clock >= 100:
        return True
    if board.halfmove_clock >= 4 and board.is_repetition(2):
        return True
    return board.is_insufficient_material()
