"""Chess-piece manipulation: piece heights and grasp heights, the off-board slots, the hand's clearance model, and
(slow) two pieces picked and placed by the simulated Panda.

The fast tests need no simulator: heights are measured on a depth frame ray-cast here (a flat board and round
pieces as cylinders, seen from the shoulder camera's pose), geometry is checked with the learner's own
kinematics. The shipped chess sets' true piece sizes come from the world side (``chess_meshes``), as ground truth.
Sending is checked against a stand-in driver on the bus that refuses trajectories as the real one does.
"""

from __future__ import annotations

import itertools
import math
import threading
import typing
import uuid

import chess
import numpy as np
import pytest
from conftest import bus_pair

from groundling.bus.codec import decode, encode
from groundling.bus.commands import ArmEvent, Trajectory
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus
from groundling.camera import Intrinsics, project
from groundling.plugins.actuators.chessplay.manipulation import (
    GRAVEYARD_SLOTS,
    HandModel,
    ManipulationFailure,
    ManipulationOutcome,
    ManipulationSettings,
    Manipulator,
    Obstacle,
    ObstacleMap,
    OffBoardSlots,
    graveyard_in_board,
    hand_clearance,
    spare_in_board,
)
from groundling.plugins.actuators.chessplay.manipulation.execution import Executor
from groundling.plugins.actuators.chessplay.manipulation.paths import Leg
from groundling.plugins.actuators.chessplay.manipulation.timing import time_legs
from groundling.plugins.actuators.simarm import chess_meshes, chess_sets, grippers, scene
from groundling.plugins.perception.chess.board import BoardEstimate
from groundling.plugins.perception.chess.heights import (
    DEFAULT_HEIGHT_SQUARES,
    HeightTable,
    measure_heights,
)
from groundling.robot.client import Arm, ArmTimeout
from groundling.robot.kinematics import (
    PANDA,
    IKError,
    forward,
    inverse,
    top_down,
)

FAMILIES = {"staunton": (1.0, 0.05), "lewis": (1.05, 0.055), "ball": (0.9, 0.045)}  # scale, square of the shipped sets


DEFAULT_POSE = chess_sets.BoardPose()


PANDA_HAND_MODEL = HandModel.from_info(grippers.PANDA.info)


def _estimate(pose: chess_sets.BoardPose = DEFAULT_POSE, square_m: float = 0.05) -> BoardEstimate:
    return BoardEstimate("found", T_base_board=pose.matrix(), square_m=square_m)


# -- heights and grasp heights ------------------------------------------------------------


def test_height_table_reads_back_what_it_writes_and_has_every_type():
    table = HeightTable({chess.KING: 0.095, "p": 0.048, "queen": 0.085}, 0.05, measured=(chess.KING, chess.PAWN, chess.QUEEN))
    assert set(table.heights) == set(chess.PIECE_TYPES)
    assert table.height("K") == table.height(chess.KING) == pytest.approx(0.095)
    assert table.height(chess.ROOK) == pytest.approx(DEFAULT_HEIGHT_SQUARES[chess.ROOK] * 0.05)
    again = HeightTable.from_dict(table.to_dict())
    assert again.to_dict() == table.to_dict() and again.measured == table.measured
    assert table.tallest() == pytest.approx(0.095)
    with pytest.raises(ValueError, match="unknown height-table field"):
        HeightTable.from_dict({**table.to_dict(), "colour": 1})
    with pytest.raises(ValueError, match="no piece type"):
        table.height("dragon")


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_grasp_heights_suit_the_hand_for_every_family(family):
    scale, square = FAMILIES[family]
    heights = {chess.PIECE_NAMES.index(name): chess_meshes.piece_height(family, name) * scale for name in chess_meshes.PIECE_TYPES}
    table = HeightTable(heights, square)
    for piece_type, h in heights.items():
        g = table.grasp_height(piece_type)
        assert g - PANDA_HAND_MODEL.fingertip_below_m >= 0.0065  # the fingertips stay off the board
        assert g <= h - table.top_margin_m + 1e-9  # the pads close on the body, below its top
        assert g + PANDA_HAND_MODEL.palm_above_m >= h + table.palm_margin_m - 1e-9  # the palm passes over the piece's top
        assert g >= min(table.grasp_fraction * h, h - table.top_margin_m) - 1e-9


def _cast_frame(pieces: dict[int, tuple[float, float]], pose: chess_sets.BoardPose, square: float, seed: int = 0) -> RGBDFrame:
    """A shoulder depth frame of a flat board with upright cylinders (radius, height) on the given squares."""
    intr = Intrinsics.from_fov(320, 240, scene.SHOULDER_HFOV_DEG)
    T = scene.shoulder_pose()
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)], axis=-1) @ T[:3, :3].T
    eye = T[:3, 3]
    board_z = chess_sets.BOARD_TOP_Z
    t = (board_z - eye[2]) / rays[..., 2]  # the board's plane (the table around it sits lower: ignored here)
    for sq, (radius, height) in pieces.items():
        c = chess_sets.square_centre(
            chess_sets.ChessSetSpec(
                "t", chess_sets.BoardStyle(square, (230, 230, 230), (60, 60, 60), 0.02), chess_sets.PieceStyle("staunton", (250, 250, 250), (0, 0, 0), 1.0)
            ),
            pose,
            sq,
        )
        d = rays[..., :2]
        o = eye[:2] - c[:2]
        a = (d * d).sum(-1)
        b = 2 * (d * o).sum(-1)
        disc = b * b - 4 * a * ((o * o).sum() - radius * radius)
        hit = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
        z = eye[2] + hit * rays[..., 2]
        side = (z >= board_z) & (z <= board_z + height) & (hit < t)
        t = np.where(side, hit, t)
        top = (board_z + height - eye[2]) / rays[..., 2]  # the cylinder's flat top
        xy = eye[:2] + top[..., None] * d
        on_top = (np.linalg.norm(xy - c[:2], axis=-1) <= radius) & (top < t)
        t = np.where(on_top, top, t)
    depth = (t * np.linalg.norm(rays, axis=-1) * (rays @ T[:3, 2]) / np.linalg.norm(rays, axis=-1)).astype(np.float32)
    depth += np.random.default_rng(seed).normal(0.0, 0.0015, depth.shape).astype(np.float32)
    return RGBDFrame(
        0.0,
        "shoulder",
        intr.width,
        intr.height,
        intr.fx,
        intr.fy,
        intr.cx,
        intr.cy,
        T.ravel().tolist(),
        np.zeros((intr.height, intr.width, 3), np.uint8),
        depth,
    )


def test_measure_heights_takes_the_top_of_each_piece_type_from_depth():
    pose = chess_sets.BoardPose(0.52, 0.03, 0.2)
    square = 0.05
    board = chess.BaseBoard("8/8/8/8/8/8/PP6/RK6")
    true = {chess.PAWN: 0.048, chess.ROOK: 0.055, chess.KING: 0.095}
    frame = _cast_frame({sq: (0.012, true[p.piece_type]) for sq, p in board.piece_map().items()}, pose, square)
    table = measure_heights(frame, _estimate(pose, square), board)
    assert set(table.measured) == set(true)
    for piece_type, h in true.items():
        assert table.height(piece_type) == pytest.approx(h, abs=0.005)
    assert table.height(chess.QUEEN) == pytest.approx(DEFAULT_HEIGHT_SQUARES[chess.QUEEN] * square)  # not seen: default


def test_obstacle_map_finds_pieces_with_their_axes_heights_and_widths():
    pose = chess_sets.BoardPose()
    frame = _cast_frame({chess.E2: (0.0125, 0.048), chess.D1: (0.016, 0.085)}, pose, 0.05)
    found = ObstacleMap(_estimate(pose)).update(frame)
    assert len(found.obstacles) == 2
    for sq, (radius, height) in {chess.E2: (0.0125, 0.048), chess.D1: (0.016, 0.085)}.items():
        centre = np.array([(chess.square_file(sq) - 3.5) * 0.05, (chess.square_rank(sq) - 3.5) * 0.05])
        o = min(found.obstacles, key=lambda o: np.linalg.norm(o.xy - centre))
        assert np.linalg.norm(o.xy - centre) < 0.003
        assert o.top_z == pytest.approx(height, abs=0.004)
        assert radius - 0.002 < o.radius_above(0.02) < radius + 0.004


# -- the hand's clearance ---------------------------------------------------------------------


def _cylinder(x: float, y: float, radius: float, height: float) -> Obstacle:
    return Obstacle(np.array([x, y]), 0.0, height, np.array([0.0, height]), np.array([radius, radius]))


def test_hand_clearance_sees_the_palm_over_tall_neighbours_and_lets_low_ones_pass_under():
    boxes = PANDA_HAND_MODEL.boxes(0.032)
    grasp_z = 0.022
    assert hand_clearance([], np.zeros(2), boxes, 0.0, grasp_z) == math.inf
    king_beside = [_cylinder(0.05, 0.0, 0.018, 0.095)]  # along the closing axis: under the palm, taller than it is high
    assert hand_clearance(king_beside, np.zeros(2), boxes, 0.0, grasp_z) < 0
    assert hand_clearance(king_beside, np.zeros(2), boxes, math.pi / 2, grasp_z) > 0  # across: the palm is 63 mm wide
    pawn_beside = [_cylinder(0.05, 0.0, 0.010, 0.048)]  # lower than the palm: only the fingers matter
    gap = hand_clearance(pawn_beside, np.zeros(2), boxes, 0.0, grasp_z)
    assert 0 < gap < 0.005  # the fingers' outer faces are 16-25 mm outside the 16 mm half-opening
    fat_pawn = [_cylinder(0.05, 0.0, 0.013, 0.048)]
    assert hand_clearance(fat_pawn, np.zeros(2), boxes, 0.0, grasp_z) < 0


def test_outcomes_and_settings_refuse_nonsense():
    with pytest.raises(ValueError):
        ManipulationOutcome(False, "wobbly")
    with pytest.raises(ValueError):
        ManipulationSettings(speed=5.0)
    assert ManipulationOutcome(True).cause == ""


# -- off-board slots ----------------------------------------------------------------------------


def test_slots_stand_off_the_board_apart_from_each_other_on_their_sides():
    s = 0.05
    grave = np.array([graveyard_in_board(i, s) for i in range(GRAVEYARD_SLOTS)])
    spares = np.array([spare_in_board(c, t, s) for c in (chess.WHITE, chess.BLACK) for t in (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT)])
    assert GRAVEYARD_SLOTS == 30
    assert np.all(grave[:, 0] >= 5.3 * s - 1e-9) and np.all(spares[:, 0] <= -5.3 * s + 1e-9)  # right / left of the board
    every = np.vstack([grave, spares])
    gaps = np.linalg.norm(every[:, None] - every[None], axis=-1) + np.eye(len(every))
    assert gaps.min() >= 1.1 * s - 1e-9
    with pytest.raises(ValueError):
        graveyard_in_board(30, s)
    with pytest.raises(ValueError):
        spare_in_board(chess.WHITE, chess.KING, s)
    slots = OffBoardSlots(_estimate())
    g0 = slots.graveyard(0)
    assert g0[1] < -0.2 and g0[2] == pytest.approx(chess_sets.BOARD_TOP_Z - 0.014)  # on the robot's right, on the table
    assert slots.spare(chess.WHITE, chess.QUEEN)[1] > 0.2  # on its left


def _reachable(point: np.ndarray) -> bool:
    for z in (point[2] + 0.015, point[2] + 0.17):  # a low grasp and the travel height above it
        for yaw in (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4):
            try:
                inverse(PANDA, [point[0], point[1], z], top_down(yaw), restarts=4)
                break
            except IKError:
                continue
        else:
            return False
    return True


def test_first_slots_are_reachable_and_seen_for_moved_and_turned_boards():
    """The spares and the first graveyard slots, for 55 mm squares (the largest set), at the corners of the pose box."""
    intr = Intrinsics.from_fov(640, 480, scene.SHOULDER_HFOV_DEG)
    poses = [chess_sets.BoardPose(0.5 + dx, dy, math.radians(a)) for dx, dy, a in itertools.product((-0.08, 0.08), (-0.08, 0.08), (-25, 25))]
    for pose in poses + [chess_sets.BoardPose()]:
        slots = OffBoardSlots(_estimate(pose, 0.055))
        points = [slots.graveyard(i) for i in range(8)] + [
            slots.spare(c, t) for c in (chess.WHITE, chess.BLACK) for t in (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT)
        ]
        for point in points:
            uv = project(point[None], intr, scene.shoulder_pose())[0]
            assert np.all(np.isfinite(uv)) and 0 < uv[0] < intr.width and 0 < uv[1] < intr.height, (pose, point)
            assert _reachable(point), (pose, point)


def test_slots_the_test_refuses_fill_last_and_the_index_says_where_each_went():
    slots = OffBoardSlots(_estimate())
    layout = [slots.graveyard(i) for i in range(GRAVEYARD_SLOTS)]
    refused = slots.reorder(lambda p: bool(p[1] < -0.3))  # keep only the slots far to the robot's right
    assert refused and len(refused) < GRAVEYARD_SLOTS
    kept = GRAVEYARD_SLOTS - len(refused)
    assert all(slots.graveyard(i)[1] < -0.3 for i in range(kept))
    assert all(slots.graveyard(i)[1] >= -0.3 for i in range(kept, GRAVEYARD_SLOTS))
    assert sorted(slots.layout_index(i) for i in range(GRAVEYARD_SLOTS)) == list(range(GRAVEYARD_SLOTS))
    for i in range(GRAVEYARD_SLOTS):
        assert np.allclose(slots.graveyard(i), layout[slots.layout_index(i)])
    assert [slots.layout_index(i) for i in range(kept)] == sorted(slots.layout_index(i) for i in range(kept))  # the layout's order
    with pytest.raises(ValueError, match=r"graveyard slots are 0\.\.29"):
        slots.layout_index(GRAVEYARD_SLOTS)


# -- planning without an arm -----------------------------------------------------------------


class _ModelArm:
    """Just enough of an Arm for planning: the model, inverse kinematics and a clock that stands still."""

    model = PANDA

    def gripper(self, timeout: float = 5.0):
        return grippers.PANDA.info  # what the simulated arm answers for the Panda hand

    def solve(self, position, orientation=None, seed=None):
        return inverse(PANDA, np.asarray(position, float), top_down(0.0) if orientation is None else orientation, PANDA.rest if seed is None else seed)

    def state(self, timeout: float = 0.0, newer_than: float | None = None):
        import types

        return types.SimpleNamespace(stamp=0.0, position=np.asarray(PANDA.rest, float))

    def frame(self, camera: str = "shoulder", timeout: float = 0.0):
        raise ArmTimeout("no camera in this stand-in")  # the obstacle map is given by hand


def test_planned_lines_are_straight_and_timed_within_the_limits():
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.05))  # type: ignore[arg-type]
    m.set_board(_estimate())
    start, end = np.array([0.45, -0.10, 0.16]), np.array([0.36, 0.12, 0.16])
    q0 = m.arm.solve(start, top_down(0.3))
    travel = m.paths.line(start, end, 0.3, 1.2, q0, m.settings.travel_speed)
    descent = m.paths.line(end, end - [0, 0, 0.11], 1.2, 1.2, travel.qs[-1], m.settings.approach_speed)
    times, qs = time_legs(PANDA, m.settings, q0, start, [travel, descent])
    assert np.all(np.diff(times) > 0)
    points = np.array([forward(PANDA, q)[:3, 3] for q in qs])
    lows = points[len(travel.qs) :]
    assert np.allclose(lows[:, :2], end[:2], atol=2e-4)  # the descent is vertical
    dt = np.diff(np.concatenate([[0.0], times]))
    joint_speed = np.abs(np.diff(np.vstack([q0, qs]), axis=0)) / dt[:, None]
    assert np.all(joint_speed <= 0.95 * PANDA.max_velocity + 1e-6)
    tool_speed = np.linalg.norm(np.diff(np.vstack([start, points]), axis=0), axis=1) / dt
    assert tool_speed[len(travel.qs) :].max() <= m.settings.approach_speed + 1e-6


def test_the_hand_does_not_reach_slots_a_large_board_near_the_robot_brings_to_its_base():
    """Lewis-sized squares, the board moved towards the robot's right and turned (the second game of a selfplay)."""
    near = _estimate(chess_sets.BoardPose(0.529, 0.074, math.radians(-22.5)), 0.055)
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.055))  # type: ignore[arg-type]
    m.set_board(near)
    slots = OffBoardSlots(near)
    assert not m.reaches(slots.graveyard(3))  # by the base: the arm would turn over on the way down
    assert m.reaches(slots.graveyard(1))
    m.set_board(_estimate(square_m=0.055))
    assert all(m.reaches(OffBoardSlots(_estimate(square_m=0.055)).graveyard(i)) for i in range(4))


# -- the simulated arm (slow) ----------------------------------------------------------------------


@pytest.mark.slow
def test_a_pawn_and_a_king_are_put_down_on_their_squares_standing():
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.board import locate

    spec = chess_sets.load_set("staunton")
    pose = chess_sets.BoardPose()
    position = chess.Board("4k3/8/8/8/8/8/3PPP2/3QKB2 w - - 0 1")  # the pawn and the king among neighbours
    with SimSession(seed=3, world_timeout=30.0) as sim:  # spawning a set waits on the physics: generous under load
        chess_sets.spawn_set(sim.world, spec, position, pose)
        manipulator = Manipulator(sim.arm, HeightTable.defaults(spec.board.square_m))
        assert manipulator.park()
        frame = sim.arm.request_frame("shoulder")
        estimate = locate(frame)
        assert estimate.found
        manipulator.heights = measure_heights(frame, estimate, position)
        assert manipulator.heights.height(chess.KING) == pytest.approx(chess_sets.piece_height(spec, chess.KING), abs=0.006)
        manipulator.set_board(estimate)
        manipulator.observe(frame)
        for src, dst, oid, piece_type in (("e2", "e4", "piece_e2_P", chess.PAWN), ("e1", "e2", "piece_e1_K", chess.KING)):
            outcome = manipulator.transfer(estimate.square_centre(src), estimate.square_centre(dst), piece_type)
            assert outcome.ok, outcome
            placed = next(o for o in sim.world.list() if o["id"] == oid)
            error = np.linalg.norm(np.asarray(placed["position"][:2]) - chess_sets.square_centre(spec, pose, dst)[:2])
            qx, qy, _, _ = placed["orientation"]
            assert error < 0.010, (src, dst, error)
            assert 1 - 2 * (qx * qx + qy * qy) > math.cos(math.radians(10))  # standing
        others = [o for o in sim.world.list() if o["id"].startswith("piece_") and o["id"] not in ("piece_e2_P", "piece_e1_K")]
        assert all(1 - 2 * (o["orientation"][0] ** 2 + o["orientation"][1] ** 2) > math.cos(math.radians(10)) for o in others)


def _knight_at_g1_among_the_back_rank(m: Manipulator) -> tuple[np.ndarray, float]:
    """The start position around g1 as cylinders (a tall king two files off, bishop, rook, pawns), the knight itself
    elongated along the files; returns the knight's foot (base frame) and its grasp height."""
    s = 0.05

    def at(square: str) -> tuple[float, float]:
        sq = chess.parse_square(square)
        return (chess.square_file(sq) - 3.5) * s, (chess.square_rank(sq) - 3.5) * s

    obstacles = ObstacleMap(m.estimate)  # type: ignore[arg-type]
    for square, radius, height in (
        ("e1", 0.018, 0.094),
        ("f1", 0.016, 0.070),
        ("h1", 0.016, 0.058),
        ("e2", 0.013, 0.050),
        ("f2", 0.013, 0.050),
        ("g2", 0.013, 0.050),
        ("h2", 0.013, 0.050),
    ):
        obstacles.add(_cylinder(*at(square), radius, height))
    knight = _cylinder(*at("g1"), 0.018, 0.061)
    knight.elongation, knight.minor_angle = 2.2, 0.0
    obstacles.add(knight)
    m.obstacles = obstacles
    foot = m.estimate.to_base(np.array([[*at("g1"), 0.0]]))[0]  # type: ignore[union-attr]
    return foot, m.heights.grasp_height(chess.KNIGHT)


def test_room_for_the_hand_is_judged_without_the_pieces_named_and_nothing_changes():
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.05))  # type: ignore[arg-type]
    m.set_board(_estimate())
    s = 0.05
    e2 = chess.E2
    obstacles = ObstacleMap(m.estimate)  # type: ignore[arg-type]
    around = [sq for sq in chess.SQUARES if chess.square_distance(sq, e2) == 1]
    for sq in around:  # tall, wide pieces on every neighbouring square: no room for fingers or palm
        obstacles.add(_cylinder((chess.square_file(sq) - 3.5) * s, (chess.square_rank(sq) - 3.5) * s, 0.021, 0.095))
    obstacles.add(_cylinder((chess.square_file(e2) - 3.5) * s, (chess.square_rank(e2) - 3.5) * s, 0.012, 0.05))
    m.obstacles = obstacles
    before = [o.xy.tolist() for o in m.obstacles.obstacles]  # type: ignore[union-attr]
    centre = m.estimate.square_centre("e2")  # type: ignore[union-attr]
    neighbours = [m.estimate.square_centre(chess.square_name(sq)) for sq in around]  # type: ignore[union-attr]
    assert not m.has_room(centre, chess.PAWN)
    assert m.has_room(centre, chess.PAWN, without=neighbours)
    assert [o.xy.tolist() for o in m.obstacles.obstacles] == before  # type: ignore[union-attr]


def test_a_knight_is_gripped_across_its_narrow_side_or_near_it_never_obliquely():
    # Gripped obliquely (45-75 degrees off its narrow side) a knight turns in the jaws about the closing axis and
    # is set down tilted, off its square, or carried away; near its narrow side or along its length it is held.
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.05))  # type: ignore[arg-type]
    m.set_board(_estimate())
    foot, offset = _knight_at_g1_among_the_back_rank(m)
    travel_z = m.workspace.travel_height(None)
    highest = m.heights.height(chess.KNIGHT) - m.heights.top_margin_m
    chosen = []
    for raise_by in (0.0, 0.25, 0.5, 0.75, 1.0):
        for margin in (m.settings.hand_margin_m, m.settings.tight_margin_m):
            try:
                grasp, _, _ = m.grasps.choose(
                    foot, 0.0, offset + raise_by * (highest - offset), 0.03, chess.KNIGHT, True, None, np.asarray(PANDA.rest, float), travel_z, margin_m=margin
                )
            except ManipulationFailure:  # no room at this height: the manipulator tries the next
                continue
            chosen.append(math.degrees(grasp.angle) % 180.0)
    assert chosen, "some grasp of the knight fits"
    for degrees in chosen:
        off_narrow = min(degrees, 180.0 - degrees)
        assert off_narrow <= 30.0 + 1e-6 or abs(degrees - 90.0) < 1e-6, chosen


def test_a_pick_is_planned_at_a_height_that_clears_and_suits_the_place_too():
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.05))  # type: ignore[arg-type]
    m.set_board(_estimate())
    foot, offset = _knight_at_g1_among_the_back_rank(m)
    q = np.asarray(PANDA.rest, float)
    grasp, _, height = m.grasps.plan_pick(foot, 0.0, chess.KNIGHT, None, q, None)
    assert height >= offset - 1e-12 and grasp.clearance >= m.settings.tight_margin_m
    degrees = math.degrees(grasp.angle) % 180.0
    assert min(degrees, 180.0 - degrees) <= 30.0 + 1e-6 or abs(degrees - 90.0) < 1e-6  # the knight's rule holds here too
    dst = m.workspace.foot(m.estimate.square_centre("f3"))  # type: ignore[union-attr]
    with_place, _, place_height = m.grasps.plan_pick(foot, 0.0, chess.KNIGHT, None, q, dst)
    assert place_height >= height - 1e-12 and m.grasps.can_release(dst, place_height, with_place, chess.KNIGHT, q)


def test_a_knight_is_opened_for_wider_the_further_the_jaws_turn_from_its_narrow_side():
    m = Manipulator(_ModelArm(), HeightTable.defaults(0.05))  # type: ignore[arg-type]
    m.set_board(_estimate())
    widths = [m.widths.elongated_width(chess.KNIGHT, 0.05, 0.0, math.radians(d)) for d in (0, 10, 20, 30, 90)]
    assert widths[0] < widths[1] < widths[2] < widths[3] <= widths[4] + 0.01
    m.widths_[(chess.KNIGHT, 0)] = [0.0295]  # a grasp across its narrow side met 29.5 mm
    assert m.widths.elongated_width(chess.KNIGHT, 0.05, 0.0, 0.0) == pytest.approx(0.0275)


@pytest.mark.slow
def test_a_knight_moved_from_among_the_back_rank_is_set_down_standing_on_its_square():
    # g1 -> f3 from the start position, the first move that left a knight tipped over in selfplay: the hand fits
    # only obliquely near the king, and a knight squeezed hard there turned in the jaws and was set down askew
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.board import locate, orient_by_position

    spec = chess_sets.load_set("staunton")
    pose = chess_sets.BoardPose()
    with SimSession(seed=0, world_timeout=30.0) as sim:  # spawning a set waits on the physics: generous under load
        chess_sets.spawn_set(sim.world, spec, chess.Board(), pose)
        manipulator = Manipulator(sim.arm, HeightTable.defaults(spec.board.square_m))
        assert manipulator.park()
        frame = sim.arm.request_frame("shoulder")
        estimate = orient_by_position(frame, locate(frame))
        manipulator.heights = measure_heights(frame, estimate, chess.Board())
        manipulator.set_board(estimate)
        manipulator.observe(frame)
        outcome = manipulator.transfer(estimate.square_centre("g1"), estimate.square_centre("f3"), chess.KNIGHT)
        assert outcome.ok, outcome
        angle = math.degrees(manipulator.last_grasp_.angle) % 180.0
        assert min(angle, 180.0 - angle) <= 35.0 or abs(angle - 90.0) < 1.0  # near its narrow side (or along it)
        assert manipulator.park()
        knight = next(o for o in sim.world.list() if o["id"] == "piece_g1_N")
        error = np.linalg.norm(np.asarray(knight["position"][:2]) - chess_sets.square_centre(spec, pose, "f3")[:2])
        qx, qy, _, _ = knight["orientation"]
        assert error < 0.005, error
        assert 1 - 2 * (qx * qx + qy * qy) > math.cos(math.radians(5))  # standing upright


# -- sending, against a stand-in driver on the bus ---------------------------------------------------


class _StandInDriver:
    """Joint states on a fast clock; takes holds and trajectories, as the real driver does: a trajectory starts when it
    is received (``delay_s`` of robot time later: a message that arrived late) and ends at its last waypoint on time,
    with a ``trajectory_done`` event. The first ``refuse`` trajectories are refused with an ``event/arm`` of kind ``kind``.
    """

    def __init__(self, bus, refuse: int = 0, kind: str = "stale", delay_s: float = 0.0) -> None:
        self.bus, self.refuse, self.kind, self.delay_s = bus, refuse, kind, delay_s
        self.position, self.mode, self.clock = PANDA.rest.copy(), "idle", 0.0
        self.trajectories = 0
        self.running: tuple[float, float, np.ndarray, str] | None = None  # start, end, last waypoint, id
        self.stop = threading.Event()
        bus.subscribe("cmd/joint_targets", self._on_target)
        bus.subscribe("cmd/trajectory", self._on_trajectory)
        self.thread = threading.Thread(target=self._states, daemon=True)
        self.thread.start()

    def _on_target(self, _key, payload) -> None:
        self.mode, self.running = "streaming", None

    def _on_trajectory(self, _key, payload) -> None:
        self.trajectories += 1
        if self.trajectories <= self.refuse:
            detail = "cmd/trajectory: Trajectory.stamp: 0.4 s late"
            self.bus.put("event/arm", encode(ArmEvent(0.0, "refused", detail, {"key": "cmd/trajectory", "kind": self.kind})))
            return
        message = decode(payload, Trajectory)
        start = self.clock + self.delay_s
        self.running = (start, start + float(message.times[-1]), message.positions[-1].copy(), message.id)

    def _states(self) -> None:
        zeros = np.zeros(7)
        while not self.stop.wait(0.005):
            self.clock += 0.02
            if self.running is not None and self.clock >= self.running[0]:
                self.mode = "trajectory"
                if self.clock >= self.running[1]:
                    self.position, self.mode = self.running[2], "idle"
                    self.bus.put("event/arm", encode(ArmEvent(self.clock, "trajectory_done", self.running[3])))
                    self.running = None
            self.bus.put(
                "sensor/joint_state", encode(JointState(self.clock, list(PANDA.joint_names), self.position.copy(), zeros, zeros, 0.04, False, self.mode))
            )


def _send_one(driver_settings: dict, run: typing.Callable[[Executor, list[Leg]], None]) -> _StandInDriver:
    """One joint-space leg sent by an Executor through a real Arm client to a stand-in driver on the bus."""
    server, client = bus_pair()
    robot = f"send-{uuid.uuid4().hex[:8]}"
    goal = PANDA.rest + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with Bus(server, robot) as driver_bus, Bus(client, robot) as learner:
        driver = _StandInDriver(driver_bus, **driver_settings)
        arm = Arm(learner)
        try:
            arm.state(timeout=10)
            qs = [PANDA.rest + (goal - PANDA.rest) * f for f in (0.5, 1.0)]
            run(Executor(arm, ManipulationSettings(settle_s=0.5)), [Leg(qs, [forward(PANDA, q)[:3, 3] for q in qs], [0.5, 0.5], True)])
        finally:
            driver.stop.set()
            arm.close()
            driver.thread.join(2)
    return driver


@pytest.mark.parametrize(("refuse", "kind", "sent"), [(1, "stale", 2), (1, "malformed", 1), (3, "stale", 3)])
def test_a_trajectory_refused_as_late_is_sent_again_and_any_other_refusal_fails_at_once(refuse, kind, sent):
    def run(executor: Executor, legs: list[Leg]) -> None:
        if refuse < 3 and kind == "stale":
            state = executor.run(legs, PANDA.rest.copy(), tolerance_m=0.01)
            assert np.allclose(state.position, legs[-1].qs[-1])
            assert any("sending it again" in what for _, what in executor.trace)
        else:
            with pytest.raises(ManipulationFailure, match="refused the trajectory") as failure:
                executor.run(legs, PANDA.rest.copy(), tolerance_m=0.01)
            assert failure.value.cause == "arm"

    assert _send_one({"refuse": refuse, "kind": kind}, run).trajectories == sent


def test_a_trajectory_that_arrives_late_is_judged_after_it_ran_not_when_its_time_was_up():
    # the robot's clock runs on while the message is on its way (a loaded machine, an unpaced simulation): judged by
    # the clock alone, the arm would still stand where it was, and the motion be reported stopped a long way off
    def run(executor: Executor, legs: list[Leg]) -> None:
        state = executor.run(legs, PANDA.rest.copy(), tolerance_m=0.01)
        assert np.allclose(state.position, legs[-1].qs[-1])

    assert _send_one({"delay_s": 4.0}, run).trajectories == 1
