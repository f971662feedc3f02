"""Replaying games in simulation and inferring every move from the shoulder camera.

A scenario (this module, through the world side) plays seeded games move by
move — random legal moves, captures preferred so that games end — moving the
pieces on the simulated board (:func:`~groundling.plugins.actuators.simarm.
chess_sets.apply_move`); the robot perceives the board after each
move and infers the move from the state before and after it
(:func:`~.moves.infer_move`). Promotions look alike in colour occupancy; the
scenario then gives the promoted piece's type as the palm-camera recogniser
would (``types``), and the report counts how many moves needed it.

The module holds :func:`play_game` and :func:`evaluate_moves`.
"""

from __future__ import annotations

import random
import typing

import chess

from groundling.progress import Progress

__all__ = ["evaluate_moves", "play_game"]

SETTLE_S = 0.5


def play_game(rng: random.Random, max_plies: int = 200) -> list[chess.Move]:
    """A legal game that prefers captures (so it ends), to its end or ``max_plies``."""
    board = chess.Board()
    moves: list[chess.Move] = []
    while not board.is_game_over(claim_draw=True) and len(moves) < max_plies:
        legal = list(board.legal_moves)
        captures = [m for m in legal if board.is_capture(m) or m.promotion]
        move = rng.choice(captures if captures and rng.random() < 0.8 else legal)
        moves.append(move)
        board.push(move)
    return moves


def _frame(sim: typing.Any) -> typing.Any:
    state = sim.arm.state()
    until = state.stamp + SETTLE_S
    while state.stamp < until:
        state = sim.arm.state(newer_than=state.stamp)
    return sim.arm.request_frame("shoulder")


def evaluate_moves(spec: typing.Any, games: int = 20, seed: int = 0, *, max_plies: int = 200, sim: typing.Any = None) -> dict[str, typing.Any]:
    """How many moves of ``games`` replayed games were inferred exactly; the first wrong ones with what was seen."""
    from groundling.plugins.actuators.simarm.chess_sets import BoardPose, apply_move, spawn_set
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.moves import infer_move
    from groundling.plugins.perception.chess.occupancy import ChessPerceiver

    if sim is None:
        with SimSession(seed=seed) as own:
            return evaluate_moves(spec, games, seed, max_plies=max_plies, sim=own)
    rng = random.Random(seed)
    sim.arm.tuck()
    counts = {"games": 0, "moves": 0, "correct": 0, "typed_promotions": 0, "not_seen": 0}
    wrong: list[dict[str, str]] = []
    plan = [play_game(rng, max_plies) for _ in range(games)]
    with Progress(sum(len(g) for g in plan), f"{spec.name}: replayed moves") as bar:
        for game in plan:
            board = chess.Board()
            spawn_set(sim.world, spec, board.fen(), BoardPose(), seed=seed)
            perceiver = ChessPerceiver()
            perceiver.start(_frame(sim))
            counts["games"] += 1
            for move in game:
                apply_move(sim.world, spec, BoardPose(), board, move)
                state = perceiver.update(_frame(sim))
                counts["moves"] += 1
                if not state.ok:
                    counts["not_seen"] += 1
                    wrong.append({"fen": board.fen(), "move": move.uci(), "seen": f"{state.status}: {state.reason}"})
                else:
                    found = infer_move(board, state.squares)
                    if found.kind == "ambiguous" and move.promotion:
                        counts["typed_promotions"] += 1
                        found = infer_move(board, state.squares, types={move.to_square: move.promotion})
                    if found.move == move:
                        counts["correct"] += 1
                    else:
                        wrong.append({"fen": board.fen(), "move": move.uci(), "seen": f"{found.kind}: {found.seen}"})
                board.push(move)
                bar.advance()
    return {
        "set": spec.name,
        "seed": seed,
        **counts,
        "accuracy": round(counts["correct"] / counts["moves"], 4) if counts["moves"] else 0.0,
        "wrong": wrong[:10],
    }
