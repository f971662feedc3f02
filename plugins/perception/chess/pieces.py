"""Piece recognition from palm-camera views: which piece stands on a square.

The robot looks at a square from close above (:mod:`.palm_views`) and
answers in a hierarchy, as the original system did:

1. **Square detector.** The view is cut out where the board estimate says
   the square is; the detector finds where it really is. It matches a HOG
   template of a square and its border (an ideal checker at first, then the
   mean of the training views aligned by it) over a few rotations and an
   image pyramid of scales, at every shift within a third of a square, by
   normalised correlation of the orientation channels; the best match, refined
   to sub-pixel, re-centres the view (:class:`SquareDetector`).
2. **Piece or background.** A linear SVM on the HOG of the square's middle
   (:func:`hog`) and the colour statistics of its core says whether
   something stands there.
3. **Colour.** A linear SVM on the colour histogram of the square's core,
   with separate weights for light and dark squares (the square's colour is
   known from the board), says white or black.
4. **Type, per colour.** Dense local descriptors (SIFT-like: 4 x 4 cells
   of 8 signed orientations, :func:`dense_descriptors`) on a grid over the
   middle 1.2 squares of the view are quantised against a visual vocabulary
   learned by k-means and pooled per word (VLAD: the sum of each word's
   residuals, :class:`BagOfWords`) over a two-level spatial pyramid; a global
   HOG of the same crop is put beside them. A linear SVM for each colour
   picks one of the six types. Training sees every view also mirrored and
   turned by quarter turns (from straight above, that is the same piece
   turned, on the same checker), so few views of the rarer pieces suffice.

:class:`PieceRecognizer`, :class:`LinearModel` and :class:`BagOfWords` are
scikit-learn estimators (:class:`groundling.models.Estimator`: parameters in
``__init__``, ``fit(X, y)``, learned state with a trailing underscore,
``predict`` / ``score``). Learned state is plain arrays (the vocabulary, the
template, each SVM's weights): :meth:`PieceRecognizer.save` writes one model
file (:mod:`groundling.models.files`: a JSON header and the arrays) and
:meth:`PieceRecognizer.load` refuses anything that is not such a file of this
version with a one-line ValueError. No pickle.

Labels are FEN letters (``"K"`` a white king, ``"n"`` a black knight) and
:data:`EMPTY` (``""``) for an empty square.

What it holds:

* features: :func:`grey`, :func:`orientation_channels`, :func:`cell_histograms`,
  :func:`hog`, :func:`dense_descriptors`, :func:`colour_features`;
* :class:`SquareDetector` and its :class:`Detection`;
* :class:`LinearModel` (a linear SVM as arrays) and :class:`BagOfWords`;
* :class:`PieceRecognizer` -- ``fit(views, labels)``, ``predict(views)``,
  ``score(views, labels)``, ``recognise(view)``, ``save`` / ``load``;
* evaluation helpers: :func:`confusion_matrix`, :func:`plot_confusion`.

Example::

    model = PieceRecognizer().fit(train_views, train_labels)
    model.predict(test_views)               # ["K", "", "p", ...]
    model.save("staunton.npz"); PieceRecognizer.load("staunton.npz")
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
import warnings

import cv2
import numpy as np
from sklearn.base import ClassifierMixin

from groundling.models import Estimator, ProgressLike
from groundling.plugins.perception.chess.palm_views import PalmView

__all__ = [
    "EMPTY",
    "PIECE_TYPES",
    "BagOfWords",
    "Detection",
    "LinearModel",
    "PieceRecognizer",
    "Recognition",
    "SquareDetector",
    "cell_histograms",
    "colour_features",
    "confusion_matrix",
    "dense_descriptors",
    "grey",
    "hog",
    "orientation_channels",
    "plot_confusion",
    "recognise_squares",
    "type_of",
]

EMPTY = ""
PIECE_TYPES = ("king", "queen", "rook", "bishop", "knight", "pawn")
LETTERS = ("k", "q", "r", "b", "n", "p")
_NAMES = dict(zip(LETTERS, PIECE_TYPES))
MODEL_FORMAT = "groundling.chess.pieces"
MODEL_VERSION = 2
AUGMENTATIONS = ("none", "mirror", "dihedral")


def type_of(label: str) -> str:
    """``"king"`` for ``"K"`` or ``"k"``, ``"empty"`` for :data:`EMPTY`."""
    if label == EMPTY:
        return "empty"
    try:
        return _NAMES[label.lower()]
    except KeyError:
        raise ValueError(f"not a piece label: {label!r} (expected a FEN letter or '')") from None


def _check_label(label: str) -> str:
    type_of(label)
    return label


# -- features -------------------------------------------------------------------------


def grey(rgb: np.ndarray) -> np.ndarray:
    """Luma in 0..1 as float32 (Rec. 601 weights, as OpenCV converts)."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0


def orientation_channels(image: np.ndarray, bins: int = 9, *, signed: bool = False) -> np.ndarray:
    """Per-pixel gradient magnitude split over ``bins`` orientation channels (H, W, bins), linearly between neighbouring bins.

    Unsigned orientations (0..180 deg) make a light square on dark look like a
    dark one on light; signed ones (0..360 deg) keep the difference.
    """
    g = np.asarray(image, dtype=np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=1)
    magnitude = np.sqrt(gx * gx + gy * gy)
    period = 2 * math.pi if signed else math.pi
    angle = np.mod(np.arctan2(gy, gx), period) / period * bins  # 0..bins
    low = np.floor(angle).astype(np.int32)
    frac = (angle - low).astype(np.float32)
    low %= bins
    high = (low + 1) % bins
    out = np.zeros((g.size, bins), dtype=np.float32)
    pixels = np.arange(g.size)
    out[pixels, low.ravel()] += (magnitude * (1 - frac)).ravel()  # one (pixel, bin) pair each: no repeated indices
    out[pixels, high.ravel()] += (magnitude * frac).ravel()
    return out.reshape(*g.shape, bins)


def cell_histograms(channels: np.ndarray, cell: int) -> np.ndarray:
    """Orientation histograms of non-overlapping ``cell`` x ``cell`` cells: (H // cell, W // cell, bins)."""
    h, w, b = channels.shape
    ch, cw = h // cell, w // cell
    return channels[: ch * cell, : cw * cell].reshape(ch, cell, cw, cell, b).sum(axis=(1, 3))


def _block_normalise(blocks: np.ndarray, clip: float = 0.2, eps: float = 1e-6) -> np.ndarray:
    """L2-Hys over the last axis: normalise, clip, renormalise (Dalal and Triggs; Lowe)."""
    blocks = blocks / np.sqrt(np.sum(blocks * blocks, axis=-1, keepdims=True) + eps)
    blocks = np.minimum(blocks, clip)
    return blocks / np.sqrt(np.sum(blocks * blocks, axis=-1, keepdims=True) + eps)


def hog(image: np.ndarray, *, cell: int = 8, block: int = 2, bins: int = 9) -> np.ndarray:
    """The HOG descriptor of a grey image: unsigned cell histograms, overlapping ``block`` x ``block`` blocks, L2-Hys; flattened."""
    cells = cell_histograms(orientation_channels(image, bins), cell)
    windows = np.lib.stride_tricks.sliding_window_view(cells, (block, block), axis=(0, 1))  # (ny, nx, bins, block, block)
    blocks = windows.reshape(*windows.shape[:2], -1)
    return _block_normalise(blocks).ravel().astype(np.float32)


def dense_descriptors(image: np.ndarray, *, cell: int = 4, grid: int = 4, bins: int = 8, step: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """SIFT-like descriptors on a dense grid: ``grid`` x ``grid`` cells of ``cell`` px, ``bins`` signed orientations each.

    Returns (N, grid * grid * bins) float32 descriptors (L2-Hys normalised;
    all-zero where the patch is flat) and (N, 2) patch centres (x, y) in pixels.
    Patches start every ``step`` cells.
    """
    cells = cell_histograms(orientation_channels(image, bins, signed=True), cell)
    windows = np.lib.stride_tricks.sliding_window_view(cells, (grid, grid), axis=(0, 1))[::step, ::step]
    ny, nx = windows.shape[:2]
    flat = windows.transpose(0, 1, 3, 4, 2).reshape(ny * nx, -1)
    energy = np.sqrt(np.sum(flat * flat, axis=1, keepdims=True))
    flat = np.where(energy > 1e-3, _block_normalise(flat), 0.0).astype(np.float32)
    ys, xs = np.mgrid[0:ny, 0:nx]
    centres = np.stack([(xs.ravel() * step + grid / 2) * cell, (ys.ravel() * step + grid / 2) * cell], axis=1).astype(np.float32)
    return flat, centres


def _disc_mask(size: int, radius_px: float, centre: tuple[float, float] | None = None) -> np.ndarray:
    cx, cy = ((size - 1) / 2.0,) * 2 if centre is None else centre
    ys, xs = np.mgrid[0:size, 0:size]
    return (xs - cx) ** 2 + (ys - cy) ** 2 <= radius_px**2


def colour_features(image: np.ndarray, px_per_square: float, *, radius_squares: float = 0.3, bins: int = 12) -> np.ndarray:
    """Colour statistics of the core of the square at the middle of ``image``: histograms of CIE L*, a*, b* and quantiles of L*."""
    size = image.shape[0]
    mask = _disc_mask(size, radius_squares * px_per_square)
    lab = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2LAB)[mask].astype(np.float32)
    parts = [np.histogram(lab[:, k], bins=bins, range=(0, 256))[0] / len(lab) for k in range(3)]
    quantiles = np.quantile(lab[:, 0], [0.05, 0.25, 0.5, 0.75, 0.95]) / 255.0
    spread = lab.std(axis=0) / 64.0
    return np.concatenate([*parts, quantiles, spread]).astype(np.float32)


# -- the square detector -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Detection:
    """Where the square is in a view: its centre's offset from the view's middle (px), its turn (deg) and scale, and the match score (-1..1)."""

    dx: float
    dy: float
    angle_deg: float
    scale: float
    score: float


def _checker(size: int, px_per_square: float, centre: float | None = None, *, supersample: int = 4) -> np.ndarray:
    """An ideal board around a square at the middle: alternate squares 1 and 0, anti-aliased (so its edges are symmetric)."""
    c = (size - 1) / 2.0 if centre is None else centre
    offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
    coords = ((np.arange(size)[:, None] + offsets[None, :]).ravel() - c) / px_per_square + 0.5
    parity = np.floor(coords)
    fine = ((parity[None, :] + parity[:, None]) % 2).astype(np.float32)
    return fine.reshape(size, supersample, size, supersample).mean(axis=(1, 3))


class SquareDetector:
    """HOG-template matching of a square (and its border) over rotations, pyramid scales and shifts.

    ``template_squares``: side of the template (1.25: the square and its four
    edges); ``search_squares``: the largest shift looked at; ``cell``: the
    HOG cell (pixels) the orientation channels are pooled over. The search is
    coarse to fine: every scale of the pyramid on the view at half resolution,
    then every rotation at full resolution near the coarse peak, to sub-pixel.
    """

    def __init__(
        self,
        *,
        rotations_deg: typing.Sequence[float] = (-4.0, -2.0, 0.0, 2.0, 4.0),
        scales: typing.Sequence[float] = (0.94, 1.0, 1.06),
        template_squares: float = 1.25,
        search_squares: float = 0.3,
        cell: int = 6,
        bins: int = 9,
    ) -> None:
        self.rotations_deg = tuple(float(r) for r in rotations_deg)
        self.scales = tuple(float(s) for s in scales)
        self.template_squares = template_squares
        self.search_squares = search_squares
        self.cell = cell
        self.bins = bins
        self.template_: np.ndarray | None = None  # full resolution
        self.coarse_template_: np.ndarray | None = None  # half resolution
        self.px_per_square_: float = 0.0

    def _map(self, image: np.ndarray, cell: int | None = None) -> np.ndarray:
        """Orientation channels pooled over a cell around every pixel: a dense HOG map at stride 1 (square-rooted)."""
        c = cell or self.cell
        channels = orientation_channels(image, self.bins)
        pooled = cv2.boxFilter(channels, -1, (c, c), normalize=True, borderType=cv2.BORDER_REFLECT)
        return np.sqrt(np.maximum(pooled, 0.0))  # a box sum of non-negative values can come out a hair below zero

    def _template_size(self, px_per_square: float) -> int:
        return round(self.template_squares * px_per_square) | 1  # odd, so it has a middle pixel

    def _ideal(self, px_per_square: float, cell: int) -> np.ndarray:
        size = self._template_size(px_per_square)
        margin = cell * 2
        board = _checker(size + 2 * margin, px_per_square)
        return self._map(cv2.GaussianBlur(board, (0, 0), 1.0), cell)[margin:-margin, margin:-margin]

    def _reset(self, px_per_square: float) -> None:
        self.px_per_square_ = float(px_per_square)
        self.template_ = self._ideal(px_per_square, self.cell)
        self.coarse_template_ = self._ideal(px_per_square / 2, max(2, self.cell // 2))

    def fit(self, views: typing.Sequence[PalmView], *, rounds: int = 1, sample: int = 120, seed: int = 0) -> SquareDetector:
        """Start from the ideal template, then average the maps of (up to ``sample``) views aligned where it finds the square."""
        if not views:
            raise ValueError("the square detector needs at least one view to fit")
        self._reset(views[0].px_per_square)
        rng = np.random.default_rng(seed)
        chosen = [views[i] for i in sorted(rng.choice(len(views), min(sample, len(views)), replace=False))]
        for _ in range(rounds):
            fine, coarse = np.zeros_like(self.template_), np.zeros_like(self.coarse_template_)
            for view in chosen:
                g = grey(view.image)
                detection = self.detect(view)
                fine += self._map(_aligned_grey(g, view.px_per_square, detection, self.template_squares))
                half = cv2.resize(g, (g.shape[1] // 2, g.shape[0] // 2), interpolation=cv2.INTER_AREA)
                coarse += self._map(_aligned_grey(half, view.px_per_square / 2, _halved(detection), self.template_squares), max(2, self.cell // 2))
            self.template_, self.coarse_template_ = fine / len(chosen), coarse / len(chosen)
        return self

    def _match(
        self, g: np.ndarray, template: np.ndarray, angle: float, scale: float, reach: float, cell: int, around: tuple[float, float] | None = None
    ) -> tuple[float, float, float]:
        """Best correlation of the template with the view turned by ``angle`` and scaled by ``scale``: (score, x, y) of the match centre.

        Shifts up to ``reach`` pixels from ``around`` (default: the middle) are looked at.
        """
        size = g.shape[0]
        c = (size - 1) / 2.0
        A = cv2.getRotationMatrix2D((c, c), angle, scale)
        warped = cv2.warpAffine(g, A, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        M = self._map(warped, cell)
        t = template.shape[0]
        cx, cy = around if around is not None else (c, c)
        # the template's top-left corner runs over [corner - reach, corner + reach]: correlate only that part of the map
        ox, oy = cx - (t - 1) / 2.0, cy - (t - 1) / 2.0
        lo_x, lo_y = max(0, math.floor(ox - reach)), max(0, math.floor(oy - reach))
        hi_x, hi_y = min(size - t, math.ceil(ox + reach)), min(size - t, math.ceil(oy + reach))
        if hi_x < lo_x or hi_y < lo_y:
            return -1.0, c, c
        Tz, t_norm = _zero_mean(template)
        window = self._correlate(np.ascontiguousarray(M[lo_y : hi_y + t, lo_x : hi_x + t]), Tz, t_norm)
        iy, ix = (int(v) for v in np.unravel_index(int(np.argmax(window)), window.shape))
        value = float(window[iy, ix])
        sx = ix + _parabola(window[iy, max(ix - 1, 0)], value, window[iy, min(ix + 1, window.shape[1] - 1)])
        sy = iy + _parabola(window[max(iy - 1, 0), ix], value, window[min(iy + 1, window.shape[0] - 1), ix])
        return value, sx + lo_x + (t - 1) / 2.0, sy + lo_y + (t - 1) / 2.0

    def detect(self, view: PalmView) -> Detection:
        """The best match over rotations, scales and shifts: scale and shift from a half-resolution search (unturned), then
        every rotation at full resolution near that peak; sub-pixel in the shift and interpolated in the rotation."""
        if self.template_ is None or self.coarse_template_ is None or abs(view.px_per_square - self.px_per_square_) > 1e-6:
            self._reset(view.px_per_square)
        assert self.template_ is not None and self.coarse_template_ is not None
        g = grey(view.image)
        half = cv2.resize(g, (g.shape[1] // 2, g.shape[0] // 2), interpolation=cv2.INTER_AREA)
        reach = self.search_squares * view.px_per_square
        coarse_cell = max(2, self.cell // 2)
        (_, hx, hy), scale = max(
            ((self._match(half, self.coarse_template_, 0.0, s, reach / 2, coarse_cell), s) for s in self.scales), key=lambda item: item[0][0]
        )
        around = ((hx + 0.5) * 2 - 0.5, (hy + 0.5) * 2 - 0.5)  # half-resolution pixel centres to full resolution
        fine = [self._match(g, self.template_, a, scale, 3.0, self.cell, around) for a in self.rotations_deg]
        k = int(np.argmax([f[0] for f in fine]))
        value, px, py = fine[k]
        angle = self.rotations_deg[k]
        if 0 < k < len(fine) - 1:  # evenly spaced rotations: a parabola through the best and its neighbours
            angle += _parabola(fine[k - 1][0], value, fine[k + 1][0]) * (self.rotations_deg[k + 1] - self.rotations_deg[k - 1]) / 2
        size = g.shape[0]
        c = (size - 1) / 2.0
        # the match at (px, py) in the image turned by rotations_deg[k]; map it back through that turn
        Ainv = cv2.invertAffineTransform(cv2.getRotationMatrix2D((c, c), self.rotations_deg[k], scale))
        ox, oy = Ainv @ np.array([px, py, 1.0])
        return Detection(float(ox - c), float(oy - c), -angle, 1.0 / scale, value)

    @staticmethod
    def _correlate(M: np.ndarray, Tz: np.ndarray, t_norm: float) -> np.ndarray:
        """Pearson correlation of the multi-channel map with the zero-mean template at every shift."""
        t = Tz.shape[0]
        n = float(t * t * Tz.shape[2])
        numerator = sum(cv2.matchTemplate(np.ascontiguousarray(M[:, :, b]), np.ascontiguousarray(Tz[:, :, b]), cv2.TM_CCORR) for b in range(M.shape[2]))
        integral_sum = cv2.integral(M.sum(axis=2))
        integral_sq = cv2.integral(np.einsum("ijk,ijk->ij", M, M))

        def box(integral: np.ndarray) -> np.ndarray:
            return integral[t:, t:] - integral[:-t, t:] - integral[t:, :-t] + integral[:-t, :-t]

        s, sq = box(integral_sum.astype(np.float64)), box(integral_sq.astype(np.float64))
        variance = np.maximum(sq - s * s / n, 1e-12)
        return (numerator / (np.sqrt(variance) * t_norm)).astype(np.float32)

    @staticmethod
    def align(view: PalmView, detection: Detection | None, *, squares: float | None = None) -> np.ndarray:
        """The view re-centred (and turned and scaled) on the detected square; ``squares`` wide (default: the whole view)."""
        return _aligned_grey(view.image, view.px_per_square, detection, squares)


def _zero_mean(template: np.ndarray) -> tuple[np.ndarray, float]:
    """A template less its per-channel means, and its norm (what the correlation divides by)."""
    Tz = template - template.mean(axis=(0, 1), keepdims=True)
    return np.ascontiguousarray(Tz, dtype=np.float32), float(np.sqrt(np.sum(Tz * Tz))) + 1e-9


def _halved(d: Detection) -> Detection:
    return Detection(d.dx / 2, d.dy / 2, d.angle_deg, d.scale, d.score)


def _aligned_grey(image: np.ndarray, px_per_square: float, detection: Detection | None, squares: float | None) -> np.ndarray:
    """``image`` resampled so the detected square sits in the middle, upright and at scale; ``squares`` wide (odd pixels) or as wide as ``image``."""
    size = image.shape[0] if squares is None else round(squares * px_per_square) | 1
    c_in = (image.shape[0] - 1) / 2.0
    c_out = (size - 1) / 2.0
    d = detection or Detection(0.0, 0.0, 0.0, 1.0, 0.0)
    # output pixel p shows the view point centre + d + scale * R(angle) (p - c_out)
    theta = math.radians(d.angle_deg)
    R = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]]) * d.scale
    offset = np.array([c_in + d.dx, c_in + d.dy]) - R @ np.array([c_out, c_out])
    A = np.hstack([R, offset[:, None]])
    return cv2.warpAffine(image, A, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def _parabola(left: float, centre: float, right: float) -> float:
    """Sub-pixel offset of a peak from three samples."""
    denominator = left - 2 * centre + right
    if denominator >= 0 or not math.isfinite(denominator):
        return 0.0
    return float(np.clip(0.5 * (left - right) / denominator, -0.5, 0.5))


# -- classifiers as arrays ------------------------------------------------------------------


class LinearModel(ClassifierMixin, Estimator):
    """A linear classifier held as arrays: standardise, then ``x @ coef_.T + intercept_``; learned by scikit-learn's LinearSVC.

    Parameters: ``C`` (the SVM's regularisation) and ``standardise`` (scale
    every feature to unit variance first). Learned: ``classes_``, ``coef_``,
    ``intercept_`` (one row for two classes, as scikit-learn keeps them),
    ``mean_``, ``scale_``.
    """

    FORMAT = "groundling.chess.linear-model"
    VERSION = 1

    def __init__(self, C: float = 0.1, standardise: bool = True) -> None:
        self.C = C
        self.standardise = standardise

    def fit(self, X: np.ndarray, y: typing.Sequence[str], *, progress: ProgressLike | None = None) -> LinearModel:
        from sklearn.svm import LinearSVC

        X = np.asarray(X, dtype=np.float32)
        labels = np.asarray(y)
        classes = np.unique(labels)
        if len(classes) < 2:
            raise ValueError(f"a classifier needs two classes or more, got only {classes.tolist()}")
        mean = X.mean(axis=0, dtype=np.float64).astype(np.float32) if self.standardise else np.zeros(X.shape[1], np.float32)
        scale = X.std(axis=0, dtype=np.float64).astype(np.float32) + 1e-6 if self.standardise else np.ones(X.shape[1], np.float32)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence warnings on separable data: the solution is still usable
            svm = LinearSVC(C=self.C, class_weight="balanced", max_iter=5000, dual="auto").fit((X - mean) / scale if self.standardise else X, labels)
        self.classes_ = svm.classes_.astype(str)
        self.coef_ = svm.coef_.astype(np.float32)
        self.intercept_ = svm.intercept_.astype(np.float32)
        self.mean_, self.scale_ = mean.astype(np.float32), scale.astype(np.float32)
        self.n_features_in_ = int(X.shape[1])
        if progress is not None:
            progress.advance()
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Scores (n, k), one column per class (two columns for two classes, unlike scikit-learn's one)."""
        self._require_fitted()
        scores = ((np.asarray(X, dtype=np.float32) - self.mean_) / self.scale_) @ self.coef_.T + self.intercept_
        if len(self.classes_) == 2:  # one weight vector: positive means the second class
            scores = np.concatenate([-scores, scores], axis=1)
        return typing.cast(np.ndarray, scores)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return typing.cast(np.ndarray, self.classes_[np.argmax(self.decision_function(X), axis=1)])

    def _arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}{k}": getattr(self, f"{k}_") for k in ("classes", "coef", "intercept", "mean", "scale")}

    def _set_arrays(self, arrays: typing.Mapping[str, np.ndarray], prefix: str) -> None:
        classes, coef, intercept, mean, scale = (np.asarray(arrays[f"{prefix}{k}"]) for k in ("classes", "coef", "intercept", "mean", "scale"))
        n = coef.shape[1] if coef.ndim == 2 else -1
        rows = 1 if len(classes) == 2 else len(classes)
        if classes.ndim != 1 or coef.shape[0] != rows or intercept.shape != (rows,) or mean.shape != (n,) or scale.shape != (n,):
            raise ValueError(f"{prefix.rstrip('.') or 'linear model'}: inconsistent array shapes")
        self.classes_ = classes.astype(str)
        self.coef_, self.intercept_ = coef.astype(np.float32), intercept.astype(np.float32)
        self.mean_, self.scale_ = mean.astype(np.float32), scale.astype(np.float32)
        self.n_features_in_ = int(n)

    @classmethod
    def from_arrays(cls, arrays: typing.Mapping[str, np.ndarray], prefix: str, **params: typing.Any) -> LinearModel:
        model = cls(**params)
        model._set_arrays(arrays, prefix)
        return model

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        return {}, self._arrays("")

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        self._set_arrays(arrays, "")


class BagOfWords(Estimator):
    """A visual vocabulary (k-means centres of local descriptors) and the pooling of a view's descriptors into one vector.

    ``encoding`` is ``"vlad"`` (for each word, the sum of the residuals of
    the descriptors assigned to it: Jegou et al.'s VLAD, signed square root,
    L2 per region) or ``"bow"`` (word counts, square-rooted, L2 per region).
    ``levels``: the spatial pyramid's grids over the view (1: the whole view,
    2: its quarters, ...), each region encoded apart and the lot concatenated.
    ``sample``: the most descriptors k-means sees. Learned: ``centres_``.
    """

    FORMAT = "groundling.chess.visual-words"
    VERSION = 1

    def __init__(self, words: int = 32, levels: typing.Sequence[int] = (1, 2), *, encoding: str = "vlad", seed: int = 0, sample: int = 30000) -> None:
        self.words = words
        self.levels = levels
        self.encoding = encoding
        self.seed = seed
        self.sample = sample

    def fit(self, X: np.ndarray, y: typing.Any = None, *, progress: ProgressLike | None = None) -> BagOfWords:
        """Learn the vocabulary from local descriptors ``X`` (N, D); ``y`` is ignored (scikit-learn's unsupervised fit)."""
        from sklearn.cluster import MiniBatchKMeans

        if self.encoding not in ("vlad", "bow"):
            raise ValueError(f"encoding is 'vlad' or 'bow', not {self.encoding!r}")
        rng = np.random.default_rng(self.seed)
        d = X[np.any(X != 0, axis=1)]
        if len(d) > self.sample:
            d = d[rng.choice(len(d), self.sample, replace=False)]
        k = min(self.words, len(d))
        kmeans = MiniBatchKMeans(n_clusters=k, random_state=self.seed, batch_size=4096, n_init=2, max_iter=100).fit(d)
        self.centres_ = kmeans.cluster_centers_.astype(np.float32)
        if progress is not None:
            progress.advance()
        return self

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        return {}, {"centres": self.centres_}

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        centres = np.asarray(arrays["centres"], dtype=np.float32)
        if centres.ndim != 2:
            raise ValueError("the vocabulary has the wrong shape")
        self.centres_ = centres

    def assign(self, descriptors: np.ndarray) -> np.ndarray:
        """The nearest word of each descriptor; -1 for flat patches (zero descriptors)."""
        self._require_fitted()
        c = self.centres_
        words = np.argmin((c * c).sum(axis=1)[None, :] - 2 * descriptors @ c.T, axis=1)
        words[~np.any(descriptors != 0, axis=1)] = -1
        return words

    @property
    def dimension(self) -> int:
        self._require_fitted()
        per_region = len(self.centres_) * (self.centres_.shape[1] if self.encoding == "vlad" else 1)
        return per_region * sum(int(level) ** 2 for level in self.levels)

    def encode(self, descriptors: np.ndarray, centres: np.ndarray, size: float) -> np.ndarray:
        """One vector for a view's descriptors (N, D) found at patch centres (N, 2) in a view ``size`` pixels wide."""
        words = self.assign(descriptors)
        k, dim = self.centres_.shape
        keep = words >= 0
        words, centres, descriptors = words[keep], centres[keep], descriptors[keep]
        parts = []
        for level in (int(v) for v in self.levels):
            cell = np.clip((centres / size * level).astype(int), 0, level - 1)
            region = cell[:, 1] * level + cell[:, 0]
            if self.encoding == "vlad":
                sums = np.zeros((level * level * k, dim), dtype=np.float32)
                np.add.at(sums, region * k + words, descriptors - self.centres_[words])
                encoded = sums.reshape(level * level, k * dim)
                encoded = np.sign(encoded) * np.sqrt(np.abs(encoded))
            else:
                counts = np.bincount(region * k + words, minlength=level * level * k).astype(np.float32)
                encoded = np.sqrt(counts.reshape(level * level, k))
            encoded /= np.linalg.norm(encoded, axis=1, keepdims=True) + 1e-6
            parts.append(encoded.ravel() / level)
        return np.concatenate(parts)


# -- the recogniser ----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Recognition:
    """What the hierarchy said about one view: the label, each level's answer and margin, and the square's detection."""

    label: str
    occupied: bool
    colour: str  # "white", "black" or "" when empty
    piece_type: str  # one of PIECE_TYPES, or "" when empty
    occupancy_margin: float
    colour_margin: float
    type_margin: float
    detection: Detection


def _augmented(image: np.ndarray, augment: str) -> list[np.ndarray]:
    """The training variants of an aligned view: itself, its mirror image, and (dihedral) their quarter turns."""
    out = [image]
    if augment in ("mirror", "dihedral"):
        out.append(np.ascontiguousarray(image[:, ::-1]))
    if augment == "dihedral":
        out += [np.ascontiguousarray(np.rot90(v, k)) for v in out[:2] for k in (1, 2, 3)]
    return out


def _margin(scores: np.ndarray) -> float:
    ordered = np.sort(scores)[::-1]
    return float(ordered[0] - ordered[1]) if len(ordered) > 1 else float(ordered[0])


class PieceRecognizer(ClassifierMixin, Estimator):
    """The whole hierarchy: square detector, piece-vs-background SVM, colour SVM and a piece-type SVM per colour.

    Parameters (scikit-learn style: set here, learned in :meth:`fit`):
    ``words``, ``levels`` and ``encoding`` (the visual vocabulary's size, the
    spatial pyramid and the pooling, see :class:`BagOfWords`);
    ``type_squares`` (how much of the view the type features see, in
    squares); ``C``, ``occupancy_C``, ``colour_C`` (the SVMs'
    regularisation); ``augment`` (``"mirror"``: also train on left-right
    mirrored views, a mirrored piece being the same piece turned;
    ``"dihedral"``: mirrors and quarter turns too, for views from straight
    above; ``"none"``); ``detect`` (use the square detector; off, views are
    taken as centred); ``seed``.

    Learned: ``detector_``, ``vocabulary_``, ``occupancy_``, ``colour_``,
    ``types_`` (colour -> SVM), ``px_per_square_`` (the views' scale) and
    ``classes_`` (the labels it can answer).
    """

    FORMAT = MODEL_FORMAT
    VERSION = MODEL_VERSION
    REFUSAL = "{path}: not a usable piece model ({reason})"
    detector_: SquareDetector
    vocabulary_: BagOfWords
    occupancy_: LinearModel
    colour_: LinearModel
    types_: dict[str, LinearModel]

    def __init__(
        self,
        *,
        words: int = 32,
        levels: typing.Sequence[int] = (1, 2),
        encoding: str = "vlad",
        type_squares: float = 1.2,
        C: float = 10.0,
        occupancy_C: float = 0.05,
        colour_C: float = 0.1,
        augment: str = "dihedral",
        detect: bool = True,
        seed: int = 0,
    ) -> None:
        self.words = words
        self.levels = levels
        self.encoding = encoding
        self.type_squares = type_squares
        self.C = C
        self.occupancy_C = occupancy_C
        self.colour_C = colour_C
        self.augment = augment
        self.detect = detect
        self.seed = seed

    def __repr__(self) -> str:
        return f"{super().__repr__()} <{'trained' if self.__sklearn_is_fitted__() else 'untrained'}>"

    # -- features of one view --

    def _aligned(self, view: PalmView) -> tuple[np.ndarray, Detection]:
        detection = self.detector_.detect(view) if self.detect else Detection(0.0, 0.0, 0.0, 1.0, 0.0)
        return SquareDetector.align(view, detection), detection

    def _crop(self, image: np.ndarray, pps: float, squares: float) -> np.ndarray:
        size = image.shape[0]
        side = min(size, round(squares * pps))
        start = (size - side) // 2
        return image[start : start + side, start : start + side]

    def _occupancy_features(self, image: np.ndarray, pps: float) -> np.ndarray:
        middle = self._crop(image, pps, 1.0)
        return np.concatenate([hog(grey(middle), cell=8, block=2), colour_features(image, pps, radius_squares=0.3)])

    def _colour_features(self, image: np.ndarray, pps: float, light: bool) -> np.ndarray:
        f = colour_features(image, pps, radius_squares=0.3)
        zero = np.zeros_like(f)
        return np.concatenate([f, f if light else zero, zero if light else f])  # shared weights plus a correction per square colour

    def _type_parts(self, image: np.ndarray, pps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        crop = self._crop(image, pps, self.type_squares)
        g = grey(crop)
        descriptors, centres = dense_descriptors(g, cell=4, grid=4, bins=8, step=1)
        return descriptors, centres, hog(g, cell=8, block=2), float(crop.shape[0])

    def _type_features(self, image: np.ndarray, pps: float) -> np.ndarray:
        return self._encode_type(*self._type_parts(image, pps))

    def _encode_type(self, descriptors: np.ndarray, centres: np.ndarray, global_hog: np.ndarray, size: float) -> np.ndarray:
        bow = self.vocabulary_.encode(descriptors, centres, size)
        return np.concatenate([bow, global_hog / (np.linalg.norm(global_hog) + 1e-6)])

    # -- learning --

    def fit_steps(self, n_samples: int) -> int:
        return 6  # the square detector, occupancy, colour, the visual words, the two type SVMs

    def fit(self, X: typing.Sequence[PalmView], y: typing.Sequence[str], *, progress: ProgressLike | None = None) -> PieceRecognizer:
        """Learn every level from labelled views ``X`` (labels ``y``: FEN letters, :data:`EMPTY` for empty squares)."""
        if self.augment not in AUGMENTATIONS:
            raise ValueError(f"augment is one of {', '.join(AUGMENTATIONS)}, not {self.augment!r}")
        views = list(X)
        labels = [_check_label(label) for label in y]
        if len(views) != len(labels) or not views:
            raise ValueError(f"need as many labels as views (and some of each), got {len(views)} views and {len(labels)} labels")
        scales = {float(v.px_per_square) for v in views}
        if len(scales) != 1:
            raise ValueError(f"all views must have one scale, got {sorted(scales)} px per square")
        self.px_per_square_ = scales.pop()
        pieces = [i for i, label in enumerate(labels) if label != EMPTY]
        colours = {label.isupper() for label in labels if label != EMPTY}
        if len(pieces) == len(labels) or not pieces or len(colours) < 2:
            raise ValueError("training needs empty squares and pieces of both colours")
        self.detector_ = SquareDetector().fit(views, seed=self.seed)
        if progress is not None:
            progress.advance()
        pps = self.px_per_square_
        base = [self._aligned(v)[0] for v in views]
        # the augmented variants are made as each pass needs them, so only feature vectors are held
        rows = [(i, k) for i in range(len(views)) for k in range(len(_augmented(base[0], self.augment)))]

        def variant(i: int, k: int) -> np.ndarray:
            return _augmented(base[i], self.augment)[k]

        occupied = ["piece" if labels[i] != EMPTY else "empty" for i, _ in rows]
        features = np.stack([self._occupancy_features(variant(i, k), pps) for i, k in rows])
        self.occupancy_ = LinearModel(C=self.occupancy_C).fit(features, occupied, progress=progress)
        piece_rows = [(i, k) for i, k in rows if labels[i] != EMPTY]
        features = np.stack([self._colour_features(variant(i, k), pps, views[i].light) for i, k in piece_rows])
        self.colour_ = LinearModel(C=self.colour_C).fit(features, ["white" if labels[i].isupper() else "black" for i, _ in piece_rows], progress=progress)
        del features
        rng = np.random.default_rng(self.seed)
        sample = [piece_rows[j] for j in rng.choice(len(piece_rows), min(len(piece_rows), 400), replace=False)]
        descriptors = np.concatenate([self._type_parts(variant(i, k), pps)[0] for i, k in sample])
        self.vocabulary_ = BagOfWords(self.words, self.levels, encoding=self.encoding, seed=self.seed).fit(descriptors, progress=progress)
        del descriptors
        types = {}
        for colour, upper in (("white", True), ("black", False)):
            chosen = [(i, k) for i, k in piece_rows if labels[i].isupper() == upper]
            kinds = [labels[i].lower() for i, _ in chosen]
            if len(set(kinds)) < 2:
                raise ValueError(f"training needs at least two {colour} piece types, got {sorted(set(kinds))}")
            type_features = np.stack([self._type_features(variant(i, k), pps) for i, k in chosen])
            types[colour] = LinearModel(C=self.C, standardise=False).fit(type_features, kinds, progress=progress)
        self.types_ = types
        self.classes_ = self._classes()
        return self

    def _classes(self) -> np.ndarray:
        letters = [str(c).upper() for c in self.types_["white"].classes_] + [str(c) for c in self.types_["black"].classes_]
        return np.array(sorted([EMPTY, *letters]))

    # -- answering --

    def _require_fitted(self) -> None:
        if not self.__sklearn_is_fitted__():
            raise ValueError("the piece recognizer is not trained: fit it or load a model")

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "types_")

    def recognise(self, view: PalmView) -> Recognition:
        """The hierarchy's answer for one view, with each level's margin."""
        self._require_fitted()
        if abs(view.px_per_square - self.px_per_square_) > 1e-6:
            raise ValueError(f"the model was trained on views of {self.px_per_square_:g} px per square, got {view.px_per_square:g}")
        image, detection = self._aligned(view)
        pps = self.px_per_square_
        occupancy = self.occupancy_.decision_function(self._occupancy_features(image, pps)[None])[0]
        if self.occupancy_.classes_[int(np.argmax(occupancy))] == "empty":
            return Recognition(EMPTY, False, "", "", _margin(occupancy), 0.0, 0.0, detection)
        colour_scores = self.colour_.decision_function(self._colour_features(image, pps, view.light)[None])[0]
        colour = str(self.colour_.classes_[int(np.argmax(colour_scores))])
        types = self.types_[colour]
        type_scores = types.decision_function(self._type_features(image, pps)[None])[0]
        letter = str(types.classes_[int(np.argmax(type_scores))])
        return Recognition(
            letter.upper() if colour == "white" else letter,
            True,
            colour,
            _NAMES[letter],
            _margin(occupancy),
            _margin(colour_scores),
            _margin(type_scores),
            detection,
        )

    def predict(self, X: typing.Sequence[PalmView]) -> np.ndarray:
        """FEN letters (or :data:`EMPTY`) for the views, as an array of strings."""
        return np.array([self.recognise(v).label for v in X], dtype=str)

    # -- files --

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        d = self.detector_
        if d.template_ is None or d.coarse_template_ is None:
            raise ValueError("the square detector has no template")
        state = {
            "px_per_square": self.px_per_square_,
            "detector": {
                "rotations_deg": list(d.rotations_deg),
                "scales": list(d.scales),
                "template_squares": d.template_squares,
                "search_squares": d.search_squares,
                "cell": d.cell,
                "bins": d.bins,
            },
        }
        arrays: dict[str, np.ndarray] = {
            "detector.template": d.template_,
            "detector.coarse_template": d.coarse_template_,
            "vocabulary.centres": self.vocabulary_.centres_,
        }
        arrays.update(self.occupancy_._arrays("occupancy."))
        arrays.update(self.colour_._arrays("colour."))
        for colour, model in self.types_.items():
            arrays.update(model._arrays(f"type.{colour}."))
        return state, arrays

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        self.px_per_square_ = float(state["px_per_square"])
        detector = SquareDetector(**state["detector"])
        detector.template_ = np.asarray(arrays["detector.template"], dtype=np.float32)
        detector.coarse_template_ = np.asarray(arrays["detector.coarse_template"], dtype=np.float32)
        detector.px_per_square_ = self.px_per_square_
        bins = detector.bins
        if detector.template_.shape != (detector._template_size(self.px_per_square_),) * 2 + (bins,) or detector.coarse_template_.shape != (
            detector._template_size(self.px_per_square_ / 2),
        ) * 2 + (bins,):
            raise ValueError("the square templates have the wrong shape")
        vocabulary = BagOfWords(self.words, self.levels, encoding=self.encoding, seed=self.seed)
        vocabulary._restore({}, {"centres": arrays["vocabulary.centres"]})
        if vocabulary.centres_.shape[1] != 128:
            raise ValueError("the vocabulary has the wrong shape")
        self.detector_, self.vocabulary_ = detector, vocabulary
        self.occupancy_ = LinearModel.from_arrays(arrays, "occupancy.", C=self.occupancy_C)
        self.colour_ = LinearModel.from_arrays(arrays, "colour.", C=self.colour_C)
        self.types_ = {c: LinearModel.from_arrays(arrays, f"type.{c}.", C=self.C, standardise=False) for c in ("white", "black")}
        self.classes_ = self._classes()


# -- evaluation helpers ----------------------------------------------------------------------


def confusion_matrix(truth: typing.Sequence[str], predicted: typing.Sequence[str], labels: typing.Sequence[str]) -> np.ndarray:
    """Counts (len(labels) x len(labels)), rows the true label, columns the predicted one."""
    index = {label: i for i, label in enumerate(labels)}
    matrix = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(truth, predicted):
        if t not in index or p not in index:
            raise ValueError(f"label {t if t not in index else p!r} is not one of {list(labels)}")
        matrix[index[t], index[p]] += 1
    return matrix


def plot_confusion(matrix: np.ndarray, labels: typing.Sequence[str], path: str | os.PathLike[str], *, title: str = "") -> None:
    """Draw a confusion matrix (rows true, columns predicted) as a PNG with OpenCV: counts written in, the diagonal green and
    confusions red, shaded by their share of the row."""
    m = np.asarray(matrix)
    n = len(labels)
    if m.shape != (n, n):
        raise ValueError(f"a {n}-label confusion matrix is {n} x {n}, got {m.shape}")
    cell, left, top = 64, 110, 110 if title else 80
    width, height = left + n * cell + 20, top + n * cell + 40
    image = np.full((height, width, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    rows = m.sum(axis=1, keepdims=True)
    share = np.divide(m, rows, out=np.zeros(m.shape, dtype=float), where=rows > 0)
    for i in range(n):
        for j in range(n):
            x0, y0 = left + j * cell, top + i * cell
            shade = share[i, j] if i == j or m[i, j] == 0 else max(share[i, j], 0.35)  # any confusion shows
            colour = (int(255 - 200 * shade), int(255 - 200 * shade), 255) if i != j else (int(255 - 200 * shade), 255, int(255 - 200 * shade))
            cv2.rectangle(image, (x0, y0), (x0 + cell - 1, y0 + cell - 1), colour, -1)
            cv2.rectangle(image, (x0, y0), (x0 + cell - 1, y0 + cell - 1), (180, 180, 180), 1)
            text = str(int(m[i, j]))
            (tw, th), _ = cv2.getTextSize(text, font, 0.55, 1)
            cv2.putText(image, text, (x0 + (cell - tw) // 2, y0 + (cell + th) // 2), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    for k, label in enumerate(labels):
        (tw, th), _ = cv2.getTextSize(label, font, 0.45, 1)
        cv2.putText(image, label, (left - tw - 8, top + k * cell + (cell + th) // 2), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        # column labels, written upwards
        patch = np.full((th + 8, tw + 4, 3), 255, np.uint8)
        cv2.putText(patch, label, (2, th + 2), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        patch = np.asarray(cv2.rotate(patch, cv2.ROTATE_90_COUNTERCLOCKWISE), dtype=np.uint8)
        x0, y1 = left + k * cell + (cell - patch.shape[1]) // 2, top - 6
        y0 = max(0, y1 - patch.shape[0])
        image[y0:y1, x0 : x0 + patch.shape[1]] = patch[patch.shape[0] - (y1 - y0) :]
    cv2.putText(image, "true \\ recognised", (8, top - 8), font, 0.4, (90, 90, 90), 1, cv2.LINE_AA)
    if title:
        cv2.putText(image, title, (8, 24), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(os.fspath(path), image):
        raise ValueError(f"cannot write {path}")


def recognise_squares(model: PieceRecognizer, camera: typing.Any, board: typing.Any, squares: typing.Iterable[int | str]) -> dict[int, Recognition]:
    """Look at each square with a :class:`~.palm_views.PalmCamera` and recognise what stands there: square index -> answer."""
    wanted = list(squares)
    views = camera.survey(board, wanted)
    return {view.square: model.recognise(view) for view in views}
