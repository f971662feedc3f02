"""What the ``groundling chess perceive`` and ``eval-*`` commands need from the simulator: sets and one staged position.

The commands of :mod:`..plugin` import this module inside the function that
runs them, so the runtime path never reaches the world side. A scene is set
up through the world side as a scenario script would; perception sees only
the camera frames that come over the bus.

The module holds :func:`load_spec`, :func:`variant_spec` and :func:`perceive`.
"""

from __future__ import annotations

import typing

import chess

__all__ = ["load_spec", "perceive", "placement", "variant_spec"]

SETTLE_S = 1.0


def load_spec(name: str) -> typing.Any:
    """A chess-set spec by file or shipped name; ``ValueError`` or ``OSError`` naming the problem."""
    from groundling.plugins.actuators.simarm.chess_sets import load_set

    return load_set(name)


def variant_spec(seed: int) -> typing.Any:
    """An unseen set made from ``seed`` (new colours, scale 0.8-1.2)."""
    from groundling.plugins.actuators.simarm.chess_sets import variant

    return variant(seed)


def placement(fen: str) -> str:
    """The board field of a FEN (full FEN or placement only); ``ValueError`` when it is not one."""
    board = chess.Board(fen) if " " in fen.strip() else chess.BaseBoard(fen.strip())
    return board.board_fen()


def _settled_frame(sim: typing.Any) -> typing.Any:
    """A shoulder frame taken ``SETTLE_S`` of simulated time from now, when what was just placed is at rest."""
    until = sim.arm.state().stamp + SETTLE_S
    state = sim.arm.state()
    while state.stamp < until:
        state = sim.arm.state(newer_than=state.stamp)
    return sim.arm.request_frame("shoulder")


def perceive(spec: typing.Any, fen: str, seed: int = 0) -> dict[str, typing.Any]:
    """Set up ``fen`` with set ``spec`` in simulation and perceive it from the shoulder camera.

    The robot sees the initial position first (that is where the piece
    colours are learned, as at the start of a real game), then the set is
    rearranged into ``fen`` and perceived; the report compares the two.
    """
    from groundling.plugins.actuators.simarm.chess_sets import BoardPose, spawn_set
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.occupancy import ChessPerceiver

    wanted = placement(fen)
    with SimSession(seed=seed) as sim:
        sim.arm.tuck()
        spawn_set(sim.world, spec, chess.STARTING_FEN, BoardPose(), seed=seed)
        perceiver = ChessPerceiver()
        start = perceiver.start(_settled_frame(sim))
        if not start.ok:
            return {"status": start.status, "reason": start.reason, "fen": None, "occupancy_accuracy": 0.0, "color_accuracy": 0.0}
        spawn_set(sim.world, spec, wanted, BoardPose(), seed=seed)
        state = perceiver.update(_settled_frame(sim))
    report: dict[str, typing.Any] = {
        "status": state.status,
        "reason": state.reason,
        "set": spec.name,
        "fen": state.placement() if state.ok else None,
        "truth": wanted,
    }
    scores = state.compare(wanted) if state.ok else {"occupancy_accuracy": 0.0, "color_accuracy": 0.0}
    report.update({k: round(v, 4) for k, v in scores.items()})
    return report
