"""Finding one piece in a palm-camera crop: a classifier trained on this image alone, then the piece's blob and its moments.

The original robot (Gambit, Matuszek et al. 2011) servoed on off-centre
pieces this way: the gripper goes above where the piece should be, the palm
camera takes one image, and a crop around the expected position is split into
piece and background by a classifier *trained on that image*: the middle of
the crop is mostly piece (positive examples), its border is mostly board
(negative examples). Nothing is learned beforehand, so it works for any set,
board and lighting. :func:`segment_piece` does that on one RGB crop -- pure
image code: no camera, arm or simulator.

1. **Colours.** Every pixel's CIE Lab colour (optionally with the gradient
   of L, ``texture``), clustered by one Gaussian mixture for the whole crop
   (``components`` diagonal Gaussians; deterministic farthest-point start, a
   few k-means and EM steps; a variance floor, so a flat colour is one
   component rather than a spike). These are the classifier's bins: a soft
   colour histogram fitted to this image.
2. **Per-image classifier.** Each class has its own weights on those shared
   components (a tied mixture): the *piece* class from the pixels of a disc in
   the middle (radius ``centre_frac`` of the crop's side, centred on
   ``centre_px`` when given), the *board* class from the band along the
   crop's edge (``border_frac`` of the side wide). A pixel is piece where the
   log-likelihood ratio of the two exceeds ``first_threshold``. The band is
   split into ``sectors`` around the middle and the board's weights are the
   *median* over the sectors: a piece pushed into one corner of its square
   reaches into two or three sectors of the band, and would otherwise teach
   the board class its own colours.
3. **Blob.** The mask (the band excluded: the crop's edge is never piece) is
   cleaned (one-pixel cracks closed, specks opened away, holes filled); the
   connected component covering most of the middle disc is the piece, joined
   by any other covering a quarter as much (a piece split by a highlight that
   matches the board), and the convex hull of that is taken. A piece on a
   neighbouring square reaching into the crop is a separate component and is
   left out.
4. **Refinement.** ``refine`` times, the classifier is trained again on the
   blob (eroded) against everything away from it, which is far cleaner than
   middle against border, and the blob is found again; now it may reach into
   the band where it grew from (``band_reach``), so a piece at the crop's edge
   is not cut off there.
5. **Checks.** None when nothing covers ``min_overlap`` of the middle disc,
   when the blob is smaller than ``min_area_frac`` or larger than
   ``max_area_frac`` of the crop (the whole square "found"), or when the last
   classifier hardly tells it from the rest (mean log-likelihood ratio inside
   minus outside below ``min_contrast``). An empty square gives the two
   classes the same colours, and nothing passes the first threshold.
6. **Moments.** The blob's centroid, and the principal axes of its second
   moments (full lengths of the ellipse with the same moments: four standard
   deviations along each), say where the piece is and how it is turned.

Image coordinates follow OpenCV: ``u`` to the right, ``v`` down, integer
coordinates at pixel centres; ``angle_rad`` is the direction of the major
axis, ``atan2(dv, du)``, in ``(-pi/2, pi/2]``. The same image and options
always give the same answer.

What it holds: :class:`PieceBlob` and :func:`segment_piece`.

Example::

    blob = segment_piece(crop)                    # a board-aligned crop of one square
    if blob is not None:
        du, dv = np.subtract(blob.centroid_px, ((crop.shape[1] - 1) / 2, (crop.shape[0] - 1) / 2))
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

__all__ = ["PieceBlob", "segment_piece"]

_FLOOR_STD = np.array([1.5, 1.0, 1.0])  # Lab units: the least spread of a mixture component
_TEXTURE_FLOOR_STD = 1.0  # gradient-of-L units, likewise
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@dataclasses.dataclass(eq=False)
class PieceBlob:
    """A piece found in a crop: centroid ``(u, v)`` px, ``axes`` (major, minor) full lengths px, ``angle_rad`` of the major axis.

    ``area_px`` is the blob's pixel count, ``mask`` the blob (bool, the crop's
    shape), ``contrast`` how clearly the classifier told it from the rest
    (mean log-likelihood ratio inside minus outside).
    """

    centroid_px: tuple[float, float]
    axes: tuple[float, float]
    angle_rad: float
    area_px: int
    mask: np.ndarray
    contrast: float = 0.0

    @property
    def elongation(self) -> float:
        """Major over minor axis (1 for a disc)."""
        return self.axes[0] / max(self.axes[1], 1e-9)

    def __repr__(self) -> str:
        u, v = self.centroid_px
        return (
            f"<PieceBlob at ({u:.1f}, {v:.1f}) px, {self.axes[0]:.1f} x {self.axes[1]:.1f} px, "
            f"{math.degrees(self.angle_rad):.0f} deg, {self.area_px} px, contrast {self.contrast:.1f}>"
        )


class _Mixture:
    """Diagonal Gaussian mixture over the crop's pixels, fitted deterministically.

    The centres start by farthest-point sampling from the pixel nearest the
    median (so a flat colour covering half the crop gets one component, not
    several copies of it; sampling stops when every pixel is within two floor
    deviations of a centre), then a few rounds of k-means, then EM.
    """

    def __init__(self, X: np.ndarray, components: int, floor: np.ndarray, iterations: int = 8) -> None:
        k = max(1, min(components, len(X) // 8))
        variance_floor = floor**2
        scaled = X / floor
        centres = [int(np.argmin(((scaled - np.median(scaled, axis=0)) ** 2).sum(axis=1)))]
        nearest = ((scaled - scaled[centres[0]]) ** 2).sum(axis=1)
        while len(centres) < k and nearest.max() > 4.0:
            centres.append(int(np.argmax(nearest)))
            nearest = np.minimum(nearest, ((scaled - scaled[centres[-1]]) ** 2).sum(axis=1))
        means = scaled[centres]
        for _ in range(4):
            labels = np.argmin(((scaled[:, None, :] - means[None]) ** 2).sum(axis=2), axis=1)
            means = np.stack([scaled[labels == j].mean(axis=0) if np.any(labels == j) else means[j] for j in range(len(means))])
        resp = np.eye(len(means))[labels]
        for step in range(iterations + 1):
            mass = resp.sum(axis=0) + 1e-9
            self.weights = mass / mass.sum()
            self.means = (resp.T @ X) / mass[:, None]
            self.vars = np.maximum((resp.T @ X**2) / mass[:, None] - self.means**2, 0.0) + variance_floor
            if step < iterations:
                resp = self.responsibilities(X)

    def responsibilities(self, X: np.ndarray) -> np.ndarray:
        """How much each component explains each pixel, (n, k), rows summing to 1."""
        d2 = ((X[:, None, :] - self.means[None]) ** 2 / self.vars[None]).sum(axis=2)
        log = np.log(self.weights)[None] - 0.5 * (d2 + np.log(2 * np.pi * self.vars).sum(axis=1)[None])
        log -= log.max(axis=1, keepdims=True)
        r = np.exp(log)
        return r / r.sum(axis=1, keepdims=True)


def _class_score(R: np.ndarray, priors: np.ndarray, positive: np.ndarray, negative: np.ndarray | list[np.ndarray], smoothing: float = 0.01) -> np.ndarray:
    """Log-likelihood ratio per pixel of two classes with their own weights on the shared components (equal priors).

    ``p(x | class) = sum_k w_k(class) N_k(x)`` and ``N_k(x) = R[x, k] p(x) / prior_k``,
    so the ratio needs only the responsibilities ``R``. A class's weights are
    the mean responsibilities over its pixels; for a list of pixel sets, the
    per-component median over the sets (renormalised).
    """
    k = R.shape[1]
    if isinstance(negative, list):
        shares = np.median(np.stack([R[part].mean(axis=0) for part in negative]), axis=0)
        shares /= max(float(shares.sum()), 1e-9)
    else:
        shares = R[negative].mean(axis=0)
    w_pos = (R[positive].mean(axis=0) + smoothing / k) / priors
    w_neg = (shares + smoothing / k) / priors
    return np.log(R @ w_pos) - np.log(R @ w_neg)


def _features(rgb: np.ndarray, texture: float) -> np.ndarray:
    """Per pixel: CIE Lab and, if ``texture`` > 0, the gradient magnitude of L times ``texture``; (H*W, 3 or 4)."""
    lab = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    if texture <= 0:
        return lab.reshape(-1, 3).astype(np.float64)
    L = lab[:, :, 0]
    gx, gy = cv2.Sobel(L, cv2.CV_32F, 1, 0, ksize=3) / 8.0, cv2.Sobel(L, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    return np.dstack([lab, np.sqrt(gx * gx + gy * gy) * texture]).reshape(-1, 4).astype(np.float64)


def _note(reasons: list[str] | None, reason: str) -> None:
    if reasons is not None:
        reasons.append(reason)


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every region of background not connected to the crop's edge filled in."""
    _, labels = cv2.connectedComponents((~mask).astype(np.uint8), connectivity=4)
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return ~np.isin(labels, edge[edge > 0])


def _hull(mask: np.ndarray) -> np.ndarray:
    """The filled convex hull of a mask's pixels."""
    points = cv2.findNonZero(mask.astype(np.uint8))
    out = np.zeros(mask.shape, dtype=np.uint8)
    if points is not None:
        cv2.fillConvexPoly(out, cv2.convexHull(points), 1)
    return out.astype(bool) | mask


def _blob(mask: np.ndarray, seed: np.ndarray, kernel: np.ndarray, min_overlap: int, hull: bool) -> np.ndarray | None:
    """The piece's region in a classified mask (step 3 of the module docstring), or None if nothing covers ``min_overlap`` of ``seed``."""
    cleaned = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, _CROSS)  # one-pixel cracks only: never bridges to a neighbour
    cleaned = _fill_holes(cv2.morphologyEx(cleaned, cv2.MORPH_OPEN, kernel).astype(bool))
    count, labels = cv2.connectedComponents(cleaned.astype(np.uint8), connectivity=8)
    if count <= 1:
        return None
    overlap = np.bincount(labels[seed], minlength=count)[1:]
    if overlap.max() < max(1, min_overlap):
        return None
    region = np.isin(labels, np.flatnonzero(overlap >= max(1.0, 0.25 * overlap.max())) + 1)
    return _hull(region) if hull else region


def _moments(blob: np.ndarray) -> tuple[tuple[float, float], tuple[float, float], float]:
    """Centroid (u, v), full axis lengths (major, minor) and major-axis angle of a mask."""
    v, u = np.nonzero(blob)
    cu, cv_ = float(u.mean()), float(v.mean())
    cov = np.cov(np.stack([u - cu, v - cv_]), bias=True) if len(u) > 1 else np.zeros((2, 2))
    values, vectors = np.linalg.eigh(cov)
    major, minor = 4.0 * math.sqrt(max(values[1], 0.0)), 4.0 * math.sqrt(max(values[0], 0.0))
    angle = math.atan2(vectors[1, 1], vectors[0, 1])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return (cu, cv_), (major, minor), angle


def segment_piece(
    rgb: np.ndarray,
    *,
    centre_frac: float = 0.22,
    border_frac: float = 0.1,
    centre_px: tuple[float, float] | None = None,
    components: int = 8,
    sectors: int = 8,
    first_threshold: float = 0.25,
    threshold: float = 0.0,
    refine: int = 1,
    min_overlap: float = 0.1,
    min_area_frac: float = 0.03,
    max_area_frac: float = 0.7,
    min_contrast: float = 0.25,
    band_reach: bool = True,
    hull: bool = True,
    texture: float = 0.0,
    reasons: list[str] | None = None,
) -> PieceBlob | None:
    """The piece in an RGB crop (H x W x 3 uint8) around where it should be, or None if there is none (see the module docstring).

    ``centre_frac``: radius of the middle disc (positive examples) as a
    fraction of the crop's shorter side; ``border_frac``: width of the edge
    band (negative examples), likewise; ``centre_px``: where the middle disc
    is centred (default the crop's centre), e.g. where an earlier look found the
    piece. When None is returned and ``reasons`` is a list, why is appended to it.
    """
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"segment_piece takes an (H, W, 3) RGB image, got {getattr(rgb, 'shape', type(rgb).__name__)}")
    if not 0.0 < centre_frac < 0.5 or not 0.0 < border_frac < 0.5:
        raise ValueError(f"centre_frac and border_frac must be in (0, 0.5), got {centre_frac} and {border_frac}")
    h, w = rgb.shape[:2]
    side = min(h, w)
    if side < 12:
        raise ValueError(f"a {w} x {h} crop is too small to segment")
    if rgb.dtype != np.uint8:
        rgb = np.clip(rgb, 0, 255).astype(np.uint8)

    centre = ((w - 1) / 2.0, (h - 1) / 2.0) if centre_px is None else (float(centre_px[0]), float(centre_px[1]))
    v, u = np.mgrid[:h, :w]
    band = max(1, round(border_frac * side))
    border = np.zeros((h, w), dtype=bool)
    border[:band], border[-band:], border[:, :band], border[:, -band:] = True, True, True, True
    inner = ((u - centre[0]) ** 2 + (v - centre[1]) ** 2 <= (centre_frac * side) ** 2) & ~border
    if inner.sum() < 8:
        _note(reasons, "the middle disc lies in the border band")
        return None
    sector = np.floor((np.arctan2(v - (h - 1) / 2.0, u - (w - 1) / 2.0) + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    parts = [p for p in ((border & (sector == k)).ravel() for k in range(sectors)) if p.sum() >= 4]
    r = max(1, round(side / 40))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))

    X = _features(rgb, texture)
    floor = _FLOOR_STD if X.shape[1] == 3 else np.append(_FLOOR_STD, _TEXTURE_FLOOR_STD)
    mixture = _Mixture(X, components, floor)
    R = mixture.responsibilities(X)

    score = _class_score(R, mixture.weights, inner.ravel(), parts).reshape(h, w)
    blob = _blob((score > first_threshold) & ~border, inner, kernel, int(min_overlap * inner.sum()), hull)
    if blob is None:
        _note(reasons, "nothing stands out over the middle of the crop")
        return None
    for _ in range(max(0, refine)):
        eroded = cv2.erode(blob.astype(np.uint8), kernel).astype(bool)
        grown = cv2.dilate(blob.astype(np.uint8), kernel, iterations=2).astype(bool)
        positive = eroded if eroded.sum() >= 8 else blob
        if (~grown).sum() < 8:
            break
        score = _class_score(R, mixture.weights, positive.ravel(), (~grown).ravel()).reshape(h, w)
        allowed = ~border | grown if band_reach else ~border
        found = _blob((score > threshold) & allowed, blob & inner, kernel, int(min_overlap * inner.sum()), hull)
        if found is None:
            _note(reasons, "the refined classifier lost the piece")
            return None
        blob = found
    area = int(blob.sum())
    if not min_area_frac * h * w <= area <= max_area_frac * h * w:
        _note(reasons, f"the blob covers {area / (h * w):.2f} of the crop")
        return None
    contrast = float(score[blob].mean() - score[~blob].mean())
    if contrast < min_contrast:
        _note(reasons, f"the blob hardly stands out (contrast {contrast:.2f})")
        return None
    centroid, axes, angle = _moments(blob)
    return PieceBlob(centroid, axes, angle, area, blob, contrast)
