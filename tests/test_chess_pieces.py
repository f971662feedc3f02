"""Piece recognition from palm views: features, the square detector, the classifiers, model files, and (slow) the robot's own data."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile

import chess
import cv2
import numpy as np
import pytest

from groundling.bus.sensors import RGBDFrame
from groundling.camera import Intrinsics
from groundling.plugins.perception.chess import pieces as P
from groundling.plugins.perception.chess.palm_views import BoardGeometry, PalmCamera, PalmView, load_views, save_views, square_window

PPS = 64
SIZE = 128
LIGHT, DARK = (232, 212, 176), (140, 92, 58)
WHITE, BLACK = (236, 226, 205), (40, 32, 28)


# -- synthetic views ------------------------------------------------------------------------


def checker(
    size: int = SIZE, pps: float = PPS, *, dx: float = 0.0, dy: float = 0.0, angle_deg: float = 0.0, light_centre: bool = False, light=LIGHT, dark=DARK
) -> np.ndarray:
    """An RGB board around a square whose centre is (dx, dy) px off the middle, turned anticlockwise on screen by angle_deg (anti-aliased)."""
    ss = 4
    c = (size - 1) / 2.0
    offsets = (np.arange(ss) + 0.5) / ss - 0.5
    coords = (np.arange(size)[:, None] + offsets[None, :]).ravel()
    X, Y = np.meshgrid(coords - c - dx, coords - c - dy)
    t = math.radians(angle_deg)
    u = (math.cos(t) * X - math.sin(t) * Y) / pps + 0.5
    v = (math.sin(t) * X + math.cos(t) * Y) / pps + 0.5
    parity = (np.floor(u) + np.floor(v)) % 2  # 0 on the middle square
    share = parity.reshape(size, ss, size, ss).mean(axis=(1, 3))[..., None]  # 1 where the square is not the middle one's colour
    centre, other = (np.array(light), np.array(dark)) if light_centre else (np.array(dark), np.array(light))
    return np.clip(centre * (1 - share) + other * share, 0, 255).astype(np.uint8)


SHAPES = ("k", "q", "r", "b", "n", "p")


def draw_piece(image: np.ndarray, letter: str, rng: np.random.Generator, *, offset: float = 4.0) -> np.ndarray:
    """A made-up top view of a piece: a foot disc sized by type and a mark on top that tells the type, turned at random."""
    out = image.copy()
    colour = np.array(WHITE if letter.isupper() else BLACK, dtype=float)
    shade = tuple(int(c) for c in np.clip(colour * 0.7 if letter.isupper() else colour + 70, 0, 255))  # marks show on either colour
    tone = tuple(int(c) for c in np.clip(colour * 1.1 + 20, 0, 255))
    c = np.array([(SIZE - 1) / 2.0] * 2) + rng.uniform(-offset, offset, 2)
    turn = rng.uniform(0, 2 * math.pi)
    kind = letter.lower()
    radius = {"k": 24, "q": 22, "r": 21, "b": 19, "n": 20, "p": 16}[kind]
    centre = tuple(round(v) for v in c)
    cv2.circle(out, centre, radius, tuple(int(v) for v in colour), -1, cv2.LINE_AA)
    cv2.circle(out, centre, radius, shade, 2, cv2.LINE_AA)

    def at(r: float, a: float) -> tuple[int, int]:
        return round(c[0] + r * math.cos(turn + a)), round(c[1] + r * math.sin(turn + a))

    if kind == "k":  # a cross
        cv2.line(out, at(12, 0), at(12, math.pi), shade, 4, cv2.LINE_AA)
        cv2.line(out, at(12, math.pi / 2), at(12, -math.pi / 2), shade, 4, cv2.LINE_AA)
    elif kind == "q":  # a crown of points
        for k in range(8):
            cv2.circle(out, at(13, k * math.pi / 4), 3, shade, -1, cv2.LINE_AA)
    elif kind == "r":  # a flat square top
        box = np.array([at(11 * math.sqrt(2), math.pi / 4 + k * math.pi / 2) for k in range(4)], dtype=np.int32)
        cv2.fillPoly(out, [box], shade, cv2.LINE_AA)
    elif kind == "b":  # a mitre with a slit
        cv2.circle(out, centre, 9, tone, -1, cv2.LINE_AA)
        cv2.line(out, at(9, 0.3), at(9, math.pi + 0.3), shade, 2, cv2.LINE_AA)
    elif kind == "n":  # a long head
        cv2.ellipse(out, (centre, (34, 12), math.degrees(turn)), shade, -1, cv2.LINE_AA)
    else:  # a ball
        cv2.circle(out, centre, 8, shade, 2, cv2.LINE_AA)
    return out


def synthetic_views(count: int, seed: int) -> tuple[list[PalmView], list[str]]:
    """Views of random pieces (and empty squares), each on a light or dark square, a little off centre."""
    rng = np.random.default_rng(seed)
    letters = [*SHAPES, *(s.upper() for s in SHAPES), P.EMPTY, P.EMPTY]
    views, labels = [], []
    for k in range(count):
        label = letters[k % len(letters)]
        light = bool(rng.integers(2))
        board = checker(dx=rng.uniform(-2, 2), dy=rng.uniform(-2, 2), angle_deg=rng.uniform(-1.5, 1.5), light_centre=light)
        image = board if label == P.EMPTY else draw_piece(board, label, rng)
        noise = rng.normal(0, 2.0, image.shape)
        views.append(PalmView(int(rng.integers(64)), np.clip(image + noise, 0, 255).astype(np.uint8), PPS, light))
        labels.append(label)
    return views, labels


@pytest.fixture(scope="module")
def trained() -> tuple[P.PieceRecognizer, list[PalmView], list[str]]:
    views, labels = synthetic_views(168, seed=1)
    model = P.PieceRecognizer(words=16, C=10.0, augment="mirror").fit(views, labels)
    test_views, test_labels = synthetic_views(56, seed=2)
    return model, test_views, test_labels


# -- features ------------------------------------------------------------------------------


def test_orientation_channels_put_an_edge_in_its_bin():
    image = np.zeros((32, 32), np.float32)
    image[:, 16:] = 1.0  # a vertical edge: the gradient points along +x (0 deg)
    unsigned = P.orientation_channels(image, 9)
    assert unsigned.shape == (32, 32, 9)
    assert unsigned[:, 15:17].sum(axis=(0, 1)).argmax() == 0
    signed = P.orientation_channels(1.0 - image, 8, signed=True)  # the gradient now points along -x (180 deg)
    assert signed[:, 15:17].sum(axis=(0, 1)).argmax() == 4
    assert np.allclose(unsigned.sum(axis=2)[:, 15:17], 1.0, atol=1e-5)  # the magnitude is shared out, not lost


def test_hog_has_the_block_layout_and_l2_hys_norms():
    image = P.grey(checker())
    vector = P.hog(image, cell=8, block=2, bins=9)
    cells = SIZE // 8
    assert vector.shape == ((cells - 1) ** 2 * 4 * 9,)
    blocks = vector.reshape(-1, 36)
    norms = np.linalg.norm(blocks, axis=1)
    assert np.all(norms <= 1.0 + 1e-4) and np.any(norms > 0.9)
    assert vector.min() >= 0.0


def test_dense_descriptors_grid_and_flat_patches():
    descriptors, centres = P.dense_descriptors(P.grey(checker()), cell=4, grid=4, bins=8)
    n = SIZE // 4 - 4 + 1
    assert descriptors.shape == (n * n, 128) and centres.shape == (n * n, 2)
    assert centres.min() == 8 and centres.max() == SIZE - 8
    flat, _ = P.dense_descriptors(np.full((32, 32), 0.5, np.float32))
    assert not np.any(flat)


def test_colour_features_tell_a_dark_core_from_a_light_one():
    dark = P.colour_features(checker(light_centre=False), PPS)
    light = P.colour_features(checker(light_centre=True), PPS)
    assert dark.shape == light.shape and not np.allclose(dark, light)


# -- the square detector ------------------------------------------------------------------


@pytest.mark.parametrize("dx, dy, angle", [(0.0, 0.0, 0.0), (6.3, -4.2, 0.0), (-11.5, 8.75, 2.0), (3.2, 12.4, -3.5)])
def test_square_detector_finds_the_square_to_subpixel(dx, dy, angle):
    view = PalmView(0, checker(dx=dx, dy=dy, angle_deg=angle), PPS, False)
    found = P.SquareDetector().detect(view)
    assert found.dx == pytest.approx(dx, abs=0.3) and found.dy == pytest.approx(dy, abs=0.3)
    assert found.angle_deg == pytest.approx(angle, abs=1.5)
    assert found.score > 0.8
    # aligning on the detection gives back the centred board
    aligned = P.SquareDetector.align(view, found)
    ideal = checker(angle_deg=angle - found.angle_deg)
    middle = slice(24, SIZE - 24)
    assert np.abs(aligned[middle, middle].astype(float) - ideal[middle, middle]).mean() < 6.0


def test_square_detector_learns_a_template_and_still_finds_squares_under_pieces():
    views, _labels = synthetic_views(40, seed=5)
    detector = P.SquareDetector().fit(views)
    assert detector.template_ is not None and detector.template_.shape == (81, 81, 9)
    rng = np.random.default_rng(9)
    errors = []
    for k in range(12):
        dx, dy = rng.uniform(-10, 10, 2)
        board = checker(dx=dx, dy=dy, light_centre=bool(k % 2))
        view = PalmView(0, draw_piece(board, "QkBnRp"[k % 6], rng, offset=0.0) if k % 3 else board, PPS, bool(k % 2))
        found = detector.detect(view)
        errors.append(math.hypot(found.dx - dx, found.dy - dy))
    assert np.median(errors) < 1.0 and max(errors) < 3.0


# -- classifiers ---------------------------------------------------------------------------


def test_linear_model_matches_scikit_learn():
    from sklearn.svm import LinearSVC

    rng = np.random.default_rng(0)
    X = rng.normal(size=(90, 5))
    y = np.array(["a", "b", "c"])[np.argmax(X[:, :3], axis=1)]
    model = P.LinearModel(C=1.0, standardise=False).fit(X, y)
    reference = LinearSVC(C=1.0, class_weight="balanced", max_iter=5000).fit(X, y)
    assert np.allclose(model.decision_function(X), reference.decision_function(X), atol=1e-4)
    assert model.score(X, y) == pytest.approx(reference.score(X, y))
    binary = P.LinearModel(C=1.0).fit(X, y == "a")
    assert binary.decision_function(X).shape == (90, 2) and (binary.predict(X) == (y == "a").astype(str)).mean() > 0.8
    with pytest.raises(ValueError, match="two classes"):
        P.LinearModel().fit(X, ["a"] * 90)


@pytest.mark.parametrize("encoding", ["vlad", "bow"])
def test_visual_words_pool_into_a_fixed_length_vector(encoding):
    rng = np.random.default_rng(0)
    descriptors = rng.random((500, 128)).astype(np.float32)
    words = P.BagOfWords(8, (1, 2), encoding=encoding).fit(descriptors)
    centres = rng.uniform(0, 100, (60, 2)).astype(np.float32)
    vector = words.encode(descriptors[:60], centres, 100.0)
    assert vector.shape == (words.dimension,) == ((8 * 128 if encoding == "vlad" else 8) * 5,)
    assert np.linalg.norm(vector[: vector.size // 5]) == pytest.approx(1.0, abs=1e-3)  # the whole-view region is unit length


def test_the_hierarchy_recognises_held_out_synthetic_pieces(trained):
    model, views, labels = trained
    predicted = model.predict(views)
    pieces = [i for i, label in enumerate(labels) if label]
    assert all((predicted[i] == P.EMPTY) == (labels[i] == P.EMPTY) for i in range(len(labels)))
    assert all(predicted[i].isupper() == labels[i].isupper() for i in pieces)
    assert np.mean([predicted[i] == labels[i] for i in pieces]) >= 0.9
    answer = model.recognise(views[0])
    assert answer.label == predicted[0] and answer.occupied == (answer.label != P.EMPTY)


def test_fit_refuses_unusable_training_data():
    views, labels = synthetic_views(14, seed=3)
    with pytest.raises(ValueError, match="as many labels"):
        P.PieceRecognizer().fit(views, labels[:-1])
    with pytest.raises(ValueError, match="not a piece label"):
        P.PieceRecognizer().fit(views, ["x"] * len(views))
    with pytest.raises(ValueError, match="empty squares and pieces"):
        P.PieceRecognizer().fit(views, ["K"] * len(views))
    with pytest.raises(ValueError, match="not trained"):
        P.PieceRecognizer().predict(views)
    with pytest.raises(ValueError, match="augment"):
        P.PieceRecognizer(augment="sideways").fit(views, labels)  # parameters are checked in fit, as scikit-learn does


def test_the_recogniser_follows_the_scikit_learn_estimator_contract(trained):
    from sklearn.base import clone

    model, views, labels = trained
    params = model.get_params()
    assert (
        params["words"] == 16
        and params["augment"] == "mirror"
        and set(params) == {"words", "levels", "encoding", "type_squares", "C", "occupancy_C", "colour_C", "augment", "detect", "seed"}
    )
    fresh = clone(model)
    assert fresh.get_params() == params and repr(fresh).endswith("<untrained>") and not hasattr(fresh, "types_")
    assert model.score(views, labels) == pytest.approx(np.mean(model.predict(views) == np.array(labels)))
    assert set(model.classes_) >= {P.EMPTY, "K", "k"} and model.fit_steps(len(views)) == 6


# -- model files ----------------------------------------------------------------------------


def test_save_and_load_give_the_same_answers(trained, tmp_path):
    model, views, _ = trained
    path = tmp_path / "pieces.npz"
    model.save(path)
    with np.load(path, allow_pickle=False) as data:  # plain arrays only: loads without pickle
        header = json.loads(data["header"].tobytes())
    assert header["format"] == P.MODEL_FORMAT and header["version"] == P.MODEL_VERSION
    again = P.PieceRecognizer.load(path)
    assert again.predict(views).tolist() == model.predict(views).tolist()
    assert repr(again).endswith("<trained>")


def _rewrite(source, target, change):
    with np.load(source, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    with open(target, "wb") as f:
        np.savez(f, **arrays)


def test_load_refuses_bad_files_with_one_line(trained, tmp_path):
    model, _, _ = trained
    good = tmp_path / "good.npz"
    model.save(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a model at all")
    newer = tmp_path / "newer.npz"

    def bump(arrays):
        header = json.loads(arrays["header"].tobytes())
        header["version"] = P.MODEL_VERSION + 1
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)

    _rewrite(good, newer, bump)
    missing_array = tmp_path / "missing.npz"
    _rewrite(good, missing_array, lambda a: a.pop("colour.coef"))
    bad_shape = tmp_path / "shape.npz"
    _rewrite(good, bad_shape, lambda a: a.update({"occupancy.mean": a["occupancy.mean"][:-3]}))
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, header=np.array([{"format": P.MODEL_FORMAT}], dtype=object))
    for path, words in [
        (truncated, "not a usable"),
        (garbage, "not a usable"),
        (newer, "version"),
        (missing_array, "colour.coef"),
        (bad_shape, "shapes"),
        (foreign, "header"),
        (pickled, "not a usable"),
        (tmp_path / "absent.npz", "no such"),
    ]:
        with pytest.raises(ValueError) as info:
            P.PieceRecognizer.load(path)
        message = str(info.value)
        assert "\n" not in message and words in message and str(path) in message
    assert zipfile.is_zipfile(good)


# -- evaluation helpers ---------------------------------------------------------------------


def test_confusion_matrix_and_its_plot(tmp_path):
    labels = [*P.PIECE_TYPES, "empty"]
    truth = ["king", "king", "pawn", "empty", "queen"]
    guess = ["king", "queen", "pawn", "empty", "queen"]
    matrix = P.confusion_matrix(truth, guess, labels)
    assert matrix.sum() == 5 and matrix[0, 0] == 1 and matrix[0, 1] == 1 and np.trace(matrix) == 4
    with pytest.raises(ValueError, match="not one of"):
        P.confusion_matrix(["dragon"], ["king"], labels)
    path = tmp_path / "confusion.png"
    P.plot_confusion(matrix, labels, path, title="test")
    image = cv2.imread(str(path))
    assert image is not None and image.shape[0] > 7 * 64 and image.shape[1] > 7 * 64
    with pytest.raises(ValueError, match="7 x 7"):
        P.plot_confusion(matrix[:3], labels, path)
    assert P.type_of("N") == "knight" and P.type_of("") == "empty"


# -- palm views -----------------------------------------------------------------------------


def _board_texture_frame(board: BoardGeometry, camera_xyz, yaw: float, width: int = 320, height: int = 240) -> RGBDFrame:
    """A frame of a camera looking straight down at a board whose squares are coloured by (file, rank)."""
    intr = Intrinsics.from_fov(width, height, 70.0)
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    x = np.array([c, s, 0.0])
    z = np.array([0.0, 0.0, -1.0])
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, camera_xyz
    v, u = np.mgrid[0:height, 0:width]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, float)], axis=-1) @ T[:3, :3].T
    t = (board.T_base_board[2, 3] - T[2, 3]) / rays[..., 2]
    points = T[:3, 3] + rays * t[..., None]
    local = (points - board.T_base_board[:3, 3]) @ board.T_base_board[:3, :3]
    f = np.floor(local[..., 0] / board.square_m + 4)
    r = np.floor(local[..., 1] / board.square_m + 4)
    inside = (f >= 0) & (f < 8) & (r >= 0) & (r < 8)
    rgb = np.where(inside[..., None], np.stack([f * 30 + 10, r * 30 + 10, np.full_like(f, 128)], axis=-1), 0).astype(np.uint8)
    return RGBDFrame(0.0, "palm", width, height, intr.fx, intr.fy, intr.cx, intr.cy, T.ravel().tolist(), rgb)


@pytest.mark.parametrize("yaw", [0.0, 0.4])
def test_square_window_is_board_aligned_and_centred(yaw):
    board = BoardGeometry.from_xy_yaw(0.5, 0.02, yaw, 0.05, 0.014)
    square = chess.parse_square("e4")
    centre = board.square_centre(square)
    frame = _board_texture_frame(board, centre + [0.01, -0.005, 0.22], yaw - math.pi / 2 + 0.1)
    view = square_window(frame, board, "e4", px_per_square=PPS)
    assert view.image.shape == (SIZE, SIZE, 3) and view.name == "e4" and view.light  # e4 is a light square
    file_, rank = chess.square_file(square), chess.square_rank(square)

    def colour_at(dx_squares: float, dy_squares: float) -> tuple[int, int]:
        px = view.image[int((SIZE - 1) / 2 - dy_squares * PPS), int((SIZE - 1) / 2 + dx_squares * PPS)]
        return (int(px[0]) - 10) // 30, (int(px[1]) - 10) // 30

    assert colour_at(0, 0) == (file_, rank)
    assert colour_at(0.8, 0) == (file_ + 1, rank)  # right: towards the h file
    assert colour_at(0, 0.8) == (file_, rank + 1)  # up: towards rank 8
    assert colour_at(-0.8, -0.8) == (file_ - 1, rank - 1)
    # the square's own edges sit half a square from the middle
    row = view.image[SIZE // 2, :, 0].astype(int)
    edges = np.nonzero(np.diff(row))[0]
    assert any(abs(e - (SIZE / 2 - PPS / 2)) <= 1.5 for e in edges) and any(abs(e - (SIZE / 2 + PPS / 2)) <= 1.5 for e in edges)


def test_board_geometry_agrees_with_the_world_sides_convention():
    from groundling.plugins.actuators.simarm import chess_sets

    spec = chess_sets.load_set("staunton")
    pose = chess_sets.BoardPose(0.52, -0.03, 0.3)
    geometry = BoardGeometry.from_xy_yaw(pose.x, pose.y, pose.yaw, spec.board.square_m, chess_sets.BOARD_TOP_Z)
    assert np.allclose(geometry.T_base_board, pose.matrix())
    for square in ("a1", "h1", "e4", "h8"):
        assert np.allclose(geometry.square_centre(square), chess_sets.square_centre(spec, pose, square))
    assert BoardGeometry.of(geometry) is geometry


def test_palm_camera_puts_the_camera_straight_above_the_square():
    from groundling.robot.kinematics import PANDA, forward, inverse
    from groundling.robot.transforms import quaternion_to_matrix

    class NoArm:
        model = PANDA

    mount = np.eye(4)
    mount[:3, 3] = [0.05, 0.0, -0.065]  # the palm camera 5 cm off the tool axis, 6.5 cm behind the grasp point
    board = BoardGeometry.from_xy_yaw(0.5, 0.0, 0.2, 0.05, 0.014)
    for offset in (0.0, 1.0):
        camera = PalmCamera(NoArm(), height_m=0.22, offset_squares=offset, T_grasp_camera=mount)  # type: ignore[arg-type]
        for square in ("a1", "h8", "e4"):
            position, quaternion = camera.grasp_pose_for(board, square)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = quaternion_to_matrix(quaternion), position
            at = (T @ mount)[:3, 3]
            expected = board.square_centre(square) + [0, 0, 0.22] - board.T_base_board[:3, 1] * offset * 0.05
            assert np.allclose(at, expected, atol=1e-9)
            assert np.allclose(T[:3, 2], [0, 0, -1]) and np.allclose(T[:3, 0], board.T_base_board[:3, 0])  # down, image x along the files
            q = inverse(PANDA, position, quaternion)  # reachable
            assert np.allclose(forward(PANDA, q)[:3, 3], position, atol=1e-3)


def test_palm_camera_turns_half_round_when_the_wrist_cannot_reach():
    from groundling.robot.kinematics import IKError

    class PickyArm:
        def __init__(self):
            self.moves = []

        def solve(self, position, quaternion):
            if quaternion[1] < 0:  # the unflipped heading (yaw -pi/2 for a board at yaw 0) is "out of reach"
                raise IKError("joint 7 at its limit")
            return np.zeros(7)

        def move_pose(self, position, quaternion, **kwargs):
            self.moves.append(np.asarray(quaternion))
            return True

    arm = PickyArm()
    camera = PalmCamera(arm, T_grasp_camera=np.eye(4))  # type: ignore[arg-type]
    board = BoardGeometry.from_xy_yaw(0.5, 0.0, 0.0, 0.05, 0.014)
    camera._move_over(board, "e4")
    assert len(arm.moves) == 1 and np.allclose(arm.moves[0], camera.grasp_pose_for(board, "e4", flip=True)[1])


def test_views_round_trip_through_a_file(tmp_path):
    views, labels = synthetic_views(5, seed=4)
    save_views(tmp_path / "views.npz", views, labels)
    again, again_labels = load_views(tmp_path / "views.npz")
    assert again_labels == labels and all(np.array_equal(a.image, b.image) and a.square == b.square for a, b in zip(again, views))
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(ValueError, match="not a file of palm views"):
        load_views(tmp_path / "bad.npz")


def test_perception_modules_never_import_the_simulator():
    code = (
        "import sys; import groundling.plugins.perception.chess.pieces, groundling.plugins.perception.chess.palm_views; "
        "bad = [m for m in sys.modules if m == 'pybullet' or m.startswith('groundling.plugins.actuators.simarm')]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# -- scenes ---------------------------------------------------------------------------------


def test_scenes_are_reproducible_legal_and_held_out():
    from groundling.plugins.perception.chess.evaluation import pieces as piece_eval

    train = piece_eval.make_scenes(0, 6)
    assert train == piece_eval.make_scenes(0, 6)
    assert train[0].placement == chess.STARTING_BOARD_FEN and all(s.moves > 0 for s in train[1:])
    test = piece_eval.make_scenes(0 + piece_eval._TEST_SEED_OFFSET, 4, initial=False)
    assert not {s.seed for s in train} & {s.seed for s in test}
    assert not {s.placement for s in train} & {s.placement for s in test}
    for scene in train + test:
        board = chess.BaseBoard(scene.placement)
        assert len(board.pieces(chess.KING, chess.WHITE)) == 1 and len(board.pieces(chess.KING, chess.BLACK)) == 1


# -- the robot's own data (slow) ------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.timeout(1500)
@pytest.mark.skipif(
    not os.environ.get("GROUNDLING_LONG_TESTS"), reason="collects and learns from the robot's own views for about 5 minutes; set GROUNDLING_LONG_TESTS=1"
)
def test_recognition_on_held_out_views_of_a_staunton_set(tmp_path):
    from groundling.plugins.perception.chess.evaluation.pieces import evaluate_recognition

    result = evaluate_recognition("staunton", seed=3, train_scenes=6, test_scenes=3, plot=tmp_path / "confusion.png", model_out=tmp_path / "staunton.npz")
    assert result["n"] >= 60
    assert result["accuracy"] >= 0.97, result
    assert result["colour_accuracy"] == 1.0, result
    assert result["occupancy_accuracy"] >= 0.99, result
    labels = result["confusion"]["labels"]
    assert labels == [*P.PIECE_TYPES, "empty"] and np.asarray(result["confusion"]["matrix"]).shape == (7, 7)
    assert cv2.imread(str(tmp_path / "confusion.png")) is not None
    assert P.PieceRecognizer.load(tmp_path / "staunton.npz").types_


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_robot_collects_labelled_palm_views_through_a_sim_session():
    # the wiring eval-recognition runs on (the long test above learns from it): a private arm, its palm size, the views
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.evaluation.pieces import Scene, collect_views

    spec = chess_sets.load_set("staunton")
    with SimSession(seed=5, settings={"realtime": True, "palm": {"width": 320, "height": 240}}, world_timeout=20.0) as sim:
        assert sim.palm_size == (320, 240)
        got = collect_views(sim, spec, [Scene("4k3/8/8/8/8/8/8/4K3", 5, 0)], empties=1, label="test views")
    assert set(got.labels) <= {"", "K", "k"} and "" in got.labels  # the two kings and one empty square
    assert len(got.views) == len(got.labels) == 3 - got.unreachable - got.unstable >= 2
