"""Chess perception from shoulder frames: the board locator, occupancy, pausing for hands, piece colours.

The fast tests render frames in this process exactly as the simulated arm's
renderer does (the same pybullet scene built from the same object specs of
:mod:`~groundling.plugins.actuators.simarm.chess_sets`, the same camera
matrices, the PrimeSense depth model), so perception sees what it would see
over the bus, but without starting a driver. Each frame is rendered once per
machine (recorded into pytest's cache, keyed by the scene and the simulator's
sources), its noise seeded by what it shows. The slow test goes through a
real ``groundling arm`` subprocess and the bus.

Perception itself never imports pybullet; only this test's studio does.
"""

from __future__ import annotations

import hashlib
import math
import random
import subprocess
import sys
import typing
from pathlib import Path

import chess
import numpy as np
import pybullet
import pytest

from groundling.bus.sensors import RGBDFrame
from groundling.camera import project
from groundling.plugins.actuators.simarm import chess_sets, scene
from groundling.plugins.actuators.simarm.camera_model import Intrinsics, PrimeSenseModel, linear_depth, opengl_projection, opengl_view
from groundling.plugins.actuators.simarm.chess_sets import BoardPose, ChessSetSpec
from groundling.plugins.perception.chess.board import (
    CANNOT_TELL,
    NOT_FOUND,
    BoardEstimate,
    BoardLocator,
    BoardTracker,
    locate,
    orient_by_position,
    saddle_points,
)
from groundling.plugins.perception.chess.occupancy import BLACK, EMPTY, OK, PAUSED, WHITE, BoardState, ChessPerceiver, ColourModel, OccupancyDetector
from groundling.robot.client import TUCKED

SHIPPED = ("staunton", "lewis", "ball")
DEFAULT_POSE = BoardPose()
MM = 0.001


# -- a studio: the simulated arm's scene and renderer, in this process ---------------------


def _renderer_digest() -> str:
    """What a recorded frame depends on besides its scene: the simulator's geometry, sets, meshes and camera model."""
    from groundling.plugins.actuators.simarm import camera_model, chess_meshes

    digest = hashlib.sha1(pybullet.__file__.encode())
    for module in (scene, chess_sets, chess_meshes, camera_model):
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()[:16]


class Studio:
    """A render-only copy of the workcell (table, tucked Panda) that draws shoulder frames of chess scenes.

    Frames are recorded once into ``folder`` (pytest's cache) under a hash of
    the scene and of the simulator's sources, so a changed simulator records
    them again.
    """

    def __init__(self, folder: Path | None = None) -> None:
        self.folder = folder
        self.digest = _renderer_digest()
        self.client = scene.connect()
        scene.build_static(self.client)
        robot = scene.build_robot(self.client)
        revolute = [
            j
            for j in range(pybullet.getNumJoints(robot, physicsClientId=self.client))
            if pybullet.getJointInfo(robot, j, physicsClientId=self.client)[2] == pybullet.JOINT_REVOLUTE
        ]
        for joint, angle in zip(revolute, TUCKED):
            pybullet.resetJointState(robot, joint, angle, physicsClientId=self.client)
        self.bodies: list[int] = []
        self.cache: dict[str, RGBDFrame] = {}

    def frame(
        self, objects: typing.Sequence[scene.ObjectSpec], key: str, eye: typing.Sequence[float] | None = None, target: typing.Sequence[float] | None = None
    ) -> RGBDFrame:
        if key in self.cache:
            return self.cache[key]
        name = hashlib.sha1(f"{self.digest}|{key}|{eye}|{target}".encode()).hexdigest()[:20]
        path = self.folder / f"{name}.npz" if self.folder is not None else None
        if path is not None and path.exists():
            data = np.load(path, allow_pickle=False)
            camera = data["camera"]
            frame = RGBDFrame(0.0, "shoulder", 640, 480, *map(float, camera[:4]), [float(v) for v in camera[4:]], data["rgb"], data["depth"])
            self.cache[key] = frame
            return frame
        for body in self.bodies:
            pybullet.removeBody(body, physicsClientId=self.client)
        self.bodies = [scene.build_object(self.client, o, static=True) for o in objects]
        T = scene.shoulder_pose() if eye is None else scene.look_at(eye, target)
        intr = Intrinsics.from_fov(640, 480, scene.SHOULDER_HFOV_DEG)
        _, _, rgba, buffer, _ = pybullet.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=opengl_view(T),
            projectionMatrix=opengl_projection(intr, 0.05, 8.0),
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=0,
            lightDirection=[0.4, 0.2, 1.0],
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, np.uint8).reshape(intr.height, intr.width, 4)[:, :, :3].copy()
        true_depth = linear_depth(np.asarray(buffer, np.float32).reshape(intr.height, intr.width), 0.05, 8.0)
        rng = np.random.default_rng(int(hashlib.sha1(key.encode()).hexdigest()[:8], 16))
        depth = PrimeSenseModel().apply(true_depth, intr, rng)
        frame = RGBDFrame(0.0, "shoulder", intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy, [float(v) for v in T.reshape(16)], rgb, depth)
        self.cache[key] = frame
        if path is not None:
            partial = path.with_suffix(".partial.npz")
            np.savez_compressed(partial, rgb=rgb, depth=depth, camera=np.array([intr.fx, intr.fy, intr.cx, intr.cy, *frame.pose]))
            partial.replace(path)
        return frame

    def chess(
        self,
        spec: ChessSetSpec,
        fen: str,
        pose: BoardPose = DEFAULT_POSE,
        *,
        hand: tuple[str, float] | None = None,
        forearm: bool = True,
        eye: typing.Sequence[float] | None = None,
        target: typing.Sequence[float] | None = None,
    ) -> RGBDFrame:
        objects = chess_sets.board_objects(spec, pose) + chess_sets.piece_objects(spec, pose, fen)
        if hand is not None:
            objects += [o for o in chess_sets.hand_objects(spec, pose, *hand) if forearm or o.id != "hand_forearm"]
        key = f"{spec}|{fen}|{pose}|{hand}|{forearm}|{eye}|{target}"
        return self.frame(objects, key, eye, target)

    def close(self) -> None:
        pybullet.disconnect(physicsClientId=self.client)


@pytest.fixture(scope="module")
def studio(request) -> typing.Iterator[Studio]:
    cache = getattr(request.config, "cache", None)  # absent under -p no:cacheprovider: render every time
    s = Studio(cache.mkdir("groundling-chess-frames") if cache is not None else None)
    yield s
    s.close()


def random_position(seed: int) -> str:
    """A legal position 10-80 random moves into a game."""
    rng = random.Random(seed)
    board = chess.Board()
    for _ in range(rng.randint(10, 80)):
        moves = list(board.legal_moves)
        if not moves:
            break
        board.push(rng.choice(moves))
    return board.board_fen()


def pose_error(estimate: BoardEstimate, pose: BoardPose) -> tuple[float, float, float]:
    """(centre error in m, yaw error in deg, tilt in deg) of an estimate against the true board pose."""
    T, E = pose.matrix(), estimate.T_base_board
    centre = float(np.linalg.norm(E[:3, 3] - T[:3, 3]))
    yaw = math.degrees(math.atan2(np.cross(T[:3, 0], E[:3, 0])[2], T[:3, 0] @ E[:3, 0]))
    tilt = math.degrees(math.acos(min(1.0, float(E[:3, 2] @ T[:3, 2]))))
    return centre, abs(yaw), tilt


def shipped_case(name: str) -> tuple[ChessSetSpec, BoardPose]:
    spec = chess_sets.load_set(name)
    return spec, chess_sets.random_pose(spec, SHIPPED.index(name) + 1)


# -- the locator ------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_board_pose_is_found_within_millimetres(studio, name):
    spec, pose = shipped_case(name)
    estimate = locate(studio.chess(spec, chess.STARTING_FEN, pose))
    assert estimate.found, estimate
    centre, yaw, tilt = pose_error(estimate, pose)
    assert centre < 2 * MM and yaw < 0.3 and tilt < 0.3, (centre, yaw, tilt)
    assert abs(estimate.square_m - spec.board.square_m) < 0.5 * MM
    for square in ("a1", "h1", "e4", "a8", "h8"):  # the a1 corner and the orientation are right
        assert np.linalg.norm(estimate.square_centre(square) - chess_sets.square_centre(spec, pose, square)) < 3 * MM
    assert estimate.corners >= 40 and estimate.residual_m < 2 * MM and estimate.contrast > 30
    assert np.allclose(estimate.square_centres()[chess.E4], estimate.square_centre("e4"))
    assert estimate.square_of(estimate.square_centres()[[0, 27, 63]]).tolist() == [0, 27, 63]


def test_a_hand_hiding_corners_does_not_lose_the_board(studio):
    spec, pose = shipped_case("staunton")
    frame = studio.chess(spec, chess.STARTING_FEN, pose, hand=("d4", 0.13))
    estimate = locate(frame)
    assert estimate.found and estimate.corners < 45, estimate
    centre, yaw, tilt = pose_error(estimate, pose)
    assert centre < 3 * MM and yaw < 0.5 and tilt < 0.5


def test_corners_blotted_out_of_the_image_do_not_lose_the_board(studio):
    spec, pose = shipped_case("lewis")
    frame = studio.chess(spec, chess.STARTING_FEN, pose)
    corners = locate(frame).corners_px
    grey = np.array([128, 128, 128], np.uint8)
    # a grey band across the middle ranks hides almost half the corners
    lo, hi = np.percentile(corners[:, 1], [30, 70])
    rgb = frame.rgb.copy()
    rgb[int(lo) : int(hi)] = grey
    banded = locate(RGBDFrame(**{**vars(frame), "rgb": rgb}))
    assert banded.found and banded.corners <= 35, banded
    centre, yaw, tilt = pose_error(banded, pose)
    assert centre < 3 * MM and yaw < 0.5 and tilt < 0.5
    # with the left half painted out the rest could lie in more than one place: never a wrong pose
    rgb = frame.rgb.copy()
    rgb[:, : int(np.median(corners[:, 0]))] = grey
    half = locate(RGBDFrame(**{**vars(frame), "rgb": rgb}))
    assert half.status == CANNOT_TELL or pose_error(half, pose)[0] < 3 * MM, half


def test_no_board_is_not_found_and_never_raises(studio):
    empty = studio.frame([], "empty table")
    assert locate(empty).status == NOT_FOUND
    blocks = [
        scene.ObjectSpec(
            f"b{i}",
            "box",
            [0.04, 0.04, 0.04],
            rgba=[0.9 * (i % 2), 0.3, 0.8 * (i % 3 == 0), 1.0],
            mass=0.0,
            position=[0.35 + 0.08 * (i % 4), -0.15 + 0.1 * (i // 4), 0.02],
        )
        for i in range(12)
    ]
    estimate = locate(studio.frame(blocks, "blocks"))
    assert estimate.status == NOT_FOUND and estimate.reason and not estimate.found
    with pytest.raises(ValueError):
        estimate.square_centre("e4")
    rng = np.random.default_rng(0)
    noise = RGBDFrame(
        **{**vars(empty), "rgb": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8), "depth": rng.uniform(0.5, 3.0, (480, 640)).astype(np.float32)}
    )
    assert locate(noise).status in (NOT_FOUND, CANNOT_TELL)
    no_depth = RGBDFrame(**{**vars(empty), "depth": None})
    assert locate(no_depth).status == CANNOT_TELL
    holes = RGBDFrame(**{**vars(empty), "depth": np.full((480, 640), np.nan, np.float32)})
    assert locate(holes).status in (NOT_FOUND, CANNOT_TELL)


def test_a_board_seen_at_a_grazing_angle_cannot_be_told(studio):
    spec = chess_sets.load_set("staunton")
    for eye in ((1.3, 0.3, 0.2), (1.5, 0.0, 0.1)):
        estimate = locate(studio.chess(spec, chess.STARTING_FEN, eye=eye, target=(0.5, 0.0, 0.014)))
        assert estimate.status == CANNOT_TELL, estimate
        assert "oblique" in estimate.reason or "too small" in estimate.reason


def test_the_tracker_follows_a_slid_board_and_searches_again_after_a_jump(studio):
    spec = chess_sets.load_set("ball")
    tracker = BoardTracker()
    for step, (pose, tracked) in enumerate([(BoardPose(), False), (BoardPose(0.51, 0.01, 0.05), True), (BoardPose(0.46, -0.06, -0.35), False)]):
        estimate = tracker.update(studio.chess(spec, chess.STARTING_FEN, pose))
        assert estimate.found and estimate.tracked == tracked, (step, estimate)
        centre, yaw, _ = pose_error(estimate, pose)
        assert centre < 2 * MM and yaw < 0.3, (step, centre, yaw)


def test_the_half_turn_follows_the_robot_side_or_the_initial_position(studio):
    spec = chess_sets.load_set("staunton")
    pose = BoardPose(yaw=math.pi)  # black's side towards the robot
    frame = studio.chess(spec, chess.STARTING_FEN, pose)
    by_side = locate(frame)
    assert pose_error(by_side, pose)[1] > 179  # the robot-side rule puts rank 1 near the robot ...
    fixed = orient_by_position(frame, by_side)  # ... the pieces say otherwise
    centre, yaw, _ = pose_error(fixed, pose)
    assert centre < 2 * MM and yaw < 0.3
    assert orient_by_position(frame, fixed) is fixed
    assert pose_error(BoardLocator(near_side="black").locate(frame), pose)[1] < 0.3
    state = ChessPerceiver().start(frame)  # the game loop settles it from the initial position by default
    assert state.ok and pose_error(state.estimate, pose)[1] < 0.3
    assert state.compare(chess.STARTING_FEN) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}


def test_saddle_points_find_the_inner_corners(studio):
    spec, pose = shipped_case("ball")
    frame = studio.chess(spec, "8/8/8/8/8/8/8/8", pose)
    grey = frame.rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    uv, response = saddle_points(grey)
    s = spec.board.square_m
    corners = np.array([[(f - 3) * s, (r - 3) * s, 0.0] for f in range(7) for r in range(7)])
    truth = project(pose.to_base(corners), frame.intrinsics, frame.T_base_camera)
    nearest = np.min(np.linalg.norm(truth[:, None, :] - uv[None, :, :], axis=2), axis=1)
    assert np.all(nearest < 0.7), nearest.max()  # all 49 inner corners, to sub-pixel
    assert len(uv) == len(response) and len(uv) < 80  # and not much else


# -- occupancy and colour ------------------------------------------------------------------


def check_positions(studio: Studio, spec: ChessSetSpec, pose: BoardPose, fens: list[str]) -> ChessPerceiver:
    perceiver = ChessPerceiver()
    start = perceiver.start(studio.chess(spec, chess.STARTING_FEN, pose))
    assert start.ok and start.compare(chess.STARTING_FEN) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}, start
    for fen in fens:
        state = perceiver.update(studio.chess(spec, fen, pose))
        assert state.ok and state.fresh, state
        assert state.placement() == BoardState.from_placement(fen).placement(), (fen, state)
        assert state.compare(fen) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}
        assert np.all(state.confidence >= 0.5)
    return perceiver


@pytest.mark.parametrize("name", SHIPPED)
def test_occupancy_and_colours_of_random_positions(studio, name):
    spec, pose = shipped_case(name)
    check_positions(studio, spec, pose, [random_position(10 * SHIPPED.index(name) + k) for k in range(2)])


@pytest.mark.parametrize("seed", [101, 102, 104])
def test_occupancy_and_colours_on_unseen_sets(studio, seed):
    spec = chess_sets.variant(seed)
    assert 0.8 <= spec.pieces.scale <= 1.2
    check_positions(studio, spec, chess_sets.random_pose(spec, seed), [random_position(seed)])


def test_a_hand_over_the_board_pauses_until_it_has_gone(studio):
    spec, pose = shipped_case("staunton")
    perceiver = ChessPerceiver()
    start = perceiver.start(studio.chess(spec, chess.STARTING_FEN, pose))
    for over, height in (("e4", 0.13), ("b7", 0.08), ("g2", 0.25)):
        state = perceiver.update(studio.chess(spec, chess.STARTING_FEN, pose, hand=(over, height)))
        assert state.status == PAUSED and not state.fresh and state.reason, state
        assert np.array_equal(state.squares, start.squares)  # no update while the hand is there
    after = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR"
    state = perceiver.update(studio.chess(spec, after, pose))
    assert state.ok and state.fresh and state.compare(after)["occupancy_accuracy"] == 1.0
    assert state.squares[chess.E4] == WHITE and state.squares[chess.E2] == EMPTY


def test_a_low_hand_without_an_arm_in_view_pauses_too(studio):
    spec, pose = shipped_case("ball")
    estimate = locate(studio.chess(spec, chess.STARTING_FEN, pose))
    frame = studio.chess(spec, chess.STARTING_FEN, pose, hand=("d5", 0.05), forearm=False)
    occupancy = OccupancyDetector().measure(frame, estimate)
    assert occupancy.status == PAUSED and "wider than a piece" in occupancy.reason


def test_occupancy_reports_its_geometry(studio):
    spec, pose = shipped_case("lewis")
    frame = studio.chess(spec, chess.STARTING_FEN, pose)
    estimate = locate(frame)
    occupancy = OccupancyDetector().measure(frame, estimate)
    assert occupancy.ok and set(occupancy.squares()) == {chess.square_name(s) for s in chess.BaseBoard().piece_map()}
    heights = occupancy.height_m
    king = chess_sets.piece_height(spec, "king")
    assert abs(heights[chess.E1] - king) < 0.015 and heights[chess.E4] == 0.0
    assert set(np.unique(occupancy.pixel_square // 8)) == {0, 1, 6, 7}
    not_found = OccupancyDetector().measure(frame, BoardEstimate(NOT_FOUND, "nothing there"))
    assert not_found.status == NOT_FOUND and not not_found.occupied.any()


def test_the_colour_model_needs_both_sides(studio):
    spec, pose = shipped_case("staunton")
    one_side = studio.chess(spec, "8/8/8/8/8/8/PPPPPPPP/RNBQKBNR", pose)
    with pytest.raises(ValueError, match="both sides"):
        ColourModel().fit(one_side, locate(one_side))
    kings = studio.chess(spec, "4k3/8/8/8/8/8/8/4K3", pose)
    estimate = locate(kings)
    occupancy = OccupancyDetector().measure(kings, estimate)
    with pytest.raises(ValueError, match="not fitted"):
        ColourModel().predict(kings, occupancy)
    opening = studio.chess(spec, chess.STARTING_FEN, pose)
    model = ColourModel().fit(opening, locate(opening))
    colour, confidence = model.predict(kings, occupancy)
    assert colour[chess.E1] == WHITE and colour[chess.E8] == BLACK and colour[chess.E4] == EMPTY
    assert confidence[chess.E1] > 0.8 and "ColourModel(white Lab" in repr(model)


# -- values ---------------------------------------------------------------------------------


def test_board_state_reads_and_prints_symmetrically():
    fen = "r3k2r/8/8/3pP3/8/8/8/R3K2R"
    state = BoardState.from_placement(fen)
    assert state.placement() == "p3p2p/8/8/3pP3/8/8/8/P3P2P"
    assert BoardState.from_placement(state.placement()).placement() == state.placement()
    assert state.grid()[0, 0] == WHITE and state.grid()[7, 4] == BLACK and state.grid()[4, 3] == BLACK
    assert state.compare(fen) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}
    wrong = BoardState(OK, np.where(state.squares == BLACK, WHITE, state.squares).astype(np.int8), np.ones(64))
    assert wrong.compare(fen) == {"occupancy_accuracy": 1.0, "color_accuracy": 0.5}
    assert "p . . . p . . p" in repr(state)
    assert BoardEstimate(NOT_FOUND, "no grid").found is False and "no grid" in repr(BoardEstimate(NOT_FOUND, "no grid"))


def test_perception_does_not_import_the_simulator():
    code = (
        "import sys; import groundling.plugins.perception.chess.occupancy, groundling.plugins.perception.chess.board; "
        "bad = [m for m in sys.modules if m.startswith('pybullet') or m.startswith('groundling.plugins.actuators.simarm')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


# -- through the bus ------------------------------------------------------------------------


@pytest.mark.slow
def test_perception_through_a_running_arm():
    from groundling.plugins.actuators.simarm.session import SimSession

    spec = chess_sets.load_set("lewis")
    pose = chess_sets.random_pose(spec, 11)
    with SimSession(seed=4) as sim:
        assert sim.arm.tuck(timeout=60)

        def look(fen: str, hand: tuple[str, float] | None = None) -> RGBDFrame:
            chess_sets.spawn_set(sim.world, spec, fen, pose)
            hands = [o["id"] for o in sim.world.list() if o["id"].startswith("hand_")]
            if hands:
                sim.world.remove(*hands)
            if hand is not None:
                sim.world.spawn(*chess_sets.hand_objects(spec, pose, *hand))
            return sim.arm.request_frame("shoulder", timeout=30)

        perceiver = ChessPerceiver()
        start = perceiver.start(look(chess.STARTING_FEN))
        assert start.ok, start
        centre, yaw, tilt = pose_error(start.estimate, pose)
        assert centre < 3 * MM and yaw < 0.5 and tilt < 0.5
        assert start.compare(chess.STARTING_FEN) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}
        fen = random_position(5)
        state = perceiver.update(look(fen))
        assert state.compare(fen) == {"occupancy_accuracy": 1.0, "color_accuracy": 1.0}, (fen, state)
        paused = perceiver.update(look(fen, hand=("e5", 0.13)))
        assert paused.status == PAUSED and np.array_equal(paused.squares, state.squares)
        again = perceiver.update(look(fen))
        assert again.ok and again.compare(fen)["occupancy_accuracy"] == 1.0


# -- beliefs and behaviours -----------------------------------------------------------------


def _beliefs() -> list:
    from groundling.plugins.perception.chess import api

    T = np.eye(4)
    T[:3, 3] = [0.5, 0.0, 0.02]
    squares = api.occupancy_of(chess.Board())
    return [
        api.BoardBelief("found", 12.5, T, 0.05, camera="shoulder"),
        api.BoardBelief("not_found", 1.0, reason="no grid"),
        api.PiecesBelief(3.0, 0.05, {"pawn": 0.045, "king": 0.09}, ("pawn",), np.array([[200.0, 128, 128], [40, 130, 126]])),
        api.OccupancyBelief("ok", 4.0, squares, np.full(64, 0.9), settled=True),
        api.OccupancyBelief("paused", 4.5, squares, np.zeros(64), "a hand", fresh=False),
        api.MoveBelief("move", chess.STARTING_FEN, 5.0, "e2e4", ("e2e4",), "e2 white -> empty, e4 empty -> white"),
        api.MoveBelief("illegal", chess.STARTING_FEN, 5.0, seen="e2 white -> empty", astray=(21,)),
    ]


@pytest.mark.parametrize("index", range(7))
def test_chess_beliefs_round_trip_through_json(index):
    import json

    from groundling.beliefs import from_any_dict

    belief = _beliefs()[index]
    data = json.loads(json.dumps(belief.to_dict()))
    again = from_any_dict(data)
    assert type(again) is type(belief) and again.to_dict() == belief.to_dict()
    for name, value in vars(belief).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(getattr(again, name), value) and getattr(again, name).dtype == value.dtype


def test_chess_beliefs_refuse_what_they_cannot_be():
    from groundling.beliefs import BeliefError
    from groundling.plugins.perception.chess import api

    good = api.OccupancyBelief("ok", 1.0, api.occupancy_of(chess.Board()), np.ones(64)).to_dict()
    with pytest.raises(BeliefError, match="squares"):
        api.OccupancyBelief.from_dict({**good, "squares": [3] * 64})
    with pytest.raises(BeliefError, match="version"):
        api.OccupancyBelief.from_dict({**good, "version": 99})
    with pytest.raises(BeliefError, match=r"chess\.board"):
        api.BoardBelief.from_dict(good)
    with pytest.raises(BeliefError, match="T_base_board"):
        api.BoardBelief.from_dict({**api.BoardBelief("found", 1.0).to_dict(), "T_base_board": [[1, 0], [0, 1]]})


def test_the_board_belief_gives_the_estimates_geometry():
    from groundling.plugins.perception.chess import api

    T = np.eye(4)
    T[:3, 3] = [0.5, 0.1, 0.02]
    belief = api.BoardBelief("found", 1.0, T, 0.05)
    estimate = belief.estimate()
    for square in (chess.A1, chess.E4, chess.H8):
        assert np.allclose(belief.square_centre(square), estimate.square_centre(square))
    assert api.BoardBelief.of(estimate).to_dict() == belief.to_dict()
    assert api.placement_of(api.occupancy_of(chess.Board())) == BoardState.from_placement(chess.STARTING_FEN).placement()


class _FramesArm:
    """An arm client that hands out recorded shoulder frames, the last one for ever."""

    def __init__(self, frames: list[RGBDFrame]) -> None:
        self.frames = frames

    def request_frame(self, camera: str = "palm", **kwargs: typing.Any) -> RGBDFrame:
        return self.frames.pop(0) if len(self.frames) > 1 else self.frames[0]

    def abort(self, reason: str = "") -> None:
        pass

    def resume(self) -> None:
        pass


def test_the_perception_behaviours_write_beliefs_from_frames(studio, tmp_path):
    import py_trees

    from groundling.plugins.perception.chess import api
    from groundling.runtime import Runtime
    from groundling.trees.loader import load_tree
    from groundling.trees.runner import TreeRunner

    spec = chess_sets.load_set("staunton")
    moved = chess.Board()
    moved.push_uci("e2e4")
    start = studio.chess(spec, chess.STARTING_FEN)
    frames = [start] * 4 + [studio.chess(spec, moved.board_fen())]  # find_board, pieces (colours, 3 for heights), then e4
    path = tmp_path / "perceive.yaml"
    path.write_text(f"""
name: perceive
blackboard:
  /chess/position: "{chess.STARTING_FEN}"
  /chess/expected: "{chess.STARTING_BOARD_FEN}"
root:
  sequence:
    - do: chess.find_board
    - do: chess.pieces
    - do: chess.occupancy
      with: {{wait_for: change, expected_key: /chess/expected, timeout_s: 30}}
    - do: chess.moves
""")
    with Runtime.create() as runtime:
        runtime.shared("arm.client", lambda: _FramesArm(frames))
        tree = load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
        assert TreeRunner(tree, runtime, rate_hz=0).run().status == "success"
        reader = py_trees.blackboard.Client(name="test reader")
        for key in (api.BOARD, api.PIECES, api.OCCUPANCY, api.MOVE):
            reader.register_key(key=key, access=py_trees.common.Access.READ)
        board, pieces, seen, move = (reader.get(k) for k in (api.BOARD, api.PIECES, api.OCCUPANCY, api.MOVE))
    assert board.found and abs(board.square_m - spec.board.square_m) < 0.002
    assert set(pieces.measured) == set(chess.PIECE_NAMES[1:]) and pieces.heights["king"] > pieces.heights["pawn"]
    assert seen.ok and seen.settled and seen.shows(moved)
    assert move.ok and move.move == "e2e4" and move.position == chess.STARTING_FEN


def test_heights_are_the_median_over_frames():
    from groundling.plugins.perception.chess.heights import HeightTable, median_heights

    tables = [HeightTable({chess.PAWN: h, chess.BISHOP: b}, 0.05, (chess.PAWN, chess.BISHOP)) for h, b in ((0.050, 0.072), (0.052, 0.069), (0.051, 0.068))]
    tables.append(HeightTable({chess.PAWN: 0.060}, 0.05, (chess.PAWN,)))
    table = median_heights(tables)
    assert table.height(chess.PAWN) == pytest.approx(0.0515) and table.height(chess.BISHOP) == pytest.approx(0.069)
    assert set(table.measured) == {chess.PAWN, chess.BISHOP} and table.height(chess.KING) == HeightTable.defaults(0.05).height(chess.KING)
