"""The after-move check that each piece put down stands on its square (plugins/actuators/chessplay/placement.py)."""

from __future__ import annotations

import math
import time
import types

import chess
import numpy as np
import pytest

from groundling.plugins.actuators.chessplay.placement import check_placements, placed_squares
from groundling.plugins.perception.chess.board import BoardEstimate


class Map:
    """An obstacle map holding the given bodies (board frame)."""

    def __init__(self, *bodies: tuple[tuple[float, float], float]) -> None:
        self.bodies = [types.SimpleNamespace(xy=np.array(xy), base_z=0.0, top_z=top) for xy, top in bodies]

    def near(self, xy_board, radius, exclude_radius=0.0):
        return [b for b in self.bodies if exclude_radius < np.linalg.norm(b.xy - np.asarray(xy_board)[:2]) <= radius]


def board_estimate() -> BoardEstimate:
    pose = np.eye(4)
    pose[:3, 3] = (0.5, 0.0, 0.014)
    return BoardEstimate("found", T_base_board=pose, square_m=0.05)


def centre(estimate: BoardEstimate, name: str) -> tuple[float, float]:
    x, y, _ = estimate.to_board(estimate.square_centre(name)[None])[0]
    return float(x), float(y)


def test_the_squares_a_move_fills_include_a_castling_rook_and_a_capture():
    board = chess.Board("r3k2r/8/8/8/8/8/8/R3K2R w KQkq - 0 1")
    after = board.copy()
    after.push_uci("e1g1")
    assert placed_squares(board, after) == {chess.G1: chess.KING, chess.F1: chess.ROOK}
    board = chess.Board("4k3/8/8/3p4/4N3/8/8/4K3 w - - 0 1")
    after = board.copy()
    after.push_uci("e4d6")
    assert placed_squares(board, after) == {chess.D6: chess.KNIGHT}


def test_a_piece_on_centre_passes_one_off_centre_or_lying_down_does_not():
    estimate = board_estimate()
    cx, cy = centre(estimate, "c2")
    fx, fy = centre(estimate, "f3")
    height = {chess.QUEEN: 0.087, chess.KNIGHT: 0.062}.__getitem__
    on_centre = Map(((cx + 0.004, cy - 0.003), 0.087), ((fx, fy), 0.062))
    assert check_placements(on_centre, estimate, {chess.C2: chess.QUEEN, chess.F3: chess.KNIGHT}, height) == []
    leaning = Map(((cx + 0.024, cy + 0.010), 0.087), ((fx + 0.002, fy), 0.030), ((cx + 0.05, cy), 0.05))
    problems = check_placements(leaning, estimate, {chess.C2: chess.QUEEN, chess.F3: chess.KNIGHT}, height)
    assert [(p.square, p.kind) for p in problems] == [(chess.C2, "off_centre"), (chess.F3, "fallen")]
    assert problems[0].offset_m == pytest.approx(math.hypot(0.024, 0.010))
    assert np.allclose(problems[0].seen_base[:2], estimate.to_base(np.array([[cx + 0.024, cy + 0.010, 0.0]]))[0][:2])
    assert "queen on c2" in str(problems[0]) and "fell over" in str(problems[1])


def test_a_square_the_map_shows_empty_is_left_to_occupancy():
    estimate = board_estimate()
    assert check_placements(Map(), estimate, {chess.E4: chess.PAWN}, lambda t: 0.05) == []


@pytest.mark.slow
def test_in_simulation_a_queen_leaning_into_the_next_square_is_seen_from_depth():
    from groundling.plugins.actuators.chessplay.manipulation import Manipulator
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.board import locate
    from groundling.plugins.perception.chess.heights import HeightTable, measure_heights

    spec = chess_sets.load_set("staunton")
    pose = chess_sets.BoardPose()
    position = chess.Board("4k3/8/8/8/8/8/2P1PP2/3QKB2 w - - 0 1")
    with SimSession(seed=2) as sim:
        chess_sets.spawn_set(sim.world, spec, position, pose)
        manipulator = Manipulator(sim.arm, HeightTable.defaults(spec.board.square_m))
        assert manipulator.park()
        frame = sim.arm.request_frame("shoulder")
        estimate = locate(frame)
        manipulator.heights = measure_heights(frame, estimate, position)
        manipulator.set_board(estimate)
        queen = chess_sets.piece_spec(spec, pose, "c3", "Q", offset_board=(0.0, -0.026))  # its foot over the c2/c3 line
        knight = chess_sets.piece_spec(spec, pose, "g3", "N", offset_board=(0.003, -0.002))  # as a person sets it down
        sim.world.spawn(queen, knight)
        rest = sim.arm.state().stamp + 0.5  # sim seconds for them to come to rest
        while sim.arm.state().stamp < rest:
            sim.arm.state(newer_than=time.monotonic())
        assert manipulator.observe(sim.arm.request_frame("shoulder"))
        problems = check_placements(manipulator.obstacles, estimate, {chess.C3: chess.QUEEN, chess.G3: chess.KNIGHT}, manipulator.heights.height)
        assert [(chess.square_name(p.square), p.kind) for p in problems] == [("c3", "off_centre")]
        assert problems[0].offset_m == pytest.approx(0.026, abs=0.004)
        truth = np.asarray(next(o for o in sim.world.list() if o["id"] == queen.id)["position"][:2])
        assert np.linalg.norm(problems[0].seen_base[:2] - truth) < 0.004  # where to pick it up from
