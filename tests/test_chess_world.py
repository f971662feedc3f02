"""Chess sets on the world side: specs, piece meshes, board geometry, and a set spawned in a running arm.

The fast tests check the specs (shipped and seeded variants, and one-line
errors for bad ones), the generated meshes (closed, the right size per
family, silhouettes that tell the types apart), the board-frame convention
and the object lists, and that a set stands in an in-process pybullet world.
The slow ones start ``groundling arm`` once and go through the bus as a
scenario would: spawn the opening position, let it settle, look at it with the
shoulder camera, slide the board, and pick up a piece.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
import typing
import uuid

import chess
import numpy as np
import pybullet
import pytest
from conftest import REPO, bus_pair, groundling_cmd

from groundling.camera import project
from groundling.plugins.actuators.simarm import chess_meshes, chess_sets, scene
from groundling.plugins.actuators.simarm.chess_sets import BOARD_TOP_Z, BoardPose, ChessSetSpec
from groundling.plugins.actuators.simarm.scene import ObjectSpec
from groundling.plugins.actuators.simarm.world import World, WorldRequest

SHIPPED = ("staunton", "lewis", "ball")
MM = 0.001


@pytest.fixture(autouse=True)
def _mesh_cache(tmp_path_factory, monkeypatch) -> None:
    """Meshes go to a throwaway cache, so the tests also cover writing them."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))


def obj_mesh(family: str, piece: str) -> chess_meshes.Mesh:
    """The mesh as pybullet reads it: from the OBJ file."""
    return chess_meshes.read_obj(chess_meshes.mesh_path(f"{family}/{piece}"))


# -- specs ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_sets_load_and_round_trip(name):
    spec = chess_sets.load_set(name)
    assert spec.name == name and spec.pieces.style == name
    assert ChessSetSpec.from_yaml(spec.to_yaml()) == spec
    assert chess_sets.load_set(REPO / "data" / "chess" / "sets" / f"{name}.yaml") == spec


def test_shipped_sets_differ_in_board_colours():
    boards = {(s.board.light_rgb, s.board.dark_rgb) for s in map(chess_sets.load_set, SHIPPED)}
    assert len(boards) == 3
    assert set(chess_sets.shipped_sets()) >= set(SHIPPED)


GOOD = {
    "name": "t",
    "board": {"square_m": 0.05, "light_rgb": [230, 210, 170], "dark_rgb": [140, 90, 60], "border_m": 0.02},
    "pieces": {"style": "staunton", "white_rgb": [235, 220, 190], "black_rgb": [40, 30, 25], "scale": 1.0},
}


def _with(path: str, value: typing.Any) -> dict:
    data = json.loads(json.dumps(GOOD))
    *parents, leaf = path.split(".")
    target = data
    for p in parents:
        target = target[p]
    if value is KeyError:
        del target[leaf]
    else:
        target[leaf] = value
    return data


@pytest.mark.parametrize(
    "path, value, words",
    [
        ("board.square_m", KeyError, "board.square_m is missing"),
        ("board.square_m", 0.5, "board.square_m"),
        ("board.square_m", "big", "board.square_m"),
        ("board.light_rgb", [300, 0, 0], "board.light_rgb"),
        ("board.dark_rgb", [1, 2], "board.dark_rgb"),
        ("board.dark_rgb", [225, 205, 170], "lighter"),
        ("board.colour", "red", "board.colour is not a field"),
        ("pieces.style", "wooden", "pieces.style"),
        ("pieces.scale", 5, "pieces.scale"),
        ("pieces.scale", 1.4, "too large"),
        ("pieces.black_rgb", True, "pieces.black_rgb"),
        ("pieces", [1, 2], "pieces must be a mapping"),
        ("name", "", "name"),
    ],
)
def test_bad_specs_fail_with_one_line_naming_the_field(path, value, words):
    with pytest.raises(ValueError) as info:
        ChessSetSpec.from_mapping(_with(path, value))
    assert words in str(info.value) and "\n" not in str(info.value)


def test_a_bad_file_is_named_in_the_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nboard: [1, 2\n")
    with pytest.raises(ValueError, match=r"bad\.yaml line \d+: not valid YAML"):
        chess_sets.load_set(bad)
    bad.write_text("name: x\nboard: {}\npieces: {}\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: board\.\w+ is missing"):
        chess_sets.load_set(bad)
    with pytest.raises(ValueError, match="no chess set 'nosuch'"):
        chess_sets.load_set("nosuch")
    bad.write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ValueError, match="not valid YAML"):  # safe_load: no code from a spec
        chess_sets.load_set(bad)


def _luminance(rgb):
    return (0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]) / 255


def test_variants_are_seeded_playable_and_new():
    variants = [chess_sets.variant(seed) for seed in range(12)]
    assert chess_sets.variant(3) == variants[3]
    assert len({(v.board.light_rgb, v.pieces.white_rgb) for v in variants}) == 12
    assert len({v.pieces.style for v in variants}) == 3
    for v in variants:
        assert 0.8 <= v.pieces.scale <= 1.2 and 0.042 <= v.board.square_m <= 0.06
        assert _luminance(v.board.light_rgb) - _luminance(v.board.dark_rgb) >= 0.3
        assert _luminance(v.pieces.white_rgb) - _luminance(v.pieces.black_rgb) >= 0.35
        chess_sets.check_pose(v, BoardPose())
        assert ChessSetSpec.from_yaml(v.to_yaml()) == v


def test_crowded_sets_are_seeded_crowded_and_named_on_the_command_line():
    sets = [chess_sets.crowded(seed) for seed in range(12)]
    assert chess_sets.load_set("crowded:3") == sets[3] != chess_sets.variant(3)
    assert chess_sets.load_set("variant:4") == chess_sets.variant(4)
    for c in sets:
        assert 0.042 <= c.board.square_m <= 0.05
        widest = max(chess_meshes.footprint_radius(c.pieces.style, t) for t in chess_meshes.PIECE_TYPES)
        # 1.1-1.2 times the size for a 50 mm square, unless the widest foot would then take more than 95 % of a square
        assert c.pieces.scale <= 1.2 and (c.pieces.scale >= 1.1 or 2 * widest * (c.pieces.scale + 0.002) > 0.95 * c.board.square_m)
        chess_sets.check_pose(c, BoardPose())
        assert ChessSetSpec.from_yaml(c.to_yaml()) == c


@pytest.mark.parametrize("name", ["crowded:x", "crowded:-1", "variant:", "crowded:12345678901"])
def test_a_bad_generated_set_name_is_refused_in_one_line(name):
    with pytest.raises(ValueError, match=r"takes a seed N of 0\.\.999999999") as refused:
        chess_sets.load_set(name)
    assert "\n" not in str(refused.value)


# -- meshes ---------------------------------------------------------------------------


TARGET_HEIGHTS_MM = {"king": 95, "queen": 85, "bishop": 70, "knight": 60, "rook": 55, "pawn": 48}


@pytest.mark.parametrize("family", chess_meshes.FAMILIES)
def test_meshes_are_closed_outward_and_written_deterministically(family):
    for piece in chess_meshes.PIECE_TYPES:
        mesh = obj_mesh(family, piece)
        assert chess_meshes.is_closed(mesh), f"{family}/{piece} has holes"
        assert chess_meshes.signed_volume(mesh) > 0, f"{family}/{piece} is inside out"
        assert abs(mesh.vertices[:, 2].min()) < 1e-6  # stands on z = 0
        assert chess_meshes.is_closed(chess_meshes.read_obj(chess_meshes.mesh_path(f"{family}/{piece}", collision=True)))
    chess_meshes.piece_mesh.cache_clear()  # generate afresh: the same bytes as the files
    for piece in chess_meshes.PIECE_TYPES:
        text = chess_meshes.to_obj(chess_meshes.piece_mesh(family, piece), f"{family}/{piece}")
        assert chess_meshes.mesh_path(f"{family}/{piece}").read_text() == text


def test_mesh_files_live_under_a_digest_of_the_generator(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = chess_meshes.mesh_path("ball/pawn")
    assert path.relative_to(tmp_path).parts[:3] == ("groundling", "chess_meshes", chess_meshes._digest())
    stale = tmp_path / "groundling" / "chess_meshes" / "0123456789ab" / "ball" / "pawn.obj"
    stale.parent.mkdir(parents=True)
    stale.write_text("v 0 0 0\n")
    assert chess_meshes.mesh_path("ball/pawn") == path  # an older generator's file is never read


def _width(mesh: chess_meshes.Mesh) -> float:
    lo, hi = mesh.bounds()
    return float(max(hi[0] - lo[0], hi[1] - lo[1]))


def test_staunton_pieces_have_real_proportions():
    for piece, height in TARGET_HEIGHTS_MM.items():
        assert obj_mesh("staunton", piece).height == pytest.approx(height * MM, abs=1.5 * MM)
    square = chess_meshes.SQUARE_M
    assert 0.7 <= 2 * chess_meshes.footprint_radius("staunton", "king") / square <= 0.8
    assert 0.5 <= 2 * chess_meshes.footprint_radius("staunton", "pawn") / square <= 0.6
    heights = [obj_mesh("staunton", p).height for p in ("king", "queen", "bishop", "knight", "rook", "pawn")]
    assert heights == sorted(heights, reverse=True)


def test_lewis_pieces_are_squat_wide_and_alike_in_height():
    staunton = {p: obj_mesh("staunton", p) for p in chess_meshes.PIECE_TYPES}
    lewis = {p: obj_mesh("lewis", p) for p in chess_meshes.PIECE_TYPES}
    for piece in chess_meshes.PIECE_TYPES:
        assert lewis[piece].height <= 65 * MM
        assert lewis[piece].height / _width(lewis[piece]) < staunton[piece].height / _width(staunton[piece])
    officers = [lewis[p].height for p in ("king", "queen", "rook", "bishop", "knight")]
    assert max(officers) / min(officers) < 1.25  # low contrast: the figures, not their heights, tell them apart
    assert lewis["pawn"].height < min(officers)


def test_ball_pieces_grow_with_rank():
    heights = [obj_mesh("ball", p).height for p in ("king", "queen", "bishop", "knight", "rook", "pawn")]
    assert heights == sorted(heights, reverse=True) and heights[0] < 0.095


BANDS = np.arange(0.0, 0.1001, 0.0025)


@pytest.mark.parametrize("family", chess_meshes.FAMILIES)
def test_every_type_has_its_own_silhouette(family):
    profiles = {p: chess_meshes.radius_profile(obj_mesh(family, p), BANDS) for p in chess_meshes.PIECE_TYPES}
    for i, a in enumerate(chess_meshes.PIECE_TYPES):
        for b in chess_meshes.PIECE_TYPES[i + 1 :]:
            difference = np.mean(np.abs(profiles[a] - profiles[b]))
            assert difference > 1.0 * MM, f"{family}: {a} and {b} have nearly the same silhouette ({difference * 1000:.2f} mm)"


@pytest.mark.parametrize("family", chess_meshes.FAMILIES)
def test_knights_are_not_round(family):
    v = obj_mesh(family, "knight").vertices
    upper = v[v[:, 2] > 0.5 * v[:, 2].max()]
    reach = {"+x": upper[:, 0].max(), "-x": -upper[:, 0].min(), "+y": upper[:, 1].max(), "-y": -upper[:, 1].min()}
    assert reach["+x"] - min(reach.values()) > 5 * MM, reach  # the head looks one way (+x)


def test_staunton_details_are_carved_in():
    queen = obj_mesh("staunton", "queen").vertices
    rim = queen[(queen[:, 2] > 0.0745) & (np.hypot(queen[:, 0], queen[:, 1]) > 0.0105)]
    assert np.ptp(rim[:, 2]) > 2 * MM  # the coronet's points
    rook = obj_mesh("staunton", "rook").vertices
    crown = rook[rook[:, 2] > 0.054]
    angles = np.degrees(np.arctan2(crown[:, 1], crown[:, 0])) % 60
    assert not np.any((angles > 22) & (angles < 38))  # gaps between the merlons


# -- object specs -----------------------------------------------------------------------


def test_object_spec_takes_meshes_and_refuses_bad_ones():
    spec = ObjectSpec("p", "mesh", [1.0], mesh="staunton/king")
    assert ObjectSpec.from_dict(spec.as_dict()) == spec
    assert ObjectSpec.from_dict({"id": "b", "shape": "box", "size": [0.1, 0.1, 0.1]}).mesh == ""
    cases: list[tuple[dict[str, typing.Any], str]] = [
        ({"size": [1.0], "mesh": "staunton/emperor"}, "mesh must be"),
        ({"size": [1.0, 2.0], "mesh": "ball/pawn"}, "1 size value"),
        ({"size": [1.0]}, "mesh must be"),
    ]
    for kwargs, words in cases:
        with pytest.raises(ValueError, match=words):
            ObjectSpec("p", "mesh", **kwargs)
    with pytest.raises(ValueError, match="only shape 'mesh'"):
        ObjectSpec("b", "box", [0.1, 0.1, 0.1], mesh="ball/pawn")


# -- board geometry ------------------------------------------------------------------------


def test_board_frame_convention():
    spec = chess_sets.load_set("staunton")
    pose = BoardPose()
    a1, h1, a8, e4 = (chess_sets.square_centre(spec, pose, s) for s in ("a1", "h1", "a8", "e4"))
    assert a1[0] < a8[0] and a1[1] > h1[1]  # rank 1 nearest the robot, file a on its left (+y)
    assert a1[2] == pytest.approx(BOARD_TOP_Z)
    assert np.linalg.norm(a1[:2] - h1[:2]) == pytest.approx(7 * spec.board.square_m)
    assert e4[:2] == pytest.approx([0.5 - 0.5 * spec.board.square_m, -0.5 * spec.board.square_m])
    turned = BoardPose(0.5, 0.0, math.pi / 2)  # a quarter turn left: rank 1 now on the robot's right
    assert chess_sets.square_centre(spec, turned, "a1")[:2] == pytest.approx([0.5 - 3.5 * 0.05, -3.5 * 0.05])
    R = turned.rotation()
    assert pytest.approx(np.eye(3)) == R @ R.T and np.linalg.det(R) == pytest.approx(1.0)
    points = np.random.default_rng(0).normal(size=(5, 3))
    assert turned.to_board(turned.to_base(points)) == pytest.approx(points)
    assert pose.matrix()[:3, :3] @ [1, 0, 0] == pytest.approx([0, -1, 0])


def test_board_objects_are_a_frame_and_64_alternating_tiles():
    spec = chess_sets.load_set("lewis")
    objects = chess_sets.board_objects(spec, BoardPose(0.48, 0.03, 0.2))
    ids = [o.id for o in objects]
    assert ids[0] == "board" and len(ids) == 65 == len(set(ids)) and "sq_e4" in ids
    assert all(o.mass == 0 for o in objects)
    tiles = {o.id: o for o in objects[1:]}
    dark, light = [c / 255 for c in spec.board.dark_rgb] + [1.0], [c / 255 for c in spec.board.light_rgb] + [1.0]
    assert tiles["sq_a1"].rgba == dark and tiles["sq_h1"].rgba == light and tiles["sq_e4"].rgba == light and tiles["sq_d4"].rgba == dark
    assert tiles["sq_c6"].position[2] + tiles["sq_c6"].size[2] / 2 == pytest.approx(BOARD_TOP_Z)


def test_poses_off_the_table_or_into_the_robot_are_refused():
    spec = chess_sets.load_set("staunton")
    chess_sets.check_pose(spec, BoardPose())
    for pose in (BoardPose(0.85, 0.0), BoardPose(0.5, 0.45), BoardPose(0.25, 0.0)):
        with pytest.raises(ValueError):
            chess_sets.board_objects(spec, pose)
    for seed in range(5):
        chess_sets.check_pose(spec, chess_sets.random_pose(spec, seed))


def test_pieces_of_a_fen():
    spec = chess_sets.load_set("ball")
    pose = BoardPose(0.5, 0.0, 0.3)
    pieces = chess_sets.piece_objects(spec, pose, chess.STARTING_FEN)
    ids = {o.id for o in pieces}
    assert len(pieces) == 32 and {"piece_e1_K", "piece_d8_q", "piece_g1_N", "piece_h7_p"} <= ids
    assert [o.as_dict() for o in chess_sets.piece_objects(spec, pose, chess.STARTING_BOARD_FEN)] == [o.as_dict() for o in pieces]
    king = next(o for o in pieces if o.id == "piece_e1_K")
    assert king.shape == "mesh" and king.mesh == "ball/king" and king.size == [spec.pieces.scale]
    assert king.position == pytest.approx(list(chess_sets.square_centre(spec, pose, "e1")))
    assert all(0.01 <= o.mass <= 0.05 and o.friction == pytest.approx(0.8) for o in pieces)
    assert chess_sets.piece_height(spec, "K") == chess_sets.piece_height(spec, chess.KING) == pytest.approx(0.086 * spec.pieces.scale)
    assert chess_sets.parse_piece_id("piece_e1_K") == ("e1", "K")
    with pytest.raises(ValueError, match="bad FEN"):
        chess_sets.piece_objects(spec, pose, "rnbqkbnr/pppppppp/8/8")
    shaken = chess_sets.piece_objects(spec, pose, chess.STARTING_FEN, jitter_m=0.004, seed=1)
    offsets = [np.linalg.norm(np.subtract(a.position, b.position)) for a, b in zip(shaken, pieces)]
    assert 0 < max(offsets) <= 0.004 * math.sqrt(2) + 1e-9


def test_the_hand_covers_about_two_by_three_squares_above_the_board():
    spec = chess_sets.load_set("staunton")
    pose = BoardPose(0.5, 0.0, 0.0)
    hand = chess_sets.hand_objects(spec, pose, "e4")
    assert all(o.id.startswith("hand_") and o.mass == 0 for o in hand)
    local = pose.to_board(np.array([o.position for o in hand if o.id != "hand_forearm"])) - chess_sets.square_in_board(spec, "e4")
    s = spec.board.square_m
    width, length = np.ptp(local[:, 0]) / s, np.ptp(local[:, 1]) / s
    assert 1.3 <= width <= 3.0 and 2.0 <= length <= 3.5
    assert local[:, 2].min() > chess_sets.piece_height(spec, "K") + 0.01  # above the tallest piece


# -- standing in a world ----------------------------------------------------------------------


def _upright_on_squares(spec: ChessSetSpec, pose: BoardPose, listing: list[dict]) -> list[str]:
    """Ids of the pieces that are not standing upright on the square their id names, within 3 mm."""
    wrong = []
    for o in listing:
        if not o["id"].startswith("piece_"):
            continue
        square, _ = chess_sets.parse_piece_id(o["id"])
        up = np.asarray(pybullet.getMatrixFromQuaternion(o["orientation"])).reshape(3, 3)[:, 2]
        where = chess_sets.square_centre(spec, pose, square)
        if up[2] < 0.995 or np.linalg.norm(np.subtract(o["position"][:2], where[:2])) > 0.003 or abs(o["position"][2] - where[2]) > 0.003:
            wrong.append(o["id"])
    return wrong


@pytest.mark.parametrize("name", SHIPPED)
def test_a_set_stands_in_an_in_process_world(name):
    spec = chess_sets.load_set(name)
    pose = BoardPose(0.5, 0.02, -0.15)
    client = scene.connect()
    try:
        scene.build_static(client)
        world = World(client)
        reply = world.handle(
            WorldRequest(
                "spawn", objects=[o.as_dict() for o in chess_sets.board_objects(spec, pose) + chess_sets.piece_objects(spec, pose, chess.STARTING_FEN)]
            )
        )
        assert reply.ok, reply.error
        for _ in range(240):
            pybullet.stepSimulation(physicsClientId=client)
        listing = world.snapshot()
        assert len([o for o in listing if o["id"].startswith("piece_")]) == 32
        assert _upright_on_squares(spec, pose, listing) == []
    finally:
        pybullet.disconnect(client)


# -- through a running `groundling arm` -------------------------------------------------------------


class Rig(typing.NamedTuple):
    arm: typing.Any
    world: typing.Any
    bus: typing.Any

    def sim_time(self) -> float:
        from groundling.bus.codec import decode
        from groundling.plugins.actuators.simarm.driver import STATUS_KEY, ArmStatus

        return decode(self.bus.query(STATUS_KEY, timeout=5, wait_for_answer=5)[0][1], ArmStatus).sim_time

    def settle(self, seconds: float = 1.0) -> None:
        start = self.sim_time()
        deadline = time.monotonic() + 30
        while self.sim_time() - start < seconds:
            assert time.monotonic() < deadline, "the simulation is not advancing"
            time.sleep(0.1)


@pytest.fixture(scope="module")
def rig(tmp_path_factory) -> typing.Iterator[Rig]:
    """`groundling arm` in a subprocess (frames only on request), and a client bus connected to it."""
    from groundling.bus.session import Bus
    from groundling.plugins.actuators.simarm.world import WorldClient
    from groundling.robot.client import Arm

    folder = tmp_path_factory.mktemp("chess-arm")
    server, client = bus_pair()
    robot = f"chess-{uuid.uuid4().hex[:8]}"
    config = {"robot": robot, "bus": vars(server), "plugins": {"simarm": {"shoulder": {"rate_hz": 0}, "seed": 5, "realtime": True}}}
    (folder / "arm.yaml").write_text(json.dumps(config))
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path_factory.getbasetemp() / "xdg-cache")}
    process = subprocess.Popen(
        groundling_cmd("arm", "--config", str(folder / "arm.yaml")), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env
    )
    bus = Bus(client, robot).open()
    arm = Arm(bus)
    try:
        arm.state(timeout=30)
        yield Rig(arm, WorldClient(bus, timeout=15), bus)
    finally:
        arm.close()
        bus.close()
        process.terminate()
        _, err = process.communicate(timeout=20)
        assert process.returncode == 0, err


@pytest.mark.slow
def test_the_opening_position_stands_on_its_squares(rig):
    spec = chess_sets.load_set("staunton")
    pose = BoardPose()
    spawned = chess_sets.spawn_set(rig.world, spec, chess.STARTING_FEN, pose)
    assert len(spawned) == 65 + 32
    rig.settle(1.0)
    listing = rig.world.list()
    assert len([o for o in listing if o["id"].startswith("piece_")]) == 32
    assert _upright_on_squares(spec, pose, listing) == []


@pytest.mark.slow
def test_the_shoulder_camera_sees_the_board(rig):
    spec = chess_sets.load_set("staunton")
    pose = BoardPose()
    chess_sets.spawn_set(rig.world, spec, chess.STARTING_FEN, pose)
    assert rig.arm.tuck(timeout=30)
    frame = rig.arm.request_frame("shoulder")
    intr, T = frame.intrinsics, frame.T_base_camera

    def colour_at(point: np.ndarray) -> np.ndarray:
        u, v = np.round(project(point, intr, T)[0]).astype(int)
        return frame.rgb[v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3).mean(axis=0)

    table = colour_at(np.array([0.15, 0.45, 0.0]))
    assert np.abs(table / 255 - scene.TABLE_RGBA[:3]).max() < 0.2  # that is the table, lit
    empty = [chess.square_name(s) for s in chess.SQUARES if 2 <= chess.square_rank(s) <= 5]
    light = [colour_at(chess_sets.square_centre(spec, pose, s)) for s in empty if (chess.parse_square(s) % 8 + chess.parse_square(s) // 8) % 2]
    dark = [colour_at(chess_sets.square_centre(spec, pose, s)) for s in empty if not (chess.parse_square(s) % 8 + chess.parse_square(s) // 8) % 2]
    assert min(np.mean(c) for c in light) > max(np.mean(c) for c in dark) + 30  # a checkerboard ...
    assert np.abs(np.mean(light, axis=0) - table).max() > 40  # ... that is not the table
    white_king, black_king = (colour_at(chess_sets.square_centre(spec, pose, s) + [0, 0, 0.08]) for s in ("e1", "e8"))
    assert np.mean(white_king) > np.mean(black_king) + 60


@pytest.mark.slow
def test_the_board_slides_with_its_pieces(rig):
    spec = chess_sets.load_set("lewis")
    start = BoardPose()
    chess_sets.spawn_set(rig.world, spec, "r3k2r/8/8/8/3Q4/8/8/R3K2R w KQkq - 0 1", start)
    rig.settle(0.5)
    moved = BoardPose(0.47, 0.04, 0.25)
    was = chess_sets.set_board_pose(rig.world, spec, moved)
    assert (was.x, was.y, was.yaw) == pytest.approx((start.x, start.y, start.yaw), abs=1e-6)
    rig.settle(0.5)
    listing = rig.world.list()
    assert _upright_on_squares(spec, moved, listing) == []
    tile = next(o for o in listing if o["id"] == "sq_d4")
    assert tile["position"][:2] == pytest.approx(list(chess_sets.square_centre(spec, moved, "d4")[:2]), abs=1e-6)
    chess_sets.set_board_pose(rig.world, spec, start, placement="4k3/8/8/8/8/8/8/4K3")
    assert sorted(o["id"] for o in rig.world.list() if o["id"].startswith("piece_")) == ["piece_e1_K", "piece_e8_k"]


@pytest.mark.slow
def test_a_settled_pawn_can_be_picked_up(rig):
    spec = chess_sets.load_set("staunton")
    pose = BoardPose()
    chess_sets.spawn_set(rig.world, spec, "4k3/8/8/8/4P3/8/8/4K3 w - - 0 1", pose)
    rig.settle(2.5)  # long enough for the pieces to fall asleep: the gripper must wake them
    grasp = chess_sets.square_centre(spec, pose, "e4") + [0, 0, chess_sets.piece_height(spec, "pawn") - 0.02]  # at the collar
    arm = rig.arm
    assert arm.open_gripper()
    assert arm.approach(grasp, yaw=0.0, timeout=30)
    assert arm.close_gripper()
    assert arm.state().holding
    assert arm.retreat(0.12)
    time.sleep(0.3)
    pawn = next(o for o in rig.world.list() if o["id"] == "piece_e4_P")
    assert pawn["position"][2] > BOARD_TOP_Z + 0.08
    assert arm.open_gripper()
