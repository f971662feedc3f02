"""The chess engines: the built-in searcher plays sound, repeatable moves; UCI engines are found and wrapped."""

from __future__ import annotations

import os
import random
import signal
import time

import chess
import pytest

from groundling.plugins.actuators.chessplay import engines
from groundling.plugins.actuators.chessplay.engines import (
    BuiltinEngine,
    EngineSettings,
    find_binary,
    open_engine,
)

MATE_IN_ONE = [
    "6k1/5ppp/8/8/8/8/8/R5K1 w - - 0 1",  # back-rank mate, Ra8#
    "r1bqkbnr/pppp1ppp/2n5/4p3/2B1P3/5Q2/PPPP1PPP/RNB1K1NR w KQkq - 4 4",  # scholar's mate, Qxf7#
    "r5k1/8/8/8/8/8/5PPP/6K1 b - - 0 1",  # black to move, Ra1#
]


def random_position(rng: random.Random, plies: int) -> chess.Board:
    board = chess.Board()
    for _ in range(plies):
        moves = list(board.legal_moves)
        if not moves:
            break
        board.push(rng.choice(moves))
    return board


@pytest.mark.parametrize("fen", MATE_IN_ONE)
@pytest.mark.parametrize("skill", [0, 5, 20])
def test_builtin_finds_mate_in_one(fen: str, skill: int) -> None:
    board = chess.Board(fen)
    move = BuiltinEngine(skill=skill).play(board)
    board.push(move)
    assert board.is_checkmate(), move


@pytest.mark.parametrize("skill", [0, 5, 20])
def test_builtin_takes_a_free_queen(skill: int) -> None:
    board = chess.Board("4k3/8/8/3q4/8/4N3/8/4K3 w - - 0 1")  # Nxd5 wins the queen for nothing
    assert BuiltinEngine(skill=skill).play(board) == chess.Move.from_uci("e3d5")


@pytest.mark.parametrize("skill", [5, 20])
def test_builtin_does_not_hang_its_queen(skill: int) -> None:
    # The pawn on d5 is defended twice: Qxd5 would give the queen for a pawn.
    _assert_queen_safe_after(BuiltinEngine(skill=skill), "4k3/8/2p1p3/3p4/3Q4/8/8/4K3 w - - 0 1")


@pytest.mark.parametrize("skill", [5, 20])
def test_builtin_moves_an_attacked_queen_away(skill: int) -> None:
    _assert_queen_safe_after(BuiltinEngine(skill=skill), "4k3/8/8/8/8/1p6/Q7/4K3 w - - 0 1")  # b3 attacks a2


def _assert_queen_safe_after(engine: BuiltinEngine, fen: str) -> None:
    board = chess.Board(fen)
    move = engine.play(board)
    board.push(move)
    queens = board.pieces(chess.QUEEN, chess.WHITE)
    assert queens, f"{move} gave the queen away"
    assert not board.is_attacked_by(chess.BLACK, next(iter(queens))), f"{move} leaves the queen en prise"


def test_builtin_plays_legal_moves_from_random_positions() -> None:
    rng = random.Random(7)
    engine = BuiltinEngine(skill=3, seed=1)
    for _ in range(8):
        board = random_position(rng, rng.randrange(0, 60))
        if board.is_game_over():
            continue
        before = board.fen()
        move = engine.play(board)
        assert move in board.legal_moves
        assert board.fen() == before, "play must leave the board as it was"


def test_builtin_is_deterministic_for_a_seed() -> None:
    rng = random.Random(3)
    boards = [random_position(rng, 12 + 4 * i) for i in range(4)]
    first = [BuiltinEngine(skill=2, seed=11).play(b) for b in boards]
    again = BuiltinEngine(skill=2, seed=11)
    assert [again.play(b) for b in reversed(boards)][::-1] == first  # independent of call order


def test_builtin_keeps_to_its_node_budget_at_default_skill() -> None:
    board = chess.Board("r1b2rk1/2q1bppp/p2ppn2/1p6/3BPP2/2N2B2/PPPQ2PP/R4RK1 b - - 0 14")
    engine = BuiltinEngine()
    assert engine.play(board) in board.legal_moves
    assert 0 < engine.nodes <= engine.budget.nodes + 1  # the work per move is bounded, whatever the machine


def test_builtin_sees_stalemate_as_a_draw() -> None:
    # Qb6 would stalemate the king on a8; a side that is winning must not throw the win away.
    board = chess.Board("k7/8/8/1Q6/8/8/8/7K w - - 0 1")
    move = BuiltinEngine(skill=20).play(board)
    board.push(move)
    assert not board.is_stalemate(), move


def test_builtin_refuses_a_finished_game() -> None:
    board = chess.Board("R5k1/5ppp/8/8/8/8/8/6K1 b - - 0 1")  # black is mated
    with pytest.raises(ValueError, match="no legal move"):
        BuiltinEngine().play(board)


def test_open_builtin() -> None:
    with open_engine(EngineSettings(name="builtin", skill=4, seed=2)) as engine:
        assert engine.name == "builtin"
        assert engine.play(chess.Board()) in chess.Board().legal_moves


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"name": "fish"}, "unknown engine 'fish'"),
        ({"skill": 21}, "skill must be an integer from 0 to 20"),
        ({"skill": -1}, "skill"),
        ({"movetime_s": 0}, "movetime_s must be a positive"),
        ({"depth": 0}, "depth must be a positive integer"),
    ],
)
def test_bad_settings_are_one_line_value_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message) as info:
        EngineSettings(**kwargs)
    assert "\n" not in str(info.value)


def test_missing_engine_path_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="no executable UCI engine at") as info:
        open_engine(EngineSettings(name="/nonexistent/bin/engine"))
    assert "\n" not in str(info.value)


def test_absent_engine_falls_back_with_one_notice(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(engines, "find_binary", lambda program: None)
    with open_engine(EngineSettings(name="stockfish")) as engine:
        assert engine.name == "builtin"
    assert capsys.readouterr().err == "notice: stockfish not found; using the built-in engine\n"
    with open_engine(EngineSettings(name="auto")) as engine:
        assert engine.name == "builtin"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("notice: ") and "built-in engine" in err


def test_auto_is_silent_when_an_engine_is_installed(capsys: pytest.CaptureFixture[str]) -> None:
    if find_binary("stockfish") is None and find_binary("gnuchess") is None:
        pytest.skip("neither stockfish nor gnuchess is installed")
    with open_engine(EngineSettings(name="auto", movetime_s=0.05)) as engine:
        assert engine.name in ("stockfish", "gnuchess")
    assert capsys.readouterr().err == ""


def _uci_plays_legal_moves(program: str) -> None:
    if find_binary(program) is None:
        pytest.skip(f"{program} is not installed")
    rng = random.Random(5)
    with open_engine(EngineSettings(name=program, skill=3, movetime_s=0.05)) as engine:
        assert engine.name == program
        for plies in (0, 9, 30):
            board = random_position(rng, plies)
            if board.is_game_over():
                continue
            assert engine.play(board) in board.legal_moves
        mate = chess.Board(MATE_IN_ONE[0])
        assert engine.play(mate) == chess.Move.from_uci("a1a8")
        assert engine.name == program, "the engine fell back instead of answering"


def test_stockfish_plays_legal_moves() -> None:
    _uci_plays_legal_moves("stockfish")


def test_gnuchess_plays_legal_moves_over_uci() -> None:
    _uci_plays_legal_moves("gnuchess")


def test_crashed_engine_hands_over_to_builtin(capsys: pytest.CaptureFixture[str]) -> None:
    program = "stockfish" if find_binary("stockfish") else "gnuchess" if find_binary("gnuchess") else None
    if program is None:
        pytest.skip("neither stockfish nor gnuchess is installed")
    engine = open_engine(EngineSettings(name=program, movetime_s=0.05))
    assert isinstance(engine, engines.UciEngine) and engine.pid is not None
    os.kill(engine.pid, signal.SIGKILL)  # the engine process we started
    time.sleep(0.1)
    board = chess.Board()
    assert engine.play(board) in board.legal_moves
    assert engine.name.startswith("builtin")
    engine.close()
    engine.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("notice: ") and "built-in engine" in err


def test_gnuchess_is_stopped_without_a_crash() -> None:
    if find_binary("gnuchess") is None:
        pytest.skip("gnuchess is not installed")
    engine = open_engine(EngineSettings(name="gnuchess", movetime_s=0.05))
    assert isinstance(engine, engines.UciEngine)
    uci = engine._uci
    assert uci is not None and engine.play(chess.Board()) in chess.Board().legal_moves
    engine.close()
    assert uci.returncode.result(timeout=5) != -signal.SIGSEGV, "UCI quit crashes GNU Chess 6.2.7"
