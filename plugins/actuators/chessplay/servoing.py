"""Visual servoing on a piece with the palm camera: where the piece really stands, and how to turn the gripper for it.

A person sets pieces down anywhere on their squares, and turned any way. Before
the gripper goes down on a piece, :class:`VisualServo` puts the palm camera
straight above where the piece should be (:meth:`~groundling.plugins.perception.chess.palm_views.PalmCamera.grasp_pose_for`),
takes one frame (RGB only, 320 x 240 by default) and cuts the square around
that place out of it, resampled onto the board plane
(:func:`~groundling.plugins.perception.chess.palm_views.square_window`, one
square wide, image x along the files):

1. **Registration.** A board estimate is a few millimetres off, which would
   leave slivers of the neighbouring squares along the crop's edges. So a
   two-square view is cut first, the square detector of piece recognition
   (:class:`~groundling.plugins.perception.chess.pieces.SquareDetector`) finds
   the square in it, and the crop is cut again where the square really is.
2. **Segmentation.** :func:`~groundling.plugins.perception.chess.servoing.segment_piece`
   finds the piece in the crop with a classifier trained on that crop alone
   (its middle against its border).
3. **Where.** The blob's centroid is a point on the board plane; the frame's
   header says where the camera was (``T_base_camera``), so the ray from the
   camera through that point is cut with a horizontal plane at
   ``height_fraction`` of the piece's height (``height_of(piece_type)``, or
   ``default_height_m``): a piece seen a little from one side shows that
   side too, and what is seen of it lies above its foot, on the ray.
4. **Again.** The camera goes above the estimate and looks once more
   (``iterations`` looks at most, fewer once a correction is below
   ``tolerance_m``). The crop stays on the square; only the classifier's
   middle moves to where the piece was found. The second look is almost from
   straight above, so what is left of the parallax is small.
5. **How turned.** The gripper closes along its y axis, so it should close
   across the blob's minor axis: the returned yaw points the tool x axis
   along the major axis (``top_down(yaw)``). A round blob (elongation below
   ``round_elongation``) leaves the roll free: ``default_yaw`` (None, if the
   caller would rather choose it).

The arm ends with the camera above the piece; descending is the caller's. The
servo is the hook the manipulator calls at the clearance height before
descending::

    servo = VisualServo(arm, PalmCamera(arm, width=320, height=240), board=estimate, height_of=heights.height)
    found = servo(arm, xy, chess.PAWN)      # xy: where the piece should be (its square's centre), base frame
    if found is not None:
        xy, yaw = found                     # where to go down, and the gripper's yaw

Moving the camera is slow when the servo does it (a streamed move, then the
wrist turned back for the grasp: 2-4 s a look). So a caller that knows its
grasp yaw asks :meth:`VisualServo.view_pose` where the hand must be for the
camera to look from above the piece with the tool at that yaw, goes there on
its own timed path, and passes ``yaw=``: the servo's move is then a no-op and
the wrist need not turn before the descent (the manipulator does this once
the camera's place on the hand is known, after the first look).

Nothing here touches the simulator: it sees what a real arm's palm camera
would, through the learner's :class:`~groundling.robot.client.Arm`.
:attr:`VisualServo.last` keeps the looks of the latest call (:class:`Look`), for logs and tests.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.palm_views import (
    BoardGeometry,
    BoardLike,
    PalmCamera,
    square_window,
)
from groundling.plugins.perception.chess.pieces import SquareDetector
from groundling.plugins.perception.chess.servoing import PieceBlob, segment_piece
from groundling.robot.kinematics import IKError, top_down
from groundling.robot.transforms import quaternion_to_matrix

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["Look", "VisualServo"]

_ANCHOR = 0  # the virtual board's square (a1) that is put on the place looked at


@dataclasses.dataclass(eq=False)
class Look:
    """One frame of a servo call: the crop, the blob (or None, and why), the estimate it gave (base xyz), the camera's place,
    the frame's stamp and how far the square detector moved the crop (m)."""

    crop: np.ndarray
    blob: PieceBlob | None
    estimate: np.ndarray | None
    camera_xyz: np.ndarray
    stamp: float
    square_shift_m: float = 0.0
    reason: str = ""


class VisualServo:
    """Servoing with the palm camera; call it as ``servo(arm, xy_base, piece_type) -> (xy, yaw) | None``.

    ``palm`` is a :class:`PalmCamera` or the keyword arguments for one (its
    height above the board and frame size are the servo's); ``board`` is
    where the board is (a :class:`~groundling.plugins.perception.chess.board.BoardEstimate`,
    anything with ``T_base_board`` and ``square_m``, or a callable returning
    one, read at every call); without it the board plane is ``surface_z`` and
    the crop ``square_m`` wide, aligned with the base frame.
    ``height_of(piece_type)`` gives a piece's height in metres. Corrections
    larger than ``max_correction_squares`` of a square (the piece would not be
    on its square) are refused: the call returns None.
    """

    def __init__(
        self,
        arm: Arm,
        palm: PalmCamera | typing.Mapping[str, typing.Any] | None = None,
        *,
        board: BoardLike | typing.Callable[[], BoardLike] | None = None,
        surface_z: float = 0.0,
        square_m: float = 0.05,
        height_of: typing.Callable[[typing.Any], float] | None = None,
        default_height_m: float = 0.05,
        height_fraction: float = 0.3,
        iterations: int = 2,
        tolerance_m: float = 0.0015,
        max_correction_squares: float = 0.6,
        round_elongation: float = 1.12,
        default_yaw: float | None = 0.0,
        px_per_square: int = 64,
        register: bool = True,
        register_min_score: float = 0.3,
        segment: typing.Mapping[str, typing.Any] | None = None,
    ) -> None:
        if iterations < 1:
            raise ValueError(f"iterations must be at least 1, got {iterations}")
        self.arm = arm
        if palm is None or isinstance(palm, typing.Mapping):
            palm = PalmCamera(arm, **{"width": 320, "height": 240, **(palm or {})})
        self.palm: PalmCamera = palm
        self.board = board
        self.surface_z = surface_z
        self.square_m = square_m
        self.height_of = height_of
        self.default_height_m = default_height_m
        self.height_fraction = height_fraction
        self.iterations = iterations
        self.tolerance_m = tolerance_m
        self.max_correction_squares = max_correction_squares
        self.round_elongation = round_elongation
        self.default_yaw = default_yaw
        self.px_per_square = px_per_square
        self.register = register
        self.register_min_score = register_min_score
        self._detector = SquareDetector()
        self.segment = dict(segment or {})
        self.last: list[Look] = []

    # -- geometry ------------------------------------------------------------------------

    def _board(self) -> BoardGeometry | None:
        board = self.board() if callable(self.board) and not hasattr(self.board, "T_base_board") else self.board
        return None if board is None else BoardGeometry.of(typing.cast(BoardLike, board))

    def _local(self, board: BoardGeometry | None, xy: np.ndarray) -> BoardGeometry:
        """A board frame whose square a1 is centred on the board plane at ``xy``: what the palm camera's helpers need."""
        if board is None:
            R, s = np.eye(3), self.square_m
            z = self.surface_z
        else:
            R, s = board.T_base_board[:3, :3], board.square_m
            origin, normal = board.T_base_board[:3, 3], board.T_base_board[:3, 2]
            z = origin[2] - ((xy[0] - origin[0]) * normal[0] + (xy[1] - origin[1]) * normal[1]) / normal[2]
        point = np.array([xy[0], xy[1], z])
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = point - R @ np.array([-3.5 * s, -3.5 * s, 0.0])
        return BoardGeometry(T, s)

    def view_pose(self, xy_base: typing.Sequence[float], yaw: float) -> np.ndarray | None:
        """The grasp point that puts the palm camera straight above ``xy_base`` with the tool at ``yaw`` (top-down).

        The manipulator goes there itself, on its own timed path and already
        turned for its grasp, so the servo's look starts without a move and
        the descent needs no turn of the wrist. None until the camera's place
        on the hand is known (the first call measures it).
        """
        if self.palm.T_grasp_camera is None:
            return None
        local = self._local(self._board(), np.asarray(xy_base, dtype=float)[:2])
        centre = local.to_base(local.square_in_board(_ANCHOR))[0]
        camera = centre + local.T_base_board[:3, 2] * self.palm.height_m - local.T_base_board[:3, 1] * self.palm.offset_squares * local.square_m
        R = quaternion_to_matrix(top_down(yaw))
        return camera - R @ self.palm.T_grasp_camera[:3, 3]

    def _move_camera_over(self, arm: Arm, local: BoardGeometry, yaw: float | None = None) -> bool:
        """The palm camera straight above the anchor square of ``local``, at the camera's height; False if the arm cannot.

        With ``yaw`` (the tool's, as the caller will grasp) the camera looks
        from there first, or from the half-turn twin, else image x along the files.
        """
        if yaw is not None and self.palm.T_grasp_camera is not None:
            centre = local.to_base(local.square_in_board(_ANCHOR))[0]
            for candidate in (yaw, yaw + math.pi):
                position = self.view_pose(centre[:2], candidate)
                quaternion = top_down(candidate)
                try:
                    arm.solve(position, quaternion)
                except IKError:
                    continue
                return bool(arm.move_pose(position, quaternion, timeout=self.palm.timeout))
        for flip in (False, True):
            position, quaternion = self.palm.grasp_pose_for(local, _ANCHOR, flip=flip)
            try:
                arm.solve(position, quaternion)
            except IKError:
                continue
            return bool(arm.move_pose(position, quaternion, timeout=self.palm.timeout))
        return False

    def _crop(self, frame: RGBDFrame, local: BoardGeometry) -> tuple[np.ndarray, BoardGeometry, float]:
        """The one-square crop around the anchor of ``local``, registered on the square the frame shows there.

        A board estimate is a few millimetres off, which would put slivers of the
        neighbouring squares along the crop's edges (of the piece's colour, as
        often as not). So a two-square view is cut first and the square
        detector of piece recognition (:class:`~groundling.plugins.perception.chess.pieces.SquareDetector`)
        finds the square in it; the crop is cut from the frame again where the
        square really is. Returns the crop, the geometry it was cut with and how far the square was moved (m).
        """
        size = int(self.px_per_square)
        if self.register:
            wide = square_window(frame, local, _ANCHOR, window_squares=2.0, px_per_square=size)
            found = self._detector.detect(wide)
            shift = math.hypot(found.dx, found.dy) / size * local.square_m
            if found.score >= self.register_min_score and shift <= 0.25 * local.square_m:
                theta = math.radians(found.angle_deg)
                # the view's pixel offset (dx right, dy down) is (dx, -dy) in the board's x, y; its turn is about the board's z
                centre = local.square_in_board(_ANCHOR) + np.array([found.dx, -found.dy, 0.0]) / size * local.square_m
                c, s_ = math.cos(theta), math.sin(theta)
                turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
                R = local.T_base_board[:3, :3] @ turn
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = local.to_base(centre)[0] - R @ local.square_in_board(_ANCHOR)
                local = BoardGeometry(T, local.square_m)
            else:
                shift = 0.0
        else:
            shift = 0.0
        view = square_window(frame, local, _ANCHOR, window_squares=1.0, px_per_square=size)
        return view.image, local, shift

    def _to_base(self, local: BoardGeometry, frame: RGBDFrame, uv: tuple[float, float], size: int, height: float) -> np.ndarray:
        """The crop pixel ``uv`` as the point at ``height`` above the board plane on the camera's ray through it (base frame)."""
        s = local.square_m
        scale = s / size  # metres per crop pixel (the crop is one square)
        x = (uv[0] + 0.5) * scale - s / 2
        y = s / 2 - (uv[1] + 0.5) * scale
        on_plane = local.to_base(local.square_in_board(_ANCHOR) + np.array([x, y, 0.0]))[0]
        camera = np.asarray(frame.T_base_camera, dtype=float)[:3, 3]
        normal = local.T_base_board[:3, 2]
        above = (camera - on_plane) @ normal  # the camera's height over the plane
        if above <= height + 1e-3:
            return on_plane
        return on_plane + (camera - on_plane) * (height / above)

    def _to_px(self, xy: np.ndarray, local: BoardGeometry) -> tuple[float, float]:
        """Where the board-plane point under base ``xy`` falls in the crop cut with ``local`` (px): the classifier's middle on the next look."""
        s, size = local.square_m, int(self.px_per_square)
        centre = local.to_base(local.square_in_board(_ANCHOR))[0]
        offset = (np.array([xy[0], xy[1], centre[2]]) - centre) @ local.T_base_board[:3, :3]
        return ((offset[0] + s / 2) / s * size - 0.5, (s / 2 - offset[1]) / s * size - 0.5)

    def _yaw(self, local: BoardGeometry, blob: PieceBlob) -> float | None:
        """Tool x along the blob's major axis, within a quarter turn of ``default_yaw`` (a parallel gripper is symmetric)."""
        if blob.elongation < self.round_elongation:
            return self.default_yaw
        du, dv = math.cos(blob.angle_rad), math.sin(blob.angle_rad)
        direction = local.T_base_board[:3, :3] @ np.array([du, -dv, 0.0])  # crop x = board x, crop down = board -y
        yaw = math.atan2(direction[1], direction[0])
        reference = 0.0 if self.default_yaw is None else self.default_yaw
        return reference + (yaw - reference + math.pi / 2) % math.pi - math.pi / 2

    def _height(self, piece_type: typing.Any) -> float:
        if self.height_of is not None and piece_type is not None:
            try:
                value = self.height_of(piece_type)
            except (KeyError, ValueError):
                value = None
            if value:
                return float(value)
        return self.default_height_m

    # -- the hook ------------------------------------------------------------------------

    def __call__(
        self, arm: Arm, xy_base: typing.Sequence[float], piece_type: typing.Any = None, yaw: float | None = None
    ) -> tuple[np.ndarray, float | None] | None:
        """Look for the piece expected at ``xy_base`` (base frame, m): its centre's xy and the gripper's yaw, or None if no piece is found.

        The yaw is ``default_yaw`` for a round piece (None if that is None).
        ``yaw`` is the tool yaw to look with (the caller's grasp; see
        :meth:`view_pose`), by default image x along the files.
        Raises RuntimeError when the palm camera cannot be put above the place.
        """
        arm = arm or self.arm
        if self.palm.arm is not arm:
            self.palm.arm = arm
        nominal = np.asarray(xy_base, dtype=float)[:2]
        board = self._board()
        crop_at = self._local(board, nominal)
        size = int(self.px_per_square)
        height = self.height_fraction * self._height(piece_type)
        limit = self.max_correction_squares * crop_at.square_m
        self.last = []
        estimate, blob, blob_square = nominal.copy(), None, crop_at
        for _ in range(self.iterations):
            if not self._move_camera_over(arm, self._local(board, estimate), yaw):
                if blob is None:
                    raise RuntimeError(f"the palm camera cannot be put above {np.round(estimate, 3).tolist()}")
                break  # keep what the first look found
            if self.palm.T_grasp_camera is None:  # the first view measures where the camera sits on the hand
                self.palm.calibrate()
                self._move_camera_over(arm, self._local(board, estimate))
            frame = arm.request_frame("palm", width=self.palm.width, height=self.palm.height, timeout=self.palm.timeout)
            crop, square, shift = self._crop(frame, crop_at)
            reasons: list[str] = []
            found = segment_piece(crop, centre_px=None if blob is None else self._to_px(estimate, square), reasons=reasons, **self.segment)
            camera_xyz = np.asarray(frame.T_base_camera, dtype=float)[:3, 3].copy()
            if found is None:
                self.last.append(Look(crop, None, None, camera_xyz, frame.stamp, shift, reasons[0] if reasons else ""))
                if blob is None:
                    return None
                break  # lost it on a later look: keep what the earlier one found
            point = self._to_base(square, frame, found.centroid_px, size, height)
            self.last.append(Look(crop, found, point, camera_xyz, frame.stamp, shift))
            if np.linalg.norm(point[:2] - nominal) > limit:
                self.last[-1].reason = "the blob is off the square"
                return None
            step = float(np.linalg.norm(point[:2] - estimate))
            estimate, blob, blob_square = point[:2].copy(), found, square
            if step < self.tolerance_m:
                break
        if blob is None:
            return None
        return estimate, self._yaw(blob_square, blob)
