"""Visual servoing: segment_piece on synthetic crops, the servo's geometry, the worst-case harness, and one servo-and-grasp in simulation.

The image tests draw crops the way the servo sees them (one board-aligned
square, board colour around the piece) and need no simulator; the slow test
starts a private arm, sets a pawn down in the corner of its square between two
neighbours, servos onto it and picks it up.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from groundling.plugins.perception.chess.servoing import PieceBlob, segment_piece

LIGHT = (234, 214, 176)  # the Staunton set's light square
DARK = (146, 96, 60)
BLACK_PIECE = (44, 34, 30)
WHITE_PIECE = (228, 204, 158)


def crop(colour: tuple[int, int, int] = LIGHT, size: int = 64) -> np.ndarray:
    return np.full((size, size, 3), colour, np.uint8)


def noisy(image: np.ndarray, sigma: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(image + rng.normal(0.0, sigma, image.shape), 0, 255).astype(np.uint8)


def disc(image: np.ndarray, centre: tuple[int, int], radius: int, colour: tuple[int, int, int]) -> np.ndarray:
    cv2.circle(image, centre, radius, colour, -1, lineType=cv2.LINE_AA)
    return image


# -- segment_piece on synthetic crops ---------------------------------------------------------------


def test_an_off_centre_disc_is_found_where_it_is():
    image = disc(crop(), (40, 26), 14, BLACK_PIECE)
    blob = segment_piece(image)
    assert isinstance(blob, PieceBlob)
    assert blob.centroid_px == pytest.approx((40.0, 26.0), abs=0.5)
    assert blob.elongation < 1.1
    assert math.pi * 14**2 * 0.9 < blob.area_px < math.pi * 14**2 * 1.35
    assert blob.mask.shape == image.shape[:2] and blob.mask[26, 40] and not blob.mask[5, 5]


@pytest.mark.parametrize("degrees", [30.0, -50.0, 90.0])
def test_a_turned_ellipse_gives_its_major_axis(degrees):
    image = crop(DARK)
    cv2.ellipse(image, (31, 33), (18, 9), degrees, 0, 360, WHITE_PIECE, -1, lineType=cv2.LINE_AA)
    blob = segment_piece(image)
    assert blob is not None
    assert blob.centroid_px == pytest.approx((31.0, 33.0), abs=0.6)
    # OpenCV turns the ellipse clockwise on screen (v down): its major axis is atan2(dv, du) = degrees
    difference = (blob.angle_rad - math.radians(degrees) + math.pi / 2) % math.pi - math.pi / 2
    assert abs(math.degrees(difference)) < 3.0
    assert -math.pi / 2 < blob.angle_rad <= math.pi / 2
    assert blob.elongation == pytest.approx(2.0, rel=0.2)


@pytest.mark.parametrize("image", [crop(), noisy(crop(), 4.0), noisy(crop(DARK), 8.0, seed=3)], ids=["flat", "noise-4", "dark-noise-8"])
def test_an_empty_square_gives_none(image):
    reasons: list[str] = []
    assert segment_piece(image, reasons=reasons) is None
    assert reasons and isinstance(reasons[0], str)


def test_an_empty_square_with_slivers_of_its_neighbours_gives_none():
    image = crop()
    image[:, :4] = DARK  # the board estimate a little off: the next squares show along two edges
    image[:3] = DARK
    assert segment_piece(noisy(image, 2.0)) is None


def test_a_neighbour_reaching_into_the_border_is_not_chosen():
    image = disc(crop(), (33, 30), 13, BLACK_PIECE)
    disc(image, (68, 32), 14, BLACK_PIECE)  # the same colour, on the next square, half inside the crop
    disc(image, (-6, -6), 14, BLACK_PIECE)  # and one on the diagonal square
    blob = segment_piece(image)
    assert blob is not None
    assert blob.centroid_px == pytest.approx((33.0, 30.0), abs=0.6)
    assert blob.area_px < math.pi * 13**2 * 1.35
    assert not blob.mask[32, 60] and not blob.mask[2, 2]


def test_a_piece_in_the_corner_of_its_square_is_found_whole():
    # the worst case the servo meets: the foot 2 px from two edges, so the piece fills a third of the border's sectors
    image = disc(crop(), (44, 44), 18, BLACK_PIECE)
    blob = segment_piece(image)
    assert blob is not None
    assert blob.centroid_px == pytest.approx((44.0, 44.0), abs=0.8)
    assert blob.mask[61, 44] and blob.mask[44, 61]  # it reaches into the band where it is


def test_a_white_piece_on_a_light_square_is_found_by_its_shading():
    # seen from above, a pale piece on a pale square: the shaded foot, a lighter body, a lit top near the square's colour
    image = disc(crop(), (36, 38), 16, (196, 176, 136))
    disc(image, (35, 37), 12, (212, 192, 150))
    disc(image, (34, 36), 6, (226, 205, 165))
    for sigma in (0.0, 2.0, 4.0):
        blob = segment_piece(noisy(image, sigma))
        assert blob is not None
        assert blob.centroid_px == pytest.approx((36.0, 38.0), abs=0.6)
        assert math.pi * 16**2 * 0.9 < blob.area_px < math.pi * 16**2 * 1.35


def test_the_middle_can_follow_an_earlier_estimate():
    image = disc(crop(), (20, 20), 10, BLACK_PIECE)
    disc(image, (44, 44), 10, BLACK_PIECE)
    assert segment_piece(image, centre_px=(44.0, 44.0)).centroid_px == pytest.approx((44.0, 44.0), abs=0.5)
    assert segment_piece(image, centre_px=(20.0, 20.0)).centroid_px == pytest.approx((20.0, 20.0), abs=0.5)


def test_segmentation_is_deterministic():
    image = noisy(disc(crop(DARK), (37, 29), 15, WHITE_PIECE), 3.0)
    first, second = segment_piece(image), segment_piece(image)
    assert first is not None and second is not None
    assert first.centroid_px == second.centroid_px and first.angle_rad == second.angle_rad
    assert np.array_equal(first.mask, second.mask)


def test_bad_crops_are_refused():
    with pytest.raises(ValueError, match="RGB"):
        segment_piece(np.zeros((64, 64), np.uint8))
    with pytest.raises(ValueError, match="too small"):
        segment_piece(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="centre_frac"):
        segment_piece(crop(), centre_frac=0.7)


# -- the servo's geometry, without an arm ------------------------------------------------------------


class _NoArm:
    """Enough of an Arm to build the servo (it only moves in __call__)."""


def _servo(**kwargs):
    from groundling.plugins.actuators.chessplay.servoing import VisualServo
    from groundling.plugins.perception.chess.palm_views import BoardGeometry

    board = BoardGeometry.from_xy_yaw(0.5, 0.0, 0.2, 0.05, 0.014)
    return VisualServo(_NoArm(), {"width": 320, "height": 240}, board=board, **kwargs), board


def test_crop_pixels_and_board_points_map_both_ways():
    from groundling.bus.sensors import RGBDFrame  # noqa: F401 - the frame type the servo reads T_base_camera from

    servo, board = _servo()
    xy = board.square_centre("e4")[:2]
    local = servo._local(board, xy)
    point = xy + np.array([0.011, -0.007])
    u, v = servo._to_px(point, local)

    class Frame:
        T_base_camera = np.eye(4)

    Frame.T_base_camera[:3, 3] = [xy[0], xy[1], 0.3]
    back = servo._to_base(local, Frame, (u, v), 64, 0.0)
    assert back[:2] == pytest.approx(point, abs=1e-6)
    assert back[2] == pytest.approx(0.014, abs=1e-9)
    # at a height on the ray: towards the camera, by the height's share of the camera's
    raised = servo._to_base(local, Frame, (u, v), 64, 0.03)
    assert raised[2] == pytest.approx(0.044, abs=1e-9)
    assert np.linalg.norm(raised[:2] - xy) == pytest.approx(np.linalg.norm(point - xy) * (1 - 0.03 / (0.3 - 0.014)), rel=1e-6)


def test_the_gripper_closes_across_an_elongated_piece_and_is_free_for_a_round_one():
    servo, board = _servo(default_yaw=0.0)
    local = servo._local(board, board.square_centre("d5")[:2])
    mask = np.zeros((64, 64), bool)
    long_along_files = PieceBlob((31.5, 31.5), (40.0, 20.0), 0.0, 600, mask)  # crop x is the board's x, along the files
    yaw = servo._yaw(local, long_along_files)
    files = board.T_base_board[:3, 0]
    tool_x = np.array([math.cos(yaw), math.sin(yaw)])
    assert abs(tool_x @ files[:2]) == pytest.approx(1.0, abs=1e-6)  # tool x along the major axis: jaws close across it
    assert -math.pi / 2 <= yaw <= math.pi / 2
    assert servo._yaw(local, PieceBlob((31.5, 31.5), (30.0, 29.0), 0.3, 600, mask)) == 0.0
    free, _ = _servo(default_yaw=None)
    assert free._yaw(local, PieceBlob((31.5, 31.5), (30.0, 29.0), 0.3, 600, mask)) is None


def test_the_view_pose_puts_the_camera_above_the_place_for_any_tool_yaw():
    from groundling.robot.kinematics import top_down
    from groundling.robot.transforms import quaternion_to_matrix

    servo, board = _servo()
    xy = board.square_centre("c3")[:2]
    assert servo.view_pose(xy, 0.0) is None  # the camera's place on the hand is not known yet
    mount = np.eye(4)
    mount[:3, 3] = [0.06, -0.01, -0.1]  # the camera beside the fingers, behind the grasp point
    servo.palm.T_grasp_camera = mount
    local = servo._local(board, xy)
    position, _ = servo.palm.grasp_pose_for(local, 0)  # image x along the files
    yaw_files = math.atan2(board.T_base_board[1, 0], board.T_base_board[0, 0])
    assert servo.view_pose(xy, yaw_files) == pytest.approx(position, abs=1e-9)
    for yaw in (0.3, 1.9, -2.4):
        grasp = servo.view_pose(xy, yaw)
        camera = grasp + quaternion_to_matrix(top_down(yaw)) @ mount[:3, 3]
        assert camera[:2] == pytest.approx(xy, abs=1e-9)
        assert camera[2] == pytest.approx(position[2] + quaternion_to_matrix(top_down(yaw_files))[2] @ mount[:3, 3], abs=1e-9)


# -- the harness's pure parts --------------------------------------------------------------------------


def test_worst_case_trials_put_the_piece_in_a_corner_and_are_seeded():
    from groundling.plugins.actuators.chessplay.evaluation.servoing import MARGIN_M, make_trials
    from groundling.plugins.actuators.simarm import chess_meshes, chess_sets

    spec = chess_sets.load_set("staunton")
    trials = make_trials(spec, 12, seed=4)
    assert trials == make_trials(spec, 12, seed=4)
    for trial in trials:
        foot = chess_meshes.footprint_radius("staunton", trial.piece_type)
        reach = 0.5 * spec.board.square_m - foot - MARGIN_M
        assert np.abs(trial.offset) == pytest.approx([reach, reach], abs=1e-9)
        assert len(trial.neighbours) >= 4
        assert all(max(abs(sq % 8 - trial.square % 8), abs(sq // 8 - trial.square // 8)) == 1 for sq, *_ in trial.neighbours)


def test_the_pick_turns_the_hand_away_from_a_tall_neighbour():
    from groundling.plugins.actuators.chessplay.evaluation.servoing import choose_yaw, grasp_table, hand_clearance
    from groundling.plugins.actuators.simarm import chess_sets

    table = grasp_table(chess_sets.load_set("staunton"))
    assert table["king"].height_m == pytest.approx(0.095, abs=0.002)
    assert all(0.5 * p.height_m <= p.grasp_height_m < p.height_m and 0.02 < p.open_width_m <= 0.08 for p in table.values())
    pawn = table["pawn"]
    grasp = np.array([0.5, 0.0])
    kings = [(grasp + [0.0, 0.05], table["king"]), (grasp + [0.0, -0.05], table["king"])]  # beside it along base y
    # closing along base y puts the palm over the kings; along base x it clears them
    assert hand_clearance(kings, grasp, math.pi / 2, pawn.open_width_m, pawn.grasp_height_m) < 0
    yaw = choose_yaw(kings, grasp, pawn, board_yaw=0.0)
    assert hand_clearance(kings, grasp, yaw + math.pi / 2, pawn.open_width_m, pawn.grasp_height_m) >= 0.004
    assert abs(math.sin(yaw)) == pytest.approx(1.0, abs=1e-6)  # tool x along base y: the jaws close along x


# -- in simulation -----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_servo_onto_an_off_centre_pawn_and_pick_it_up():
    from groundling.plugins.actuators.chessplay.evaluation.servoing import grasp_table
    from groundling.plugins.actuators.chessplay.servoing import VisualServo
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.palm_views import BoardGeometry, PalmCamera
    from groundling.robot.kinematics import top_down

    spec = chess_sets.load_set("staunton")
    pose = chess_sets.BoardPose()
    table = grasp_table(spec)
    s = spec.board.square_m
    reach = 0.5 * s - 0.0138 - 0.0015  # the pawn's foot 1.5 mm from two edges of e4
    with SimSession(seed=0) as sim:
        chess_sets.spawn_set(sim.world, spec, "8/8/8/8/8/8/8/8", pose)
        pawn = chess_sets.piece_spec(spec, pose, "e4", "P", offset_board=(reach, -reach), turn=0.4)
        sim.world.spawn(pawn, chess_sets.piece_spec(spec, pose, "d4", "P"), chess_sets.piece_spec(spec, pose, "e3", "p"))
        # the robot's board estimate, 2 mm and half a degree off
        board = BoardGeometry.from_xy_yaw(pose.x + 0.0015, pose.y - 0.0013, pose.yaw + math.radians(0.5), s, chess_sets.BOARD_TOP_Z)
        servo = VisualServo(sim.arm, PalmCamera(sim.arm, width=320, height=240), board=board, height_of=lambda t: table[chess_sets.piece_type_name(t)].height_m)
        assert sim.arm.open_gripper()
        nominal = board.square_centre("e4")
        found = servo(sim.arm, nominal[:2], "pawn")
        assert found is not None, [look.reason for look in servo.last]
        xy, yaw = found
        truth = np.asarray(pawn.position[:2])
        assert np.linalg.norm(truth - nominal[:2]) > 0.012  # it was well off where the board says
        assert np.linalg.norm(np.asarray(xy) - truth) < 0.002
        assert 1 <= len(servo.last) <= 2 and all(look.blob is not None for look in servo.last)
        assert servo.last[0].crop.shape == (64, 64, 3)

        plan = table["pawn"]
        grasp = np.array([xy[0], xy[1], nominal[2] + plan.grasp_height_m])
        roll = 0.0 if yaw is None else yaw
        assert sim.arm.start_gripper("width", plan.open_width_m).wait()
        assert sim.arm.move_pose(grasp + [0.0, 0.0, 0.08], top_down(roll), timeout=30)
        assert sim.arm.start_linear(grasp, top_down(roll)).wait()
        assert sim.arm.close_gripper()
        assert sim.arm.retreat(0.10)
        lifted = next(o for o in sim.world.list() if o["id"] == pawn.id)
        assert lifted["position"][2] > chess_sets.BOARD_TOP_Z + 0.07
        assert sim.arm.state().holding
