"""Measuring occupancy and colour perception on random legal positions, and pausing under a hand.

A game starts as a real one would: the robot sees the initial position (the
colour model is fitted there), then the set is rearranged into seeded random
legal positions (random games of 4-60 plies) and each is perceived from one
shoulder frame. Every tenth position the board is also moved to a random pose
(the locator must follow it). Every tenth position, offset by five, a simulated
hand is put over the board: the perceiver must say ``paused`` and keep the
last state (no false update), and see the position again once the hand is
gone.

Only the scenario (this module, through the world side) knows the true
positions; perception sees frames.

The module holds :func:`random_position` and :func:`evaluate_occupancy`.
"""

from __future__ import annotations

import random
import typing

import chess
import numpy as np

from groundling.progress import Progress

__all__ = ["evaluate_occupancy", "random_position"]

SETTLE_S = 1.0


def random_position(rng: random.Random, min_plies: int = 4, max_plies: int = 60) -> chess.Board:
    """A legal position reached by a random game of ``min_plies``..``max_plies`` plies (stops early at game end)."""
    board = chess.Board()
    for _ in range(rng.randint(min_plies, max_plies)):
        moves = list(board.legal_moves)
        if not moves:
            break
        board.push(rng.choice(moves))
    return board


def _frame(sim: typing.Any) -> typing.Any:
    """A shoulder frame ``SETTLE_S`` of simulated time from now (what was placed is at rest)."""
    state = sim.arm.state()
    until = state.stamp + SETTLE_S
    while state.stamp < until:
        state = sim.arm.state(newer_than=state.stamp)
    return sim.arm.request_frame("shoulder")


def evaluate_occupancy(spec: typing.Any, positions: int = 50, seed: int = 0, *, hand: bool = True, sim: typing.Any = None) -> dict[str, typing.Any]:
    """Occupancy and colour accuracy of :class:`~.occupancy.ChessPerceiver` on ``positions`` random positions."""
    from groundling.plugins.actuators.simarm.chess_sets import BoardPose, hand_objects, random_pose, spawn_set
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.occupancy import ChessPerceiver

    if sim is None:
        with SimSession(seed=seed) as own:
            return evaluate_occupancy(spec, positions, seed, hand=hand, sim=own)
    rng = random.Random(seed)
    sim.arm.tuck()
    pose = BoardPose()
    spawn_set(sim.world, spec, chess.STARTING_FEN, pose, seed=seed)
    perceiver = ChessPerceiver()
    start = perceiver.start(_frame(sim))
    counts = {"positions": 0, "exact": 0, "not_ok": 0, "hand_trials": 0, "hand_paused": 0, "false_updates": 0, "recovered_after_hand": 0}
    occupancy, colour = [], []
    failures: list[dict[str, typing.Any]] = []
    if not start.ok:
        return {"set": spec.name, "status": start.status, "reason": start.reason, **counts, "occupancy_accuracy": 0.0, "color_accuracy": 0.0}
    with Progress(positions, f"{spec.name}: random positions") as bar:
        for i in range(positions):
            board = random_position(rng)
            if i % 10 == 9:
                pose = random_pose(spec, seed * 1000 + i)
            spawn_set(sim.world, spec, board.fen(), pose, seed=seed + i)
            state = perceiver.update(_frame(sim))
            counts["positions"] += 1
            if not state.ok:
                counts["not_ok"] += 1
                failures.append({"position": board.board_fen(), "status": state.status, "reason": state.reason})
                occupancy.append(0.0)
                colour.append(0.0)
            else:
                scores = state.compare(board)
                occupancy.append(scores["occupancy_accuracy"])
                colour.append(scores["color_accuracy"])
                exact = state.placement() == _colours_only(board)
                counts["exact"] += exact
                if not exact:
                    failures.append({"position": board.board_fen(), "perceived": state.placement()})
            if hand and i % 10 == 5 and state.ok:
                counts["hand_trials"] += 1
                square = chess.square_name(rng.randrange(64))
                covering = hand_objects(spec, pose, square)
                sim.world.spawn(*covering)
                held = perceiver.update(_frame(sim))
                counts["hand_paused"] += held.status == "paused"
                counts["false_updates"] += held.fresh and not np.array_equal(held.squares, state.squares)
                sim.world.remove(*[o.id for o in covering])
                again = perceiver.update(_frame(sim))
                counts["recovered_after_hand"] += again.ok and again.placement() == _colours_only(board)
            bar.advance()
    return {
        "set": spec.name,
        "style": spec.pieces.style,
        "scale": spec.pieces.scale,
        "seed": seed,
        **counts,
        "occupancy_accuracy": round(float(np.mean(occupancy)), 4) if occupancy else 0.0,
        "color_accuracy": round(float(np.mean(colour)), 4) if colour else 0.0,
        "failures": failures[:10],
    }


def _colours_only(board: chess.BaseBoard) -> str:
    """The placement with every piece written as a pawn of its colour (what occupancy can see)."""
    out = chess.BaseBoard(None)
    for square, piece in board.piece_map().items():
        out.set_piece_at(square, chess.Piece(chess.PAWN, piece.color))
    return out.board_fen()
