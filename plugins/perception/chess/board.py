"""The board locator: where the chessboard lies, from one shoulder RGB-D frame.

A chessboard is the one object on the table with a lattice of X-corners (the
points where four squares meet, two light and two dark). The locator finds
them in the image, puts them on the board's plane in 3-D, fits the 8 x 8
template of squares to them and returns the board's pose. It works from the
camera frame alone (:class:`groundling.bus.sensors.RGBDFrame`) and never
touches the simulator.

The steps, each vectorised (no per-pixel Python):

1. **Saddle points.** The grey image is smoothed and its Hessian taken with
   Sobel filters; an X-corner is a saddle of intensity, where
   ``Ixy^2 - Ixx Iyy`` is large. Local maxima (non-maximum suppression by a
   grey dilation) above a threshold are refined to sub-pixel with
   ``cv2.cornerSubPix`` (built for chessboard corners).
2. **Plane.** Each candidate gets the median depth of its 5 x 5 patch; a
   seeded RANSAC finds the plane that most of them lie on (piece tops and the
   robot drop out), and it is refined by least squares on the depth pixels of
   the board itself once the board's extent is known. Corners are then placed
   on that plane by intersecting their pixel rays with it, which is far more
   precise than any single depth reading (the PrimeSense model has 3 mm noise
   and 6 mm steps at 1.5 m).
3. **Lattice.** On the plane, the grid direction is the mode of the
   nearest-neighbour directions (modulo 90 deg), the square size the median
   aligned neighbour distance, the offset a circular mean of lattice phases;
   a least-squares similarity fit then gives every inlier corner integer
   lattice indices.
4. **Template.** Among the 7 x 7 windows of inner corners with the most
   inliers, the one whose 8 x 8 squares best show the light/dark alternation
   (sampled on the visible board surface only: samples that depth shows
   covered by a piece or a hand are skipped) is the board. Which diagonal is
   dark fixes the orientation up to a half turn (a1 is dark, as the rules
   require); the half turn is fixed by the side the robot is on (rank 1
   nearest it, unless ``near_side="black"``), or later by the initial
   position's colours with :func:`orient_by_position`.
5. **Tracking.** Given the previous estimate, the locator predicts the 49
   corners in the image, looks for saddles only near them, and refits with
   the known indices: cheaper, and robust to pieces and hands hiding most of
   the board. If too few corners match, it falls back to a full search.

A frame without a board gives ``status="not_found"``; a board seen too
obliquely (or too far) to resolve its squares, or one that is mostly hidden,
gives ``status="cannot_tell"``. Neither raises.

The board frame: origin at the centre of the board's top surface, x along the
files (a -> h), y along the ranks (1 -> 8), z up out of the board. Squares are
numbered as in python-chess (a1 = 0, b1 = 1, ..., h8 = 63).

What it holds:

* :class:`BoardEstimate`: the result (status, pose, square size, quality figures,
  square centres and frame changes).
* :class:`BoardLocator`: the estimator (``locate(frame, previous=None)``).
* :class:`BoardTracker`: keeps the previous estimate across frames.
* :func:`locate`: a default locator in one call.
* :func:`saddle_points`: the corner detector on its own.
* :func:`orient_by_position`: turn an estimate half a turn if the initial
  position shows white on the far side.

Example::

    estimate = locate(frame)
    if estimate.found:
        e4 = estimate.square_centre("e4")      # (3,) metres, base frame
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import chess
import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.camera import Intrinsics, project

__all__ = [
    "CANNOT_TELL",
    "FOUND",
    "NOT_FOUND",
    "BoardEstimate",
    "BoardLocator",
    "BoardTracker",
    "locate",
    "orient_by_position",
    "saddle_points",
    "square_index",
]

FOUND = "found"
NOT_FOUND = "not_found"
CANNOT_TELL = "cannot_tell"

# Inner corners of an 8 x 8 board: index k = 0..6 along an axis sits at (k - 3) squares from the centre.
_CORNER_IDX = np.stack(np.meshgrid(np.arange(7), np.arange(7), indexing="xy"), axis=-1).reshape(-1, 2)  # (49, 2): (file, rank)
_SQUARE_FR = np.stack([np.arange(64) % 8, np.arange(64) // 8], axis=1)  # python-chess order: (file, rank)
# Where the pattern check samples inside a square, as fractions of its side: away from the
# centre, where a piece would stand.
_SAMPLE_OFFSETS = np.array([0.12, 0.3, 0.7, 0.88])
_PLANE_GRID = 40  # depth samples per side for the plane refit


def square_index(square: int | str) -> int:
    """A square as python-chess numbers it (a1 = 0 ... h8 = 63), from an int or a name like ``"e4"``."""
    if isinstance(square, str):
        return chess.parse_square(square)
    index = int(square)
    if not 0 <= index < 64:
        raise ValueError(f"a square is 0..63, got {square}")
    return index


@dataclasses.dataclass(frozen=True, eq=False)
class BoardEstimate:
    """Where the board is, or why that cannot be said.

    ``status`` is ``"found"``, ``"not_found"`` or ``"cannot_tell"``, with a
    human-readable ``reason`` for the last two. When found, ``T_base_board``
    is the board frame in the base frame (4 x 4) and ``square_m`` the side of
    a square. Quality figures: ``corners`` (detected inner corners that fit the
    template, of 49), ``residual_m`` (their rms distance from it), ``contrast``
    (light minus dark squares, grey levels 0-255) and ``view_angle_deg``
    (between the board's normal and the line of sight). ``corners_px`` holds
    the pixels of the fitted corners; ``tracked`` says the estimate came from
    the previous one.
    """

    status: str
    reason: str = ""
    T_base_board: np.ndarray | None = None
    square_m: float = 0.0
    corners: int = 0
    residual_m: float = math.nan
    contrast: float = 0.0
    view_angle_deg: float = math.nan
    stamp: float = 0.0
    corners_px: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    tracked: bool = False

    @property
    def found(self) -> bool:
        return self.status == FOUND

    @property
    def centre(self) -> np.ndarray:
        """The board's centre (top surface) in the base frame."""
        return self._pose()[:3, 3].copy()

    @property
    def normal(self) -> np.ndarray:
        """The board's upward normal in the base frame."""
        return self._pose()[:3, 2].copy()

    def _pose(self) -> np.ndarray:
        if self.T_base_board is None:
            raise ValueError(f"no board pose: {self.status} ({self.reason})")
        return self.T_base_board

    def to_board(self, points_base: np.ndarray) -> np.ndarray:
        """Base-frame points (N, 3) in the board frame (z is the height above the board)."""
        T = self._pose()
        return (np.asarray(points_base, dtype=float) - T[:3, 3]) @ T[:3, :3]

    def to_base(self, points_board: np.ndarray) -> np.ndarray:
        """Board-frame points (N, 3) in the base frame."""
        T = self._pose()
        return np.asarray(points_board, dtype=float) @ T[:3, :3].T + T[:3, 3]

    def square_centre(self, square: int | str) -> np.ndarray:
        """The centre of a square on the board's surface, base frame (3,)."""
        f, r = _SQUARE_FR[square_index(square)]
        return self.to_base(np.array([[(f - 3.5) * self.square_m, (r - 3.5) * self.square_m, 0.0]]))[0]

    def square_centres(self) -> np.ndarray:
        """All 64 square centres (64, 3), base frame, in python-chess order."""
        board = np.zeros((64, 3))
        board[:, :2] = (_SQUARE_FR - 3.5) * self.square_m
        return self.to_base(board)

    def corner_points(self) -> np.ndarray:
        """The 49 inner corners (49, 3), base frame; row k is file corner k % 7, rank corner k // 7."""
        board = np.zeros((49, 3))
        board[:, :2] = (_CORNER_IDX - 3.0) * self.square_m
        return self.to_base(board)

    def square_of(self, points_base: np.ndarray) -> np.ndarray:
        """The square (0..63) under each base-frame point, -1 off the board."""
        xy = self.to_board(points_base)[:, :2] / self.square_m + 4.0
        f, r = np.floor(xy[:, 0]).astype(int), np.floor(xy[:, 1]).astype(int)
        inside = (f >= 0) & (f < 8) & (r >= 0) & (r < 8)
        return np.where(inside, r * 8 + f, -1)

    def flipped(self) -> BoardEstimate:
        """The same board turned half a turn about its normal (a1 and h8 swap)."""
        T = self._pose() @ np.diag([-1.0, -1.0, 1.0, 1.0])
        return dataclasses.replace(self, T_base_board=T)

    def yaw(self) -> float:
        """The board's yaw in the base frame as the simulated sets define it (0 when rank 1 faces the robot, file a on its left)."""
        x = self._pose()[:3, 0]
        return math.atan2(x[0], -x[1])

    def __repr__(self) -> str:
        if not self.found:
            return f"<BoardEstimate {self.status}: {self.reason}>"
        c = self.centre
        return (
            f"<BoardEstimate found at ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m, yaw {math.degrees(self.yaw()):.1f} deg, "
            f"square {self.square_m * 1000:.1f} mm, {self.corners}/49 corners, rms {self.residual_m * 1000:.1f} mm"
            f"{', tracked' if self.tracked else ''}>"
        )


# -- image side ------------------------------------------------------------------------


def grey_image(rgb: np.ndarray) -> np.ndarray:
    """Float32 luma (0-255) of an RGB uint8 image."""
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)


def saddle_points(
    grey: np.ndarray,
    *,
    sigma_px: float = 1.5,
    nms_px: int = 7,
    min_response: float = 150.0,
    relative: float = 0.08,
    max_points: int = 400,
    min_x_score: float = 0.5,
    roi: tuple[int, int, int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """X-corner candidates of a grey image: (N, 2) sub-pixel (u, v) and their saddle responses.

    The response is ``Ixy^2 - Ixx Iyy`` of the image smoothed with a Gaussian
    of ``sigma_px``: positive at saddles, near zero on edges and flat areas,
    negative at blobs. A candidate is a local maximum in an ``nms_px`` square
    whose response exceeds ``min_response`` and ``relative`` times the 20th
    strongest; it is refined to sub-pixel and kept if the ring of pixels
    around it looks like an X-corner (``min_x_score``, see
    :func:`_x_corner_score`). ``roi`` is (u0, v0, u1, v1) to search only part of the image.
    """
    u0, v0 = 0, 0
    if roi is not None:
        u0, v0, u1, v1 = roi
        grey = grey[v0:v1, u0:u1]
    if grey.shape[0] < 2 * nms_px or grey.shape[1] < 2 * nms_px:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    g = cv2.GaussianBlur(grey, (0, 0), sigma_px)
    gxx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3)
    gyy = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3)
    gxy = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3)
    response = gxy * gxy - gxx * gyy
    border = nms_px
    response[:border, :] = 0
    response[-border:, :] = 0
    response[:, :border] = 0
    response[:, -border:] = 0
    peaks = (response >= cv2.dilate(response, np.ones((nms_px, nms_px), np.uint8))) & (response > min_response)
    vs, us = np.nonzero(peaks)
    values = response[vs, us]
    if len(values) == 0:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    strong = np.sort(values)[::-1][min(19, len(values) - 1)]
    keep = values > relative * strong
    us, vs, values = us[keep], vs[keep], values[keep]
    order = np.argsort(-values)[:max_points]
    points = np.stack([us[order], vs[order]], axis=1).astype(np.float32)
    x_like = _x_corner_score(g, points) >= min_x_score
    points, values = points[x_like], values[order][x_like]
    if len(points) == 0:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 10, 0.02)
    points = np.asarray(cv2.cornerSubPix(g, points.reshape(-1, 1, 2), (3, 3), (-1, -1), criteria), np.float32).reshape(-1, 2)
    points[:, 0] += u0
    points[:, 1] += v0
    return points, values


_RING = np.arange(16) * 2 * np.pi / 16


def _x_corner_score(g: np.ndarray, points: np.ndarray, radius: float = 3.0) -> np.ndarray:
    """How much a ring of 16 samples around each point looks like an X-corner, 0..1.

    Around an X-corner the intensity goes light, dark, light, dark and is
    point-symmetric, so the ring's second harmonic dominates; an edge, a
    T-junction or a blob puts its energy in the first. The score is the second
    harmonic's share of the non-constant spectrum.
    """
    if len(points) == 0:
        return np.zeros(0)
    mx = (points[:, :1] + radius * np.cos(_RING)[None, :]).astype(np.float32)
    my = (points[:, 1:] + radius * np.sin(_RING)[None, :]).astype(np.float32)
    ring = cv2.remap(g, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    spectrum = np.abs(np.fft.rfft(ring, axis=1))
    return spectrum[:, 2] / (spectrum[:, 1:].sum(axis=1) + 1e-6)


# -- geometry helpers --------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Camera:
    K: np.ndarray
    T: np.ndarray  # T_base_camera
    width: int
    height: int

    @classmethod
    def of(cls, frame: RGBDFrame) -> _Camera:
        return cls(frame.K, frame.T_base_camera, frame.width, frame.height)

    @property
    def centre(self) -> np.ndarray:
        return self.T[:3, 3]

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit-free ray directions (N, 3) in the base frame through pixels (N, 2)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        K = self.K
        optical = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))], axis=1)
        return optical @ self.T[:3, :3].T

    def lift(self, uv: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Base-frame points of pixels (N, 2) at optical depths z (N,)."""
        return self.centre + self.rays(uv) * np.asarray(z, dtype=float)[:, None]

    def intersect(self, uv: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
        """Where the rays through pixels meet the plane n.p + d = 0 (N, 3)."""
        rays = self.rays(uv)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(normal @ self.centre + offset) / (rays @ normal)
        return self.centre + rays * t[:, None]

    def project(self, points: np.ndarray) -> np.ndarray:
        K = self.K
        return project(points, Intrinsics(self.width, self.height, K[0, 0], K[1, 1], K[0, 2], K[1, 2]), self.T)

    def depth_of(self, points: np.ndarray) -> np.ndarray:
        """Optical z of base-frame points."""
        return (np.asarray(points, dtype=float) - self.centre) @ self.T[:3, 2]


def _patch_depth(depth: np.ndarray, uv: np.ndarray, radius: int = 2) -> np.ndarray:
    """Median valid depth in a (2r+1)^2 patch around each pixel (NaN where the patch has none)."""
    h, w = depth.shape
    offsets = np.arange(-radius, radius + 1)
    cols = np.clip(np.rint(uv[:, 0]).astype(int)[:, None, None] + offsets[None, None, :], 0, w - 1)
    rows = np.clip(np.rint(uv[:, 1]).astype(int)[:, None, None] + offsets[None, :, None], 0, h - 1)
    patches = depth[rows, cols].reshape(len(uv), -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(patches, axis=1)


def _fit_plane_lsq(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least squares: the normal is the scatter matrix's eigenvector of least eigenvalue."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal = vectors[:, 0]
    return normal, -float(normal @ centroid)


def fit_plane_ransac(points: np.ndarray, threshold: float, rng: np.random.Generator, iterations: int = 150) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The plane most points lie within ``threshold`` of: (unit normal, offset, inlier mask), refined by least squares.

    All hypotheses are drawn and scored at once (an iterations x N distance
    matrix), so the search is a handful of array operations.
    """
    n = len(points)
    if n < 3:
        return None
    idx = rng.integers(0, n, size=(iterations, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        return None
    normals = normals[good] / norms[good, None]
    offsets = -np.einsum("ij,ij->i", normals, a[good])
    distances = np.abs(points @ normals.T + offsets)
    counts = (distances < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = distances[:, best] < threshold
    if inliers.sum() < 3:
        return None
    normal, offset = _fit_plane_lsq(points[inliers])
    inliers = np.abs(points @ normal + offset) < threshold
    if inliers.sum() >= 3:
        normal, offset = _fit_plane_lsq(points[inliers])
    return normal, offset, inliers


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane, e1 x e2 = normal."""
    seed = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = seed - normal * (seed @ normal)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def _similarity_fit(ij: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares q = s R(theta) ij + t; returns (a, b) = s (cos, sin) and t, so q_x = a i - b j + tx."""
    n = len(ij)
    M = np.zeros((2 * n, 4))
    M[0::2, 0], M[0::2, 1], M[0::2, 2] = ij[:, 0], -ij[:, 1], 1.0
    M[1::2, 0], M[1::2, 1], M[1::2, 3] = ij[:, 1], ij[:, 0], 1.0
    solution, *_ = np.linalg.lstsq(M, q.reshape(-1), rcond=None)
    return solution[:2], solution[2:]


def _apply_similarity(ab: np.ndarray, t: np.ndarray, ij: np.ndarray) -> np.ndarray:
    a, b = ab
    return np.stack([a * ij[:, 0] - b * ij[:, 1], b * ij[:, 0] + a * ij[:, 1]], axis=1) + t


def _invert_similarity(ab: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    a, b = ab
    s2 = a * a + b * b
    d = q - t
    return np.stack([a * d[:, 0] + b * d[:, 1], -b * d[:, 0] + a * d[:, 1]], axis=1) / s2


def _fit_lattice(q: np.ndarray, square_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """A square lattice through most of the 2-D points: (ab, t, integer indices (N, 2), inlier mask)."""
    n = len(q)
    if n < 6:
        return None
    s_min, s_max = square_range
    distances = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=2)
    np.fill_diagonal(distances, np.inf)
    k = min(4, n - 1)
    neighbours = np.argpartition(distances, k - 1, axis=1)[:, :k]
    vectors = (q[neighbours] - q[:, None, :]).reshape(-1, 2)
    lengths = np.linalg.norm(vectors, axis=1)
    ok = (lengths > 0.7 * s_min) & (lengths < 1.3 * s_max)
    if ok.sum() < 6:
        return None
    vectors, lengths = vectors[ok], lengths[ok]
    phase = np.mod(4.0 * np.arctan2(vectors[:, 1], vectors[:, 0]), 2 * np.pi)
    hist, _ = np.histogram(phase, bins=72, range=(0, 2 * np.pi))
    smooth = hist + 0.5 * (np.roll(hist, 1) + np.roll(hist, -1))
    peak = (np.argmax(smooth) + 0.5) * 2 * np.pi / 72
    near = np.abs(np.angle(np.exp(1j * (phase - peak)))) < np.radians(40)
    theta = np.angle(np.mean(np.exp(1j * phase[near]))) / 4.0
    aligned = near & (np.abs(np.angle(np.exp(1j * (phase - 4 * theta)))) < np.radians(40))
    if aligned.sum() < 4:
        return None
    # nearest neighbours along an axis are one square apart; diagonal ones (sqrt 2) are not aligned
    lengths = lengths[aligned]
    hist, edges = np.histogram(np.log(lengths), bins=40, range=(math.log(0.7 * s_min), math.log(1.3 * s_max)))
    mode = math.exp(0.5 * (edges[np.argmax(hist)] + edges[np.argmax(hist) + 1]))
    s = float(np.median(lengths[np.abs(lengths / mode - 1.0) < 0.15]))
    if not s_min * 0.7 < s < s_max * 1.3:
        return None
    ab = np.array([s * math.cos(theta), s * math.sin(theta)])
    u = _invert_similarity(ab, np.zeros(2), q)
    offset = np.angle(np.mean(np.exp(2j * np.pi * u), axis=0)) / (2 * np.pi)
    t = _apply_similarity(ab, np.zeros(2), offset[None, :])[0]
    inliers = np.zeros(n, bool)
    ij = np.zeros((n, 2), int)
    for tolerance in (0.22, 0.22, 0.2):
        u = _invert_similarity(ab, t, q)
        ij = np.rint(u).astype(int)
        inliers = np.all(np.abs(u - ij) < tolerance, axis=1)
        if inliers.sum() < 4:
            return None
        ab, t = _similarity_fit(ij[inliers].astype(float), q[inliers])
    return ab, t, ij, inliers


# -- the locator ---------------------------------------------------------------------------


class BoardLocator:
    """Finds the chessboard in RGB-D frames. Parameters only in ``__init__``; see :meth:`locate`.

    ``near_side`` is which colour's first rank faces the robot (``"white"``:
    rank 1 nearest ``robot_xy``). ``square_range_m`` bounds the square size
    searched for; ``max_view_angle_deg`` is the most oblique view (between the
    board's normal and the line of sight) at which squares are still judged;
    ``min_square_px`` the smallest foreshortened square that is. A search
    needs ``min_corners`` inner corners on the template, a light/dark
    ``min_contrast`` (grey levels) and a best 8 x 8 window that beats every
    other placement by ``min_margin_squares`` squares' worth of pattern
    support (see :func:`_window_support`), else it answers ``cannot_tell``:
    when most of the board is hidden, the visible part may fit several
    places. ``seed`` seeds the RANSAC, so a frame always gives the same answer.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        near_side: str = "white",
        robot_xy: tuple[float, float] = (0.0, 0.0),
        square_range_m: tuple[float, float] = (0.02, 0.09),
        max_view_angle_deg: float = 72.0,
        min_square_px: float = 7.0,
        min_corners: int = 10,
        min_contrast: float = 12.0,
        min_margin_squares: float = 3.0,
        sigma_px: float = 1.5,
    ) -> None:
        if near_side not in ("white", "black"):
            raise ValueError(f"near_side is 'white' or 'black', not {near_side!r}")
        self.seed = seed
        self.near_side = near_side
        self.robot_xy = robot_xy
        self.square_range_m = square_range_m
        self.max_view_angle_deg = max_view_angle_deg
        self.min_square_px = min_square_px
        self.min_corners = min_corners
        self.min_contrast = min_contrast
        self.min_margin_squares = min_margin_squares
        self.sigma_px = sigma_px

    # -- public -----------------------------------------------------------------------

    def locate(self, frame: RGBDFrame, previous: BoardEstimate | None = None) -> BoardEstimate:
        """The board in ``frame``; starts from ``previous`` (a found estimate) when given. Never raises on what it sees."""
        if frame.depth is None:
            return BoardEstimate(CANNOT_TELL, f"camera {frame.camera!r} gives no depth", stamp=frame.stamp)
        camera = _Camera.of(frame)
        grey = grey_image(frame.rgb)
        if previous is not None and previous.found:
            tracked = self._track(frame, camera, grey, previous)
            if tracked is not None:
                return tracked
        return self._search(frame, camera, grey)

    # -- full search -------------------------------------------------------------------

    def _search(self, frame: RGBDFrame, camera: _Camera, grey: np.ndarray) -> BoardEstimate:
        rng = np.random.default_rng(self.seed)
        uv, _ = saddle_points(grey, sigma_px=self.sigma_px)
        z = _patch_depth(frame.depth, uv) if len(uv) else np.zeros(0)
        valid = np.isfinite(z)
        uv, z = uv[valid], z[valid]
        if len(uv) < self.min_corners:
            return self._nothing(frame, camera, rng, f"only {len(uv)} corner-like points in the image")
        points = camera.lift(uv, z)
        plane = fit_plane_ransac(points, 0.012, rng)
        if plane is None or plane[2].sum() < self.min_corners:
            return self._nothing(frame, camera, rng, "no plane holds enough corner-like points")
        normal, offset, on_plane = plane
        if normal @ camera.centre + offset < 0:
            normal, offset = -normal, -offset
        uv = uv[on_plane]
        oblique = self._too_oblique(camera, normal, offset, points[on_plane].mean(axis=0), 0.05, frame)
        if oblique is not None:
            return oblique
        e1, e2 = _plane_basis(normal)
        lifted = camera.intersect(uv, normal, offset)
        origin = lifted.mean(axis=0)
        q = np.stack([(lifted - origin) @ e1, (lifted - origin) @ e2], axis=1)
        lattice = _fit_lattice(q, self.square_range_m)
        if lattice is None or lattice[3].sum() < self.min_corners:
            count = 0 if lattice is None else int(lattice[3].sum())
            return BoardEstimate(NOT_FOUND, f"no chessboard grid among the corners ({count} on a lattice)", stamp=frame.stamp)
        ab, t, ij, inliers = lattice
        uv, q, ij = uv[inliers], q[inliers], ij[inliers]
        # one candidate per lattice point: the one nearest to it
        error = np.linalg.norm(_invert_similarity(ab, t, q) - ij, axis=1)
        order = np.lexsort((error, ij[:, 1], ij[:, 0]))
        _, first = np.unique(ij[order], axis=0, return_index=True)
        keep = order[first]
        uv, q, ij = uv[keep], q[keep], ij[keep]
        square = float(np.hypot(*ab))
        if not self.square_range_m[0] <= square <= self.square_range_m[1]:
            return BoardEstimate(NOT_FOUND, f"a grid of {square * 1000:.0f} mm squares is no chessboard", stamp=frame.stamp)
        oblique = self._too_oblique(camera, normal, offset, origin, square, frame)
        if oblique is not None:
            return oblique

        # every 7 x 7 window of inner corners the inliers could belong to
        lo = ij.min(axis=0)
        span = ij.max(axis=0) - lo + 1
        grid = np.zeros((span[0] + 12, span[1] + 12), int)
        np.add.at(grid, (ij[:, 0] - lo[0] + 6, ij[:, 1] - lo[1] + 6), 1)
        summed = np.pad(grid.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
        counts = summed[7:, 7:] - summed[:-7, 7:] - summed[7:, :-7] + summed[:-7, :-7]  # window starting at index (a, b)
        best = counts.max()
        if best < self.min_corners:
            return BoardEstimate(CANNOT_TELL, f"only {best} board corners visible", stamp=frame.stamp)
        starts = np.argwhere(counts >= max(self.min_corners, 0.6 * best)) + lo - 6  # (i0, j0) lattice index of window corner 0
        # light/dark pattern of every lattice square the candidate windows touch
        cell_lo = starts.min(axis=0) - 1
        cell_hi = starts.max(axis=0) + 7
        ci, cj = np.meshgrid(np.arange(cell_lo[0], cell_hi[0]), np.arange(cell_lo[1], cell_hi[1]), indexing="ij")
        cells = np.stack([ci.ravel(), cj.ravel()], axis=1)
        values = self._cell_values(frame, camera, normal, offset, origin, e1, e2, ab, t, cells).reshape(ci.shape)
        windows = np.lib.stride_tricks.sliding_window_view(values, (8, 8))
        first = starts - 1 - cell_lo
        blocks = windows[first[:, 0], first[:, 1]]
        support, light_first = _window_support(blocks)
        order = np.argsort(-support)
        choice = int(order[0])
        i0, j0 = starts[choice]
        contrast = 2.0 * abs(float(_checker_scores(blocks[choice : choice + 1])[0]))
        if not contrast >= self.min_contrast or support[choice] <= 0:
            return BoardEstimate(CANNOT_TELL, f"a grid of corners without a light/dark square pattern (contrast {contrast:.0f})", stamp=frame.stamp)
        if len(order) > 1 and support[choice] - support[order[1]] < self.min_margin_squares:
            return BoardEstimate(
                CANNOT_TELL, f"the visible part of the grid fits more than one place on the board ({int(best)} corners seen)", stamp=frame.stamp
            )
        score = 1.0 if light_first[choice] else -1.0
        di, dj = ij[:, 0] - i0, ij[:, 1] - j0
        inside = (di >= 0) & (di < 7) & (dj >= 0) & (dj < 7)
        di, dj, uv = di[inside], dj[inside], uv[inside]
        # a1 is dark: the window's (0, 0) cell dark means files run along i, else along j (ranks against i)
        fr = np.stack([di, dj], axis=1) if score < 0 else np.stack([dj, 6 - di], axis=1)
        estimate = self._finish(frame, camera, uv, fr, normal, offset, tracked=False)
        if estimate is None:
            return BoardEstimate(CANNOT_TELL, "the board's corners do not fit the template", stamp=frame.stamp)
        return estimate

    def _nothing(self, frame: RGBDFrame, camera: _Camera, rng: np.random.Generator, reason: str) -> BoardEstimate:
        """No corners to speak of: not found, unless the surface in view is seen too obliquely to tell."""
        cloud = frame.point_cloud(stride=8)
        if len(cloud) >= 50:
            plane = fit_plane_ransac(cloud, 0.01, rng, iterations=100)
            if plane is not None and plane[2].mean() > 0.3:
                normal, offset, inliers = plane
                if normal @ camera.centre + offset < 0:
                    normal, offset = -normal, -offset
                oblique = self._too_oblique(camera, normal, offset, cloud[inliers].mean(axis=0), 0.05, frame)
                if oblique is not None:
                    return oblique
        return BoardEstimate(NOT_FOUND, reason, stamp=frame.stamp)

    def _too_oblique(self, camera: _Camera, normal: np.ndarray, offset: float, point: np.ndarray, square: float, frame: RGBDFrame) -> BoardEstimate | None:
        sight = point - camera.centre
        distance = float(np.linalg.norm(sight))
        cosine = abs(float(normal @ sight)) / max(distance, 1e-9)
        angle = math.degrees(math.acos(min(1.0, cosine)))
        square_px = camera.K[0, 0] * square / max(distance, 1e-9) * cosine
        if angle > self.max_view_angle_deg:
            return BoardEstimate(
                CANNOT_TELL, f"the surface is seen at {angle:.0f} deg from its normal, too oblique to judge squares", view_angle_deg=angle, stamp=frame.stamp
            )
        if square_px < self.min_square_px:
            return BoardEstimate(CANNOT_TELL, f"squares would be {square_px:.1f} px, too small to judge", view_angle_deg=angle, stamp=frame.stamp)
        return None

    def _cell_values(
        self,
        frame: RGBDFrame,
        camera: _Camera,
        normal: np.ndarray,
        offset: float,
        origin: np.ndarray,
        e1: np.ndarray,
        e2: np.ndarray,
        ab: np.ndarray,
        t: np.ndarray,
        cells: np.ndarray,
    ) -> np.ndarray:
        """Median grey of the visible board surface in each lattice cell (cell (i, j) spans lattice [i, i+1] x [j, j+1])."""
        ox, oy = np.meshgrid(_SAMPLE_OFFSETS, _SAMPLE_OFFSETS, indexing="ij")
        lattice = (cells[:, None, :] + np.stack([ox.ravel(), oy.ravel()], axis=1)[None, :, :]).reshape(-1, 2)
        q = _apply_similarity(ab, t, lattice)
        points = origin + q[:, :1] * e1 + q[:, 1:] * e2
        return _median_rows(_visible_grey(frame, camera, points).reshape(len(cells), -1))

    # -- tracking ---------------------------------------------------------------------------

    def _track(self, frame: RGBDFrame, camera: _Camera, grey: np.ndarray, previous: BoardEstimate) -> BoardEstimate | None:
        """Refit from the previous pose: saddles near the predicted corners, matched, fitted, matched again tighter.

        None (so the caller searches afresh) when too few corners match or
        they fit the template worse than a well-seen board does.
        """
        predicted = camera.project(previous.corner_points())
        if not np.all(np.isfinite(predicted)):
            return None
        step_px = float(np.median(np.linalg.norm(np.diff(predicted.reshape(7, 7, 2), axis=1), axis=2)))
        margin = int(2 * step_px) + 8
        u0, v0 = np.floor(predicted.min(axis=0)).astype(int) - margin
        u1, v1 = np.ceil(predicted.max(axis=0)).astype(int) + margin
        roi = (max(0, u0), max(0, v0), min(frame.width, u1), min(frame.height, v1))
        uv, _ = saddle_points(grey, sigma_px=self.sigma_px, roi=roi)
        if len(uv) < self.min_corners:
            return None
        T = previous.T_base_board
        assert T is not None  # a found estimate has a pose
        normal, offset = T[:3, 2], -float(T[:3, 2] @ T[:3, 3])
        for radius in (0.45, 0.25):
            distances = np.linalg.norm(predicted[:, None, :] - uv[None, :, :], axis=2)
            nearest = np.argmin(distances, axis=1)
            close = distances[np.arange(49), nearest] < radius * step_px
            used, first = np.unique(nearest[close], return_index=True)  # one candidate per corner and vice versa
            rows = np.flatnonzero(close)[first]
            if len(rows) < self.min_corners:
                return None
            if radius > 0.25:  # a quick fit on the previous plane, to predict the corners again
                again = self._quick_prediction(camera, uv[used], _CORNER_IDX[rows], normal, offset)
                if again is None:
                    return None
                predicted = again
        estimate = self._finish(frame, camera, uv[used], _CORNER_IDX[rows], normal, offset, tracked=True, square_hint=previous.square_m)
        if estimate is None or estimate.residual_m > 0.06 * estimate.square_m:
            return None
        if not self._window_holds(frame, camera, estimate):
            return None  # the board moved by about a square: the lattice matched, the 8 x 8 window did not
        return estimate

    def _window_holds(self, frame: RGBDFrame, camera: _Camera, estimate: BoardEstimate) -> bool:
        """Whether the tracked 8 x 8 window fits the light/dark squares at least as well as the windows a square off.

        Corners are a lattice: tracking from the previous pose matches them just
        as well when the board has been moved by a whole square. The squares'
        shades are not: a window shifted off the board takes in the frame or the
        table, so it is checked against its eight neighbours a square away.
        """
        s = estimate.square_m
        offsets = (np.arange(4) - 1.5) / 4.0 * 0.6 * s  # 4 x 4 samples in the middle 60 % of a cell
        du, dv = np.meshgrid(offsets, offsets, indexing="ij")
        ci, cj = np.meshgrid(np.arange(-1, 9), np.arange(-1, 9), indexing="ij")  # 10 x 10 cells around the board
        x = (ci.ravel()[:, None] - 3.5) * s + du.ravel()[None, :]
        y = (cj.ravel()[:, None] - 3.5) * s + dv.ravel()[None, :]
        points = estimate.to_base(np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1))
        values = _median_rows(_visible_grey(frame, camera, points).reshape(100, -1)).reshape(10, 10)
        blocks = np.lib.stride_tricks.sliding_window_view(values, (8, 8)).reshape(9, 8, 8)
        support, _ = _window_support(blocks)
        return bool(support[4] >= support.max() - 0.5 * self.min_margin_squares)

    @staticmethod
    def _quick_prediction(camera: _Camera, uv: np.ndarray, fr: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray | None:
        """The 49 corners' pixels after a similarity fit of the matched corners on a known plane."""
        e1, e2 = _plane_basis(normal)
        lifted = camera.intersect(uv, normal, offset)
        origin = lifted.mean(axis=0)
        q = np.stack([(lifted - origin) @ e1, (lifted - origin) @ e2], axis=1)
        ab, t = _similarity_fit((fr - 3.0).astype(float), q)
        corners = _apply_similarity(ab, t, (_CORNER_IDX - 3.0).astype(float))
        predicted = camera.project(origin + corners[:, :1] * e1 + corners[:, 1:] * e2)
        return predicted if np.all(np.isfinite(predicted)) else None

    # -- shared ending -------------------------------------------------------------------------

    def _finish(
        self,
        frame: RGBDFrame,
        camera: _Camera,
        uv: np.ndarray,
        fr: np.ndarray,
        normal: np.ndarray,
        offset: float,
        *,
        tracked: bool,
        square_hint: float | None = None,
    ) -> BoardEstimate | None:
        """Refine the plane on the board's own depth pixels, lift the corners onto it and fit the template."""
        template = (fr - 3.0).astype(float)
        for _ in range(1 if tracked else 2):
            e1, e2 = _plane_basis(normal)
            lifted = camera.intersect(uv, normal, offset)
            origin = lifted.mean(axis=0)
            q = np.stack([(lifted - origin) @ e1, (lifted - origin) @ e2], axis=1)
            ab, t = _similarity_fit(template, q)
            residual = np.linalg.norm(_apply_similarity(ab, t, template) - q, axis=1)
            square = float(np.hypot(*ab))
            keep = residual < 0.2 * square
            if keep.sum() < self.min_corners:
                return None
            uv, template = uv[keep], template[keep]
            ab, t = _similarity_fit(template, q[keep])
            square = float(np.hypot(*ab))
            centre = origin + t[0] * e1 + t[1] * e2
            x_axis = (ab[0] * e1 + ab[1] * e2) / square
            y_axis = np.cross(normal, x_axis)
            refined = self._refine_plane(frame, camera, normal, offset, centre, x_axis, y_axis, square)
            if refined is None:
                break
            normal, offset = refined
        e1, e2 = _plane_basis(normal)
        lifted = camera.intersect(uv, normal, offset)
        origin = lifted.mean(axis=0)
        q = np.stack([(lifted - origin) @ e1, (lifted - origin) @ e2], axis=1)
        ab, t = _similarity_fit(template, q)
        square = float(np.hypot(*ab))
        if not self.square_range_m[0] * 0.9 <= square <= self.square_range_m[1] * 1.1:
            return None
        if square_hint is not None and abs(square - square_hint) > 0.1 * square_hint:
            return None
        residual = np.linalg.norm(_apply_similarity(ab, t, template) - q, axis=1)
        centre = origin + t[0] * e1 + t[1] * e2
        x_axis = (ab[0] * e1 + ab[1] * e2) / square
        y_axis = np.cross(normal, x_axis)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x_axis, y_axis, normal, centre
        sight = centre - camera.centre
        angle = math.degrees(math.acos(min(1.0, abs(float(normal @ sight)) / float(np.linalg.norm(sight)))))
        estimate = BoardEstimate(FOUND, "", T, square, len(template), float(np.sqrt(np.mean(residual**2))), 0.0, angle, frame.stamp, uv.copy(), tracked)
        contrast = self._contrast(frame, camera, estimate)
        estimate = dataclasses.replace(estimate, contrast=contrast)
        if not tracked:
            towards_robot = np.array([self.robot_xy[0], self.robot_xy[1], centre[2]]) - centre
            rank_one_near = float(y_axis @ towards_robot) < 0
            if rank_one_near != (self.near_side == "white"):
                estimate = estimate.flipped()
        if not contrast >= self.min_contrast:
            return None
        return estimate

    def _refine_plane(
        self, frame: RGBDFrame, camera: _Camera, normal: np.ndarray, offset: float, centre: np.ndarray, x_axis: np.ndarray, y_axis: np.ndarray, square: float
    ) -> tuple[np.ndarray, float] | None:
        """Least squares on depth pixels over the 8 x 8 squares that lie within 6 mm of the plane (pieces stand above it).

        The pixels are those of a 40 x 40 grid of points spread over the
        squares, which is plenty for three parameters and costs little.
        """
        steps = (np.arange(_PLANE_GRID) + 0.5) / _PLANE_GRID * 7.8 - 3.9
        gx, gy = np.meshgrid(steps * square, steps * square)
        points = centre + gx.reshape(-1, 1) * x_axis + gy.reshape(-1, 1) * y_axis
        uv = camera.project(points)
        inside = np.all(np.isfinite(uv), axis=1)
        cols = np.rint(np.where(inside, uv[:, 0], -1)).astype(int)
        rows = np.rint(np.where(inside, uv[:, 1], -1)).astype(int)
        inside &= (cols >= 0) & (cols < frame.width) & (rows >= 0) & (rows < frame.height)
        cols, rows = cols[inside], rows[inside]
        z = frame.depth[rows, cols]
        ok = np.isfinite(z)
        if ok.sum() < 50:
            return None
        points = camera.lift(np.stack([cols[ok], rows[ok]], axis=1), z[ok])
        for tolerance in (0.010, 0.006):
            near = np.abs(points @ normal + offset) < tolerance
            if near.sum() < 50:
                return None
            new_normal, new_offset = _fit_plane_lsq(points[near])
            if new_normal @ normal < 0:
                new_normal, new_offset = -new_normal, -new_offset
            normal, offset = new_normal, new_offset
        return normal, offset

    def _contrast(self, frame: RGBDFrame, camera: _Camera, estimate: BoardEstimate) -> float:
        """Mean grey of light minus dark squares (visible surface only), with a1 taken as dark: negative if it is not."""
        ox, oy = np.meshgrid(_SAMPLE_OFFSETS - 0.5, _SAMPLE_OFFSETS - 0.5, indexing="ij")
        offsets = np.stack([ox.ravel(), oy.ravel()], axis=1)
        board = np.zeros((64 * len(offsets), 3))
        board[:, :2] = ((_SQUARE_FR[:, None, :] - 3.5) + offsets[None, :, :]).reshape(-1, 2) * estimate.square_m
        values = _median_rows(_visible_grey(frame, camera, estimate.to_base(board)).reshape(64, -1))
        block = values.reshape(8, 8).T  # [file, rank]
        return float(-2.0 * _checker_scores(block[None])[0])

    # -- conveniences -------------------------------------------------------------------------

    def __repr__(self) -> str:
        return f"BoardLocator(seed={self.seed}, near_side={self.near_side!r})"


def _visible_grey(frame: RGBDFrame, camera: _Camera, points: np.ndarray) -> np.ndarray:
    """Grey level at the pixel of each board-surface point, NaN where the point is hidden (depth in front of it) or outside the image."""
    uv = camera.project(points)
    expected = camera.depth_of(points)
    inside = np.all(np.isfinite(uv), axis=1)
    cols = np.rint(np.where(inside, uv[:, 0], -1)).astype(int)
    rows = np.rint(np.where(inside, uv[:, 1], -1)).astype(int)
    inside &= (cols >= 0) & (cols < frame.width) & (rows >= 0) & (rows < frame.height)
    out = np.full(len(points), np.nan)
    c, r = cols[inside], rows[inside]
    measured = frame.depth[r, c]
    rgb = frame.rgb[r, c].astype(float)
    grey = rgb @ np.array([0.299, 0.587, 0.114])
    tolerance = np.maximum(0.006, 0.004 * expected[inside] ** 2)
    visible = np.isfinite(measured) & (np.abs(measured - expected[inside]) < tolerance)
    out[np.flatnonzero(inside)[visible]] = grey[visible]
    return out


def _median_rows(values: np.ndarray, min_valid: int = 3) -> np.ndarray:
    """Row medians ignoring NaN, NaN where fewer than ``min_valid`` are valid."""
    valid = np.isfinite(values).sum(axis=1)
    ordered = np.sort(np.where(np.isfinite(values), values, np.inf), axis=1)
    rows = np.arange(len(values))
    lower = ordered[rows, np.maximum(valid - 1, 0) // 2]
    upper = ordered[rows, np.minimum(valid // 2, values.shape[1] - 1)]
    with np.errstate(invalid="ignore"):
        medians = 0.5 * (lower + upper)
    medians[valid < max(min_valid, 1)] = np.nan
    return medians


_PARITY = np.where((np.add.outer(np.arange(8), np.arange(8)) % 2) == 0, 1.0, -1.0).reshape(64)


def _window_support(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How well each 8 x 8 block of cell values (n, 8, 8) looks like the 64 squares, and whether its cell (0, 0) is light.

    The block's two shades are the median greys of its two parities (cells
    with even and with odd i + j). A visible cell scores ``1 - |v - shade| / h``
    against the shade of its parity, clipped to [-1, 1], where ``h`` is half the
    difference of the shades: +1 for a square of the right shade, 0 half way,
    -1 for the other shade or worse. A frame, the table or the border around
    the squares, falling in half the cells of a row at the wrong shade, costs
    a window that strays off the board; a hidden cell (NaN: depth shows
    something in front of the board) costs nothing.
    """
    flat = blocks.reshape(len(blocks), 64)
    even = _median_rows(flat[:, _PARITY > 0], min_valid=1)
    odd = _median_rows(flat[:, _PARITY < 0], min_valid=1)
    half = np.maximum(np.nan_to_num(0.5 * np.abs(even - odd), nan=0.0), 4.0)
    shade = np.where(_PARITY[None, :] > 0, even[:, None], odd[:, None])
    score = np.clip(1.0 - np.abs(flat - shade) / half[:, None], -1.0, 1.0)
    return np.nan_to_num(score, nan=0.0).sum(axis=1), np.nan_to_num(even - odd, nan=0.0) > 0


def _checker_scores(blocks: np.ndarray) -> np.ndarray:
    """Half the light-minus-dark difference of each 8 x 8 block (n, 8, 8), signed: positive when cell (0, 0) is light.

    Unseen cells (NaN) count as zero, so a window that runs off the board
    scores less than the board itself.
    """
    flat = blocks.reshape(len(blocks), 64)
    middle = _median_rows(flat, min_valid=1)
    deviation = np.nan_to_num(flat - middle[:, None], nan=0.0)
    return deviation @ _PARITY / 64.0


class BoardTracker:
    """Follows the board from frame to frame: each :meth:`update` starts from the last pose found.

    ``lost_after`` frames in a row without the board forget the last pose, so
    the next search starts afresh.
    """

    def __init__(self, locator: BoardLocator | None = None, lost_after: int = 5) -> None:
        self.locator = locator or BoardLocator()
        self.lost_after = lost_after
        self.estimate: BoardEstimate | None = None
        self.misses = 0

    def update(self, frame: RGBDFrame) -> BoardEstimate:
        estimate = self.locator.locate(frame, self.estimate)
        if estimate.found:
            self.estimate, self.misses = estimate, 0
        else:
            self.misses += 1
            if self.misses >= self.lost_after:
                self.estimate = None
        return estimate

    def reset(self, estimate: BoardEstimate | None = None) -> None:
        self.estimate, self.misses = estimate, 0


_DEFAULT = BoardLocator()


def locate(frame: RGBDFrame, previous: BoardEstimate | None = None) -> BoardEstimate:
    """The board in ``frame`` with the default :class:`BoardLocator` (rank 1 nearest the robot)."""
    return _DEFAULT.locate(frame, previous)


def orient_by_position(frame: RGBDFrame, estimate: BoardEstimate, *, min_height_m: float = 0.012) -> BoardEstimate:
    """Turn the estimate half a turn if the initial position shows the lighter pieces on ranks 7-8.

    Compares the median brightness of what stands on ranks 1-2 with what
    stands on ranks 7-8 (depth points above the board, projected onto it).
    The estimate is returned unchanged when the board was not found or the
    two sides cannot be told apart.
    """
    if not estimate.found or frame.depth is None:
        return estimate
    points, pixels = frame.points_and_pixels(stride=2)
    local = estimate.to_board(points)
    above = (local[:, 2] > min_height_m) & (local[:, 2] < 0.2)
    rank = np.floor(local[:, 1] / estimate.square_m + 4.0)
    on_board = np.abs(local[:, 0]) < 4 * estimate.square_m
    grey = frame.rgb[pixels[:, 0], pixels[:, 1]].astype(float) @ np.array([0.299, 0.587, 0.114])
    near = above & on_board & (rank >= 0) & (rank < 2)
    far = above & on_board & (rank >= 6) & (rank < 8)
    if near.sum() < 20 or far.sum() < 20:
        return estimate
    return estimate.flipped() if np.median(grey[far]) > np.median(grey[near]) else estimate
