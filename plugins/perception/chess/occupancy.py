"""Occupancy and piece colour: which squares hold a piece, and whose, from the shoulder RGB-D frame.

Given where the board is (:class:`~.board.BoardEstimate`), everything that
stands on it shows up in depth as points above its plane. The module works in
the board frame, where "above" is simply z:

1. **Points.** Only the image region where the board and anything on it can
   appear is back-projected (a box over the board, one square wider on every
   side and ``max_piece_height_m`` tall); each point gets its height above the
   board and its place on it.
2. **Clusters.** Points from a few millimetres (``min_height_m``, or four
   sigma of the sensor's depth noise at that range if more) up to the
   tallest piece are dropped orthogonally onto a fine occupancy grid in the
   board frame (``cell_fraction`` of a square, about 4 mm); connected
   components of that grid (``cv2.connectedComponentsWithStats``) are the
   things standing on the board, and specks are dropped.
3. **Hand or arm.** Something is reaching over the board when points stand
   far above any piece over the board (or in front of it in the image), or
   when a cluster is wider than any piece's foot can be: the grid survives an
   erosion by a disc of ``hand_width_squares`` (1.1 squares; a piece's foot is
   at most 0.96). Both tests look only over the squares and a quarter square
   around them, so captured pieces or a bin beside the board do not count.
   Then the result is ``"paused"`` and :class:`ChessPerceiver` keeps the last
   state until it is gone.
4. **Squares.** A square is occupied when enough clustered points fall in
   its core (the middle ``core_fraction`` of it, so a neighbour's foot does
   not count) and they stand at least ``min_piece_height_m`` tall; "enough"
   is a fraction of the square's area in pixels at its distance, so the test
   does not depend on the range or the set's size.
5. **Colour.** :class:`ColourModel` is a 2-median (k-medians, k = 2) model in
   CIE Lab, fitted at the start of a game on the pixels of the pieces of the
   initial position: those on ranks 1-2 start the white median, those on
   ranks 7-8 the black one, then the medians are iterated over all pixels.
   Each occupied square is then white or black by the vote of its pixels
   (nearest median in L1), the share of the vote being the confidence.

Results are values, never exceptions: :class:`Occupancy` (the geometry) and
:class:`BoardState` (an 8 x 8 state, empty / white / black per square with a
confidence, or paused / board not found / cannot tell). Squares are numbered
as in python-chess (a1 = 0 ... h8 = 63).

What it holds:

* :class:`OccupancyDetector` -- ``measure(frame, estimate) -> Occupancy``.
* :class:`ColourModel` -- ``fit(frame, occupancy_or_estimate)``, ``predict(frame, occupancy)``.
* :class:`BoardState` -- the perceived state, ``placement()`` as a FEN field,
  ``compare(truth)`` for accuracies.
* :class:`ChessPerceiver` -- the game loop: ``start(frame)`` once on the
  initial position, then ``update(frame)`` per frame (board tracking,
  occupancy, colours, pausing while a hand is over the board).

Example::

    perceiver = ChessPerceiver()
    state = perceiver.start(first_frame)      # the initial position: fits the colours
    state = perceiver.update(frame)           # every frame after
    if state.status == "ok":
        print(state.placement())              # e.g. "PPPPPPPP/..." with P/p for white/black
"""

from __future__ import annotations

import dataclasses
import math

import chess
import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.api import BLACK, EMPTY, WHITE
from groundling.plugins.perception.chess.board import CANNOT_TELL, NOT_FOUND, BoardEstimate, BoardLocator, BoardTracker, orient_by_position

__all__ = [
    "BLACK",
    "CANNOT_TELL",
    "EMPTY",
    "NOT_FOUND",
    "OK",
    "PAUSED",
    "WHITE",
    "BoardState",
    "ChessPerceiver",
    "ColourModel",
    "Occupancy",
    "OccupancyDetector",
]

OK = "ok"
PAUSED = "paused"

_SQUARE_FR = np.stack([np.arange(64) % 8, np.arange(64) // 8], axis=1)
_K_AXIAL_PER_M = 1.425e-3  # a PrimeSense's axial noise, sigma = k z^2 (see the simulated camera model)


@dataclasses.dataclass(frozen=True, eq=False)
class Occupancy:
    """What stands on the board in one frame.

    ``status`` is ``"ok"``, ``"paused"`` (a hand or the arm over the board;
    ``reason`` says which test fired) or the board estimate's status when the
    board was not found. Per square (python-chess order): ``occupied``,
    ``confidence`` (0..1), ``points`` (clustered points in its core) and
    ``height_m`` (the tallest of them). ``pixel_rows``, ``pixel_cols`` and
    ``pixel_square`` list the image pixels of the points standing on each
    occupied square, for the colour model.
    """

    status: str
    reason: str = ""
    occupied: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64, bool))
    confidence: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64))
    points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64, int))
    height_m: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64))
    pixel_rows: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    pixel_cols: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    pixel_square: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    estimate: BoardEstimate | None = None
    stamp: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == OK

    def squares(self) -> list[str]:
        """Names of the occupied squares."""
        return [chess.square_name(int(i)) for i in np.flatnonzero(self.occupied)]

    def __repr__(self) -> str:
        return f"<Occupancy {self.status}{': ' + self.reason if self.reason else ''}, {int(self.occupied.sum())} occupied>"


class OccupancyDetector:
    """Measures occupancy from depth above the board; see the module docstring for the method. Parameters only here.

    Lengths are metres; ``*_fraction`` and ``*_squares`` are relative to the
    board's square size, so one detector serves every set.
    """

    def __init__(
        self,
        *,
        min_height_m: float = 0.010,
        noise_sigmas: float = 4.0,
        min_piece_height_m: float = 0.02,
        max_piece_height_m: float = 0.13,
        cell_fraction: float = 1 / 12,
        core_fraction: float = 0.8,
        min_area_fraction: float = 0.04,
        min_cluster_cells: int = 4,
        hand_width_squares: float = 1.1,
        margin_squares: float = 1.0,
        min_occluder_points: int = 40,
    ) -> None:
        self.min_height_m = min_height_m
        self.noise_sigmas = noise_sigmas
        self.min_piece_height_m = min_piece_height_m
        self.max_piece_height_m = max_piece_height_m
        self.cell_fraction = cell_fraction
        self.core_fraction = core_fraction
        self.min_area_fraction = min_area_fraction
        self.min_cluster_cells = min_cluster_cells
        self.hand_width_squares = hand_width_squares
        self.margin_squares = margin_squares
        self.min_occluder_points = min_occluder_points

    # how far from the centre (in squares) something wide or tall counts as over the board: the 8 x 8
    # squares and a quarter square more; beyond, in the margin, it only joins clusters
    _near_board = 4.25

    def measure(self, frame: RGBDFrame, estimate: BoardEstimate) -> Occupancy:
        """The occupancy of the board ``estimate`` in ``frame``; never raises on what it sees."""
        if not estimate.found:
            return Occupancy(estimate.status, estimate.reason, estimate=estimate, stamp=frame.stamp)
        if frame.depth is None:
            return Occupancy(CANNOT_TELL, f"camera {frame.camera!r} gives no depth", estimate=estimate, stamp=frame.stamp)
        s = estimate.square_m
        reach = (4.0 + self.margin_squares) * s
        K, T_cam = frame.K, frame.T_base_camera
        T_board = estimate.T_base_board

        # the image region of the box over the board (and its margin) up to the tallest piece
        box = np.array([[x, y, z] for x in (-reach, reach) for y in (-reach, reach) for z in (0.0, self.max_piece_height_m)])
        corners = estimate.to_base(box)
        optical = (corners - T_cam[:3, 3]) @ T_cam[:3, :3]
        if np.any(optical[:, 2] <= 0.05):
            return Occupancy(CANNOT_TELL, "the board is not in front of the camera", estimate=estimate, stamp=frame.stamp)
        u = K[0, 0] * optical[:, 0] / optical[:, 2] + K[0, 2]
        v = K[1, 1] * optical[:, 1] / optical[:, 2] + K[1, 2]
        u0, u1 = max(0, math.floor(u.min())), min(frame.width, math.ceil(u.max()) + 1)
        v0, v1 = max(0, math.floor(v.min())), min(frame.height, math.ceil(v.max()) + 1)
        if u1 - u0 < 8 or v1 - v0 < 8:
            return Occupancy(CANNOT_TELL, "the board is outside the image", estimate=estimate, stamp=frame.stamp)

        # back-project the region straight into the board frame, on the image grid (NaN depth stays NaN)
        z = frame.depth[v0:v1, u0:u1].astype(np.float32, copy=False)
        a = ((np.arange(u0, u1) - K[0, 2]) / K[0, 0]).astype(np.float32)[None, :]
        b = ((np.arange(v0, v1) - K[1, 2]) / K[1, 1]).astype(np.float32)[:, None]
        R = (T_board[:3, :3].T @ T_cam[:3, :3]).astype(np.float32)  # optical -> board
        origin = (T_board[:3, :3].T @ (T_cam[:3, 3] - T_board[:3, 3])).astype(np.float32)
        x = z * (R[0, 0] * a + (R[0, 1] * b + R[0, 2])) + origin[0]
        y = z * (R[1, 0] * a + (R[1, 1] * b + R[1, 2])) + origin[1]
        h = z * (R[2, 0] * a + (R[2, 1] * b + R[2, 2])) + origin[2]
        threshold = np.maximum(np.float32(self.min_height_m), np.float32(self.noise_sigmas * _K_AXIAL_PER_M) * z * z)
        with np.errstate(invalid="ignore"):
            above = (np.abs(x) < reach) & (np.abs(y) < reach) & (h > threshold)
        rows, cols = np.nonzero(above)
        x, y, h = x[rows, cols], y[rows, cols], h[rows, cols]
        rows, cols = rows + v0, cols + u0

        # something far taller than a piece over the board, or between the camera and the board
        # (beside the board, within the margin, things may stand: captured pieces, a bin)
        near = self._near_board * s
        tall = h > self.max_piece_height_m
        tall_over = tall & (np.abs(x) < near) & (np.abs(y) < near)
        if tall_over.sum() >= self.min_occluder_points:
            return self._paused(frame, estimate, f"{int(tall_over.sum())} points stand {self.max_piece_height_m * 100:.0f} cm or more above the board")
        in_front = self._occluders(frame, estimate, rows[tall], cols[tall])
        if in_front >= self.min_occluder_points:
            return self._paused(frame, estimate, f"{in_front} points hang between the camera and the board")

        # clusters on a fine grid in the board frame
        keep = ~tall
        px, py, ph = x[keep], y[keep], h[keep]
        prow, pcol = rows[keep], cols[keep]
        cell = self.cell_fraction * s
        n = math.ceil(2 * reach / cell)
        gx = np.clip(((px + reach) / cell).astype(int), 0, n - 1)
        gy = np.clip(((py + reach) / cell).astype(int), 0, n - 1)
        flat = gy * n + gx
        occupied_cells = (np.bincount(flat, minlength=n * n) > 0).astype(np.uint8).reshape(n, n)
        grid = cv2.morphologyEx(occupied_cells, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        _, labels, stats, _ = cv2.connectedComponentsWithStats(grid, connectivity=8)
        big = stats[:, cv2.CC_STAT_AREA] >= self.min_cluster_cells
        big[0] = False
        # a hand or an arm is wider than any piece's foot (and where it is wide, it is over the board)
        width = max(3, int(np.rint(self.hand_width_squares * s / cell)) | 1)
        core = cv2.erode(grid, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (width, width)))
        outside = int(np.rint((reach - near) / cell))
        if outside > 0:
            core[:outside, :] = 0
            core[-outside:, :] = 0
            core[:, :outside] = 0
            core[:, -outside:] = 0
        if core.any():
            where = np.argwhere(core)[0]
            return self._paused(
                frame,
                estimate,
                "something wider than a piece is over the board near "
                f"({(where[1] + 0.5) * cell - reach:.2f}, {(where[0] + 0.5) * cell - reach:.2f}) m (board frame)",
            )
        clustered = big[labels.reshape(-1)[flat]]

        # squares: clustered points in each square's core
        fx, fy = px / s + 4.0, py / s + 4.0
        file_, rank = np.floor(fx).astype(int), np.floor(fy).astype(int)
        on = clustered & (file_ >= 0) & (file_ < 8) & (rank >= 0) & (rank < 8)
        square = np.where(on, rank * 8 + file_, -1)
        half_core = self.core_fraction / 2
        in_core = on & (np.abs(fx - file_ - 0.5) < half_core) & (np.abs(fy - rank - 0.5) < half_core)
        counts = np.bincount(square[in_core], minlength=64)
        height = np.zeros(64)
        np.maximum.at(height, square[in_core], ph[in_core])
        needed = np.maximum(self.min_area_fraction * _square_areas_px(frame, estimate), 3.0)
        occupied = (counts >= needed) & (height >= self.min_piece_height_m)
        confidence = np.where(occupied, np.clip(counts / (2.0 * needed), 0.5, 1.0), np.clip(1.0 - counts / needed, 0.5, 1.0))
        confidence = np.where(~occupied & (counts >= needed), 0.5, confidence)  # points enough, but too flat for a piece
        piece = on & occupied[np.maximum(square, 0)]
        return Occupancy(OK, "", occupied, confidence, counts, height, prow[piece], pcol[piece], square[piece], estimate, frame.stamp)

    def _occluders(self, frame: RGBDFrame, estimate: BoardEstimate, rows: np.ndarray, cols: np.ndarray) -> int:
        """How many of the given (tall) points' pixels lie in the board's outline in the image: a hand between camera and board."""
        if len(rows) == 0:
            return 0
        outline = estimate.to_base(np.array([[sx * 4 * estimate.square_m, sy * 4 * estimate.square_m, 0.0] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]))
        K, T = frame.K, frame.T_base_camera
        optical = (outline - T[:3, 3]) @ T[:3, :3]
        polygon = np.stack([K[0, 0] * optical[:, 0] / optical[:, 2] + K[0, 2], K[1, 1] * optical[:, 1] / optical[:, 2] + K[1, 2]], axis=1)
        mask = np.zeros((frame.height, frame.width), np.uint8)
        cv2.fillConvexPoly(mask, np.rint(polygon).astype(np.int32), 1)
        return int(mask[rows, cols].sum())

    def _paused(self, frame: RGBDFrame, estimate: BoardEstimate, reason: str) -> Occupancy:
        return Occupancy(PAUSED, reason, estimate=estimate, stamp=frame.stamp)

    def __repr__(self) -> str:
        return f"OccupancyDetector(min_height_m={self.min_height_m}, max_piece_height_m={self.max_piece_height_m})"


def _square_areas_px(frame: RGBDFrame, estimate: BoardEstimate) -> np.ndarray:
    """Each square's area in the image, in pixels (shoelace formula over its projected corners)."""
    s = estimate.square_m
    offsets = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    board = np.zeros((64, 4, 3))
    board[:, :, :2] = ((_SQUARE_FR[:, None, :] - 4.0) + offsets[None]) * s
    points = estimate.to_base(board.reshape(-1, 3))
    K, T = frame.K, frame.T_base_camera
    optical = (points - T[:3, 3]) @ T[:3, :3]
    uv = np.stack([K[0, 0] * optical[:, 0] / optical[:, 2], K[1, 1] * optical[:, 1] / optical[:, 2]], axis=1).reshape(64, 4, 2)
    x, y = uv[:, :, 0], uv[:, :, 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))


# -- colour -------------------------------------------------------------------------------


def _lab(frame: RGBDFrame, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """CIE Lab (OpenCV's 8-bit scaling: L 0-255, a and b offset by 128) of the given pixels, float32 (N, 3)."""
    pixels = frame.rgb[rows, cols].reshape(-1, 1, 3)
    return cv2.cvtColor(pixels, cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float32)


class ColourModel:
    """Two medians in Lab, one for each side's pieces (k-medians with k = 2), learned from the initial position.

    ``fit`` takes a frame of the initial position and either its
    :class:`Occupancy` or the board estimate (occupancy is then measured with
    a default detector). Learned: ``medians_`` (2, 3), white first, and
    ``spread_`` (2,), each cluster's median L1 distance to its median.
    """

    def __init__(self, iterations: int = 10, white_ranks: tuple[int, ...] = (0, 1), black_ranks: tuple[int, ...] = (6, 7)) -> None:
        self.iterations = iterations
        self.white_ranks = white_ranks
        self.black_ranks = black_ranks

    def fit(self, frame: RGBDFrame, observed: Occupancy | BoardEstimate) -> ColourModel:
        occupancy = observed if isinstance(observed, Occupancy) else OccupancyDetector().measure(frame, observed)
        if not occupancy.ok:
            raise ValueError(f"cannot learn piece colours: the board is {occupancy.status} ({occupancy.reason})")
        rank = occupancy.pixel_square // 8
        white = np.isin(rank, self.white_ranks)
        black = np.isin(rank, self.black_ranks)
        if white.sum() < 20 or black.sum() < 20:
            raise ValueError(
                "cannot learn piece colours: the initial position needs pieces on both sides "
                f"(found {int(white.sum())} pixels on ranks {self._names(self.white_ranks)}, "
                f"{int(black.sum())} on ranks {self._names(self.black_ranks)})"
            )
        lab = _lab(frame, occupancy.pixel_rows, occupancy.pixel_cols)
        medians = np.stack([np.median(lab[white], axis=0), np.median(lab[black], axis=0)])
        sides = white | black
        samples = lab[sides]
        for _ in range(self.iterations):
            assign = self._nearest(samples, medians)
            updated = medians.copy()
            for k in (0, 1):
                if (assign == k).sum() >= 10:
                    updated[k] = np.median(samples[assign == k], axis=0)
            if np.allclose(updated, medians, atol=0.25):
                medians = updated
                break
            medians = updated
        # the medians keep their sides' names: a cluster is white if the white side's pixels mostly went there
        assign = self._nearest(lab, medians)
        if np.mean(assign[white] == 0) < 0.5 or np.mean(assign[black] == 1) < 0.5:
            raise ValueError("cannot learn piece colours: the two sides' pieces do not separate into two colours")
        self.medians_ = medians
        self.spread_ = np.array([np.median(np.abs(samples[self._nearest(samples, medians) == k] - medians[k]).sum(axis=1)) for k in (0, 1)])
        return self

    @staticmethod
    def _names(ranks: tuple[int, ...]) -> str:
        return "-".join(str(r + 1) for r in ranks)

    @staticmethod
    def _nearest(lab: np.ndarray, medians: np.ndarray) -> np.ndarray:
        distances = np.abs(lab[:, None, :] - medians[None, :, :]).sum(axis=2)
        return np.argmin(distances, axis=1)

    @property
    def fitted(self) -> bool:
        return hasattr(self, "medians_")

    def predict(self, frame: RGBDFrame, occupancy: Occupancy) -> tuple[np.ndarray, np.ndarray]:
        """(colour, confidence) per square: ``WHITE``/``BLACK`` for occupied squares (``EMPTY`` elsewhere) and the vote's share."""
        if not self.fitted:
            raise ValueError("the colour model is not fitted (call fit on the initial position first)")
        colour = np.zeros(64, np.int8)
        confidence = np.ones(64)
        if len(occupancy.pixel_square) == 0:
            return colour, confidence
        votes = self._nearest(_lab(frame, occupancy.pixel_rows, occupancy.pixel_cols), self.medians_)
        total = np.bincount(occupancy.pixel_square, minlength=64)
        white = np.bincount(occupancy.pixel_square, weights=(votes == 0).astype(float), minlength=64)
        share = np.divide(white, total, out=np.full(64, 0.5), where=total > 0)
        occupied = occupancy.occupied
        colour[occupied] = np.where(share[occupied] >= 0.5, WHITE, BLACK)
        confidence[occupied] = np.maximum(share[occupied], 1.0 - share[occupied])
        return colour, confidence

    def __repr__(self) -> str:
        if not self.fitted:
            return "ColourModel(unfitted)"
        w, b = np.round(self.medians_).astype(int).tolist()
        return f"ColourModel(white Lab {w}, black Lab {b})"


# -- the state ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class BoardState:
    """The perceived board: per square (python-chess order) ``EMPTY``/``WHITE``/``BLACK`` and a confidence 0..1.

    ``status``: ``"ok"``; ``"paused"`` (a hand or the arm is over the board:
    ``squares`` is the last state seen before it, and ``fresh`` is False);
    ``"not_found"`` or ``"cannot_tell"`` (the board; ``squares`` are then the
    last known too, or all empty). ``reason`` says why in words.
    """

    status: str
    squares: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64, np.int8))
    confidence: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(64))
    reason: str = ""
    stamp: float = 0.0
    fresh: bool = True
    estimate: BoardEstimate | None = None
    occupancy: Occupancy | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK

    def grid(self) -> np.ndarray:
        """The state as an 8 x 8 array indexed [rank][file] (rank 0 is rank 1)."""
        return self.squares.reshape(8, 8)

    def placement(self) -> str:
        """The FEN placement field: ``P`` for a white piece, ``p`` for a black one (types are not recognised here)."""
        board = chess.BaseBoard(None)
        for index in np.flatnonzero(self.squares):
            board.set_piece_at(int(index), chess.Piece(chess.PAWN, chess.WHITE if self.squares[index] == WHITE else chess.BLACK))
        return board.board_fen()

    @classmethod
    def from_placement(cls, fen: str | chess.BaseBoard) -> BoardState:
        """The state a position should be perceived as (every piece by its colour), confidence 1."""
        board = fen if isinstance(fen, chess.BaseBoard) else (chess.Board(fen) if " " in fen.strip() else chess.BaseBoard(fen.strip()))
        squares = np.zeros(64, np.int8)
        for index, piece in board.piece_map().items():
            squares[index] = WHITE if piece.color == chess.WHITE else BLACK
        return cls(OK, squares, np.ones(64))

    def compare(self, truth: str | chess.BaseBoard | BoardState) -> dict[str, float]:
        """Accuracies against the true position: ``occupancy_accuracy`` over all 64 squares,
        ``color_accuracy`` over the truly occupied squares (a square perceived empty counts as wrong)."""
        expected = truth.squares if isinstance(truth, BoardState) else BoardState.from_placement(truth).squares
        occupied = expected != EMPTY
        occupancy = float(np.mean((self.squares != EMPTY) == occupied))
        colour = float(np.mean(self.squares[occupied] == expected[occupied])) if occupied.any() else 1.0
        return {"occupancy_accuracy": occupancy, "color_accuracy": colour}

    def __repr__(self) -> str:
        rows = []
        for rank in range(7, -1, -1):
            rows.append(" ".join(".PP"[v] if v != BLACK else "p" for v in self.squares[rank * 8 : rank * 8 + 8]))
        head = f"<BoardState {self.status}{'' if self.fresh else ' (last known)'}{': ' + self.reason if self.reason else ''}"
        return head + "\n  " + "\n  ".join(rows) + ">"


class ChessPerceiver:
    """The game loop's perception: the board tracked frame to frame, occupancy, colours, pausing for hands.

    Call :meth:`start` on a frame of the initial position (it finds the board,
    settles its half-turn by the pieces' colours — White's side is the lighter
    one — unless ``orient_by_colour`` is False, and fits the colour model),
    then :meth:`update` on every frame. While a hand or the arm
    is over the board :meth:`update` reports ``"paused"`` with the last state,
    and takes up again once it has gone.
    """

    def __init__(
        self,
        locator: BoardLocator | None = None,
        detector: OccupancyDetector | None = None,
        colours: ColourModel | None = None,
        *,
        orient_by_colour: bool = True,
    ) -> None:
        self.tracker = BoardTracker(locator or BoardLocator())
        self.detector = detector or OccupancyDetector()
        self.colours = colours or ColourModel()
        self.orient_by_colour = orient_by_colour
        self.last: BoardState | None = None

    def start(self, frame: RGBDFrame) -> BoardState:
        """Find the board afresh and learn the piece colours from the initial position in ``frame``."""
        estimate = self.find_board(frame)
        if not estimate.found:
            return BoardState(estimate.status, reason=estimate.reason, stamp=frame.stamp, estimate=estimate)
        return self.learn_colours(frame)

    def find_board(self, frame: RGBDFrame) -> BoardEstimate:
        """Find the board afresh in ``frame`` (a frame of the initial position when ``orient_by_colour``)."""
        self.tracker.reset()
        estimate = self.tracker.update(frame)
        if estimate.found and self.orient_by_colour:
            estimate = orient_by_position(frame, estimate)
            self.tracker.reset(estimate)
        return estimate

    def learn_colours(self, frame: RGBDFrame) -> BoardState:
        """Fit the colour model on the initial position in ``frame``, on the board found last; the state seen."""
        estimate = self.tracker.estimate
        if estimate is None or not estimate.found:
            return BoardState(NOT_FOUND, reason="the board has not been found", stamp=frame.stamp, estimate=estimate)
        occupancy = self.detector.measure(frame, estimate)
        if not occupancy.ok:
            return BoardState(occupancy.status, reason=occupancy.reason, stamp=frame.stamp, estimate=estimate, occupancy=occupancy)
        try:
            self.colours.fit(frame, occupancy)
        except ValueError as exc:
            return BoardState(CANNOT_TELL, reason=str(exc), stamp=frame.stamp, estimate=estimate, occupancy=occupancy)
        return self._state(frame, estimate, occupancy)

    def update(self, frame: RGBDFrame) -> BoardState:
        """The state in ``frame``; ``"paused"`` (last state kept) while something reaches over the board."""
        previous = self.tracker.estimate
        estimate = self.tracker.update(frame)
        if not estimate.found:
            if previous is not None:
                occupancy = self.detector.measure(frame, previous)
                if occupancy.status == PAUSED:
                    return self._held(frame, PAUSED, occupancy.reason, previous, occupancy)
            return self._held(frame, estimate.status, estimate.reason, estimate, None)
        occupancy = self.detector.measure(frame, estimate)
        if occupancy.status == PAUSED:
            self.tracker.reset(previous or estimate)  # a hand may drag the fit; keep the pose from before it
            return self._held(frame, PAUSED, occupancy.reason, estimate, occupancy)
        if not occupancy.ok:
            return self._held(frame, occupancy.status, occupancy.reason, estimate, occupancy)
        return self._state(frame, estimate, occupancy)

    def _state(self, frame: RGBDFrame, estimate: BoardEstimate, occupancy: Occupancy) -> BoardState:
        if self.colours.fitted:
            squares, colour_confidence = self.colours.predict(frame, occupancy)
        else:
            squares, colour_confidence = np.where(occupancy.occupied, WHITE, EMPTY).astype(np.int8), np.full(64, 0.5)
        state = BoardState(OK, squares, occupancy.confidence * colour_confidence, "", frame.stamp, True, estimate, occupancy)
        self.last = state
        return state

    def _held(self, frame: RGBDFrame, status: str, reason: str, estimate: BoardEstimate | None, occupancy: Occupancy | None) -> BoardState:
        squares = self.last.squares if self.last is not None else np.zeros(64, np.int8)
        confidence = self.last.confidence if self.last is not None else np.zeros(64)
        return BoardState(status, squares, confidence, reason, frame.stamp, False, estimate, occupancy)
