"""Palm views: the palm camera held straight above one square, and that square cut out of its frame.

Piece types are told from close up. The robot knows where the board is (from
the shoulder camera, :mod:`.board`), so it can put its palm camera straight
above any square at a fixed height, looking down, and ask for one frame. The
frame's header says exactly where the camera was (``T_base_camera``) and how
it images (the intrinsics), so the square's outline on the board plane can be
mapped into the frame whatever the arm's small errors were.

A **view** is the board around the square resampled onto a fixed grid: a
window ``window_squares`` squares wide (2 by default, so the square and half
of each neighbour), ``px_per_square`` pixels to a square (64), aligned with
the board: image x runs along the files (a -> h), image up is towards rank 8,
and the square's predicted centre is the image centre. Views of every set
and from every board pose therefore look alike; only the pieces differ.
This is a perspective warp of the board *plane*: a piece, being 3-D, still
looks as it does from straight above it (its top larger than its foot, as it
is closer to the camera).

Where the palm camera sits on the hand is measured, not assumed: the first
view compares the frame's camera pose with the forward kinematics of the
joints it was taken at (:meth:`PalmCamera.calibrate`), and later moves put
the *camera* (not the gripper) above the square.

Nothing here touches the simulator: the arm is the learner's
:class:`~groundling.robot.client.Arm` on the bus.

What it holds:

* :class:`BoardGeometry` -- a board pose (``T_base_board``) and square size:
  what :class:`~.board.BoardEstimate` provides, or a harness that placed the
  board itself.
* :class:`PalmView` -- one square's view (image, square, square colour).
* :func:`square_window` -- the view of a square in a frame (no motion).
* :class:`PalmCamera` -- moves the arm and takes views (``look``, ``survey``).

Example::

    camera = PalmCamera(arm)
    views = camera.survey(estimate, ["e2", "e4"])     # estimate: a BoardEstimate
    views[0].image.shape                               # (128, 128, 3)
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

import chess
import cv2
import numpy as np

from groundling.array_files import ArchiveLimits, read_npz, write_npz
from groundling.bus.sensors import RGBDFrame
from groundling.camera import project
from groundling.robot.kinematics import IKError, forward
from groundling.robot.transforms import quaternion_to_matrix

if typing.TYPE_CHECKING:  # the arm client is only needed to move; views can be cut from any frame
    from groundling.robot.client import Arm

__all__ = [
    "DEFAULT_PX_PER_SQUARE",
    "DEFAULT_WINDOW_SQUARES",
    "BoardGeometry",
    "BoardLike",
    "PalmCamera",
    "PalmView",
    "is_light",
    "load_views",
    "save_views",
    "square_index",
    "square_window",
]

VIEW_LIMITS = ArchiveLimits(members=16, total_bytes=1 << 30, ratio=500.0)
"""A cache of collected views may be large and its rendered images compress well; still bounded."""

DEFAULT_PX_PER_SQUARE = 64
DEFAULT_WINDOW_SQUARES = 2.0


class BoardLike(typing.Protocol):
    """Anything that says where the board is: a 4 x 4 board frame in the base frame and the square's side."""

    T_base_board: typing.Any
    square_m: float


def square_index(square: int | str) -> int:
    """python-chess numbering (a1 = 0 ... h8 = 63) from an index or a name like ``"e4"``."""
    if isinstance(square, str):
        try:
            return chess.parse_square(square.lower())
        except ValueError:
            raise ValueError(f"no square {square!r}: expected a name like 'e4'") from None
    index = int(square)
    if not 0 <= index < 64:
        raise ValueError(f"a square is 0..63, got {square}")
    return index


@dataclasses.dataclass(frozen=True, eq=False)
class BoardGeometry:
    """The board frame (origin at the centre of the playing surface, x along files a -> h, y along ranks 1 -> 8, z up) and square size."""

    T_base_board: np.ndarray
    square_m: float

    def __post_init__(self) -> None:
        T = np.asarray(self.T_base_board, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("T_base_board must be a finite 4 x 4 transform")
        if not 0.01 < self.square_m < 0.2:
            raise ValueError(f"square_m must be a square's side in metres, got {self.square_m}")
        object.__setattr__(self, "T_base_board", T)

    @classmethod
    def of(cls, board: BoardLike) -> BoardGeometry:
        """From a :class:`~.board.BoardEstimate` or anything else with ``T_base_board`` and ``square_m``."""
        if isinstance(board, BoardGeometry):
            return board
        T = getattr(board, "T_base_board", None)
        if T is None:
            raise ValueError(f"no board pose in {board!r}")
        return cls(np.asarray(T, dtype=float), float(board.square_m))

    @classmethod
    def from_xy_yaw(cls, x: float, y: float, yaw: float, square_m: float, top_z: float) -> BoardGeometry:
        """A board lying flat on the table with its centre at (x, y, top_z); at yaw 0 rank 1 is nearest the robot, file a on its left."""
        c, s = math.cos(yaw), math.sin(yaw)
        # board +x -> base -y and board +y -> base +x at yaw 0, then turned by yaw about z
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, (x, y, top_z)
        return cls(T, square_m)

    def to_base(self, points_board: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points_board, dtype=float))
        return p @ self.T_base_board[:3, :3].T + self.T_base_board[:3, 3]

    def square_in_board(self, square: int | str) -> np.ndarray:
        index = square_index(square)
        return np.array([(chess.square_file(index) - 3.5) * self.square_m, (chess.square_rank(index) - 3.5) * self.square_m, 0.0])

    def square_centre(self, square: int | str) -> np.ndarray:
        """The centre of a square on the playing surface, base frame (3,)."""
        return self.to_base(self.square_in_board(square))[0]


def is_light(square: int | str) -> bool:
    """The colour of a square (a1 is dark)."""
    index = square_index(square)
    return (chess.square_file(index) + chess.square_rank(index)) % 2 == 1


@dataclasses.dataclass(eq=False)
class PalmView:
    """One square seen from straight above: ``image`` (S x S x 3 RGB, board-aligned, the square's predicted centre in the middle).

    ``px_per_square`` is the scale of ``image``; ``light`` the square's colour
    (a1 is dark), known from the board alone; ``stamp`` the frame's time.
    """

    square: int
    image: np.ndarray
    px_per_square: float = DEFAULT_PX_PER_SQUARE
    light: bool = False
    stamp: float = 0.0

    def __post_init__(self) -> None:
        self.square = square_index(self.square)
        if not isinstance(self.image, np.ndarray) or self.image.ndim != 3 or self.image.shape[2] != 3 or self.image.dtype != np.uint8:
            raise ValueError("a view's image is an (H, W, 3) uint8 RGB array")
        if self.image.shape[0] != self.image.shape[1]:
            raise ValueError(f"a view's image is square, got {self.image.shape[:2]}")

    @property
    def name(self) -> str:
        return chess.square_name(self.square)

    @property
    def window_squares(self) -> float:
        return self.image.shape[0] / self.px_per_square

    def __repr__(self) -> str:
        return f"<PalmView {self.name} {'light' if self.light else 'dark'} {self.image.shape[0]}px>"


def square_window(
    frame: RGBDFrame, board: BoardLike, square: int | str, *, window_squares: float = DEFAULT_WINDOW_SQUARES, px_per_square: int = DEFAULT_PX_PER_SQUARE
) -> PalmView:
    """Resample the board plane around ``square`` from ``frame`` onto a board-aligned grid (see the module docstring).

    Raises ValueError when the window is not wholly in front of the camera.
    """
    geometry = BoardGeometry.of(board)
    size = int(np.rint(window_squares * px_per_square))
    if size < 8:
        raise ValueError(f"a {window_squares} x {px_per_square} px window is too small")
    centre = geometry.square_in_board(square)
    half = size / 2.0 / px_per_square * geometry.square_m  # metres from the centre to the window's outer pixel edges
    # output pixel edges at -0.5 and size - 0.5; image x = board +x, image down = board -y
    corners_board = centre + np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])
    corners_out = np.array([[-0.5, -0.5], [size - 0.5, -0.5], [size - 0.5, size - 0.5], [-0.5, size - 0.5]], dtype=np.float32)
    uv = project(geometry.to_base(corners_board), frame.intrinsics, frame.T_base_camera)
    if not np.all(np.isfinite(uv)):
        raise ValueError(f"square {chess.square_name(square_index(square))} is not in front of the {frame.camera} camera")
    H = cv2.getPerspectiveTransform(uv.astype(np.float32), corners_out)
    scale = np.linalg.norm(uv[1] - uv[0]) / size  # frame pixels per output pixel: area-average when shrinking
    source = frame.rgb
    if scale > 1.5:
        source = cv2.GaussianBlur(source, (0, 0), sigmaX=0.5 * scale)
    image = cv2.warpPerspective(source, H, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return PalmView(square_index(square), image, float(px_per_square), is_light(square), frame.stamp)


def _top_down_quaternion(yaw: float) -> np.ndarray:
    """Tool z straight down, tool x along (cos yaw, sin yaw, 0): ``kinematics.top_down``."""
    return np.array([math.cos(yaw / 2.0), math.sin(yaw / 2.0), 0.0, 0.0])


class PalmCamera:
    """Takes palm views of squares: camera ``height_m`` above the square, looking straight down, fingers open.

    ``width`` x ``height`` is the frame size asked for (smaller renders
    faster; 480 x 360 puts about 78 px on a 50 mm square from 0.22 m, resampled to ``px_per_square``).
    ``offset_squares`` moves the camera that many squares towards rank 1
    (still looking straight down), so pieces are seen a little from the side;
    0, straight above the square, is the default. ``T_grasp_camera`` is where
    the camera sits relative to the grasp frame; measured on the first view
    unless given. The view does not depend on the camera's turn about the
    vertical (the window is cut out in board coordinates), so when the wrist
    cannot reach one heading the other one, half a turn away, is used.
    """

    def __init__(
        self,
        arm: Arm,
        *,
        height_m: float = 0.22,
        offset_squares: float = 0.0,
        width: int = 480,
        height: int = 360,
        window_squares: float = DEFAULT_WINDOW_SQUARES,
        px_per_square: int = DEFAULT_PX_PER_SQUARE,
        T_grasp_camera: np.ndarray | None = None,
        timeout: float = 30.0,
    ) -> None:
        if not 0.12 <= height_m <= 0.5:
            raise ValueError(f"height_m must be 0.12..0.5 m above the board, got {height_m}")
        self.arm = arm
        self.height_m = height_m
        self.offset_squares = offset_squares
        self.width, self.height = width, height
        self.window_squares = window_squares
        self.px_per_square = px_per_square
        self.timeout = timeout
        self.T_grasp_camera = None if T_grasp_camera is None else np.asarray(T_grasp_camera, dtype=float)
        self._gripper_opened = False

    def calibrate(self) -> np.ndarray:
        """Measure the camera's pose on the hand from one frame and the joints it was taken at (the arm must be still)."""
        frame = self.arm.request_frame("palm", width=self.width, height=self.height, timeout=self.timeout)
        T_base_grasp = forward(self.arm.model, self.arm.joints())
        self.T_grasp_camera = np.linalg.inv(T_base_grasp) @ frame.T_base_camera
        return self.T_grasp_camera

    def grasp_pose_for(self, board: BoardLike, square: int | str, *, flip: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-frame position and quaternion that put the camera straight above ``square``, image x along the files (against them if ``flip``)."""
        geometry = BoardGeometry.of(board)
        files = geometry.T_base_board[:3, 0]
        yaw = math.atan2(files[1], files[0]) + (math.pi if flip else 0.0)  # tool x (= camera x, image right) along the files
        quaternion = _top_down_quaternion(yaw)
        T_cam = np.eye(4)
        T_cam[:3, :3] = quaternion_to_matrix(quaternion)
        T_cam[:3, 3] = (
            geometry.square_centre(square)
            + geometry.T_base_board[:3, 2] * self.height_m
            - geometry.T_base_board[:3, 1] * self.offset_squares * geometry.square_m
        )
        offset = np.eye(4)  # only the mount's offset is used, so the camera looks straight down even if it is tilted a little
        if self.T_grasp_camera is not None:
            offset[:3, 3] = self.T_grasp_camera[:3, 3]
        T_grasp = T_cam @ np.linalg.inv(offset)
        return T_grasp[:3, 3], quaternion

    def _move_over(self, board: BoardLike, square: int | str) -> None:
        for flip in (False, True):
            position, quaternion = self.grasp_pose_for(board, square, flip=flip)
            try:
                self.arm.solve(position, quaternion)
            except IKError:
                if flip:
                    raise
                continue
            break
        if not self.arm.move_pose(position, quaternion, timeout=self.timeout):
            raise RuntimeError(f"the arm did not reach the view of {chess.square_name(square_index(square))}")

    def look(self, board: BoardLike, square: int | str) -> PalmView:
        """Move above ``square``, take one palm frame and cut the square's view out of it."""
        if not self._gripper_opened:
            self.arm.open_gripper()
            self._gripper_opened = True
        if self.T_grasp_camera is None:
            self._move_over(board, square)
            self.calibrate()
        self._move_over(board, square)
        frame = self.arm.request_frame("palm", width=self.width, height=self.height, timeout=self.timeout)
        return square_window(frame, board, square, window_squares=self.window_squares, px_per_square=self.px_per_square)

    def survey(self, board: BoardLike, squares: typing.Iterable[int | str]) -> list[PalmView]:
        """Views of several squares, visited rank by rank in a snake (short moves); returned in the order asked."""
        wanted = [square_index(s) for s in squares]
        order = sorted(set(wanted), key=lambda s: (chess.square_rank(s), chess.square_file(s) if chess.square_rank(s) % 2 == 0 else -chess.square_file(s)))
        seen = {s: self.look(board, s) for s in order}
        return [seen[s] for s in wanted]


def save_views(path: str | Path, views: typing.Sequence[PalmView], labels: typing.Sequence[str] | None = None) -> None:
    """Views (and optional labels) in one ``.npz`` of plain arrays, no pickle, written atomically at exactly ``path``."""
    if not views:
        raise ValueError("no views to save")
    images = np.stack([v.image for v in views])
    write_npz(
        path,
        {
            "images": images,
            "squares": np.array([v.square for v in views], dtype=np.int16),
            "px_per_square": np.array([v.px_per_square for v in views], dtype=np.float32),
            "light": np.array([v.light for v in views], dtype=bool),
            "stamps": np.array([v.stamp for v in views], dtype=np.float64),
            "labels": np.array(list(labels) if labels is not None else [""] * len(views), dtype="U2"),
        },
        compressed=True,
    )


def load_views(path: str | Path) -> tuple[list[PalmView], list[str]]:
    """What :func:`save_views` wrote; a one-line ValueError for anything else (the archive checked before it is unpacked)."""
    try:
        data = read_npz(path, VIEW_LIMITS)
        images, squares, pps, light, stamps, labels = (data[k] for k in ("images", "squares", "px_per_square", "light", "stamps", "labels"))
        if images.ndim != 4 or not len(images) == len(squares) == len(pps) == len(light) == len(stamps) == len(labels):
            raise ValueError("arrays of other shapes or lengths")
        views = [PalmView(int(s), np.ascontiguousarray(im), float(p), bool(li), float(t)) for im, s, p, li, t in zip(images, squares, pps, light, stamps)]
    except (OSError, ValueError, KeyError, EOFError, TypeError, IndexError) as exc:
        raise ValueError(f"{path}: not a file of palm views ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    return views, [str(label) for label in labels]
