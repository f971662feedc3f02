"""Colour and shape features of a tabletop segment, for per-attribute classifiers.

A logistic regression draws straight boundaries, so each feature is chosen to
put one of the task's distinctions (:mod:`.vocabulary`) on a line:

Colour (CIE Lab through OpenCV, L in 0..100, a and b about -128..127) is
measured on the segment's top-facing pixels (those in the upper 40 % of its
height), which the overhead light reaches most evenly; robust statistics keep
a highlight or a stray table pixel from moving it. Red, orange, yellow and
brown differ in hue angle (given as cos/sin, so the circle has no seam) and in
lightness (brown is dark orange), purple and blue in a*, white has low chroma
and high L, green negative a*. The rg chromaticity repeats hue in a form that
shading does not change.

Shape comes from the depth geometry of the visible surface (one oblique view,
so a feature is a cue, not a measurement):

* size and proportion: footprint length, width, height and their ratios
  (cube vs rectangle brick, ball height equal to its width);
* footprint fill: the share of the footprint's minimum-area rectangle and of
  its convex hull that is covered (round footprints fill pi/4 of the
  rectangle; squares, bricks, prisms nearly all);
* the image silhouette's fill of its convex hull: an arch seen from its open
  side shows the table through its tunnel, a notch nothing else has;
* top flatness: the height spread of the top 30 % of points and the share of
  points within 5 mm of the top (flat tops: cube, cylinder, brick, arch);
* sphere fit: rms residual and radius relative to height (a ball fits);
* profiles: the highest point in slices along each footprint axis. A ridge
  (a triangular prism on a face) is peaked across it and flat along it;
  a ball is round both ways; flat tops neither. The lowest point per slice
  along an axis dips in the middle for an arch (legs reach the table, the
  tunnel does not).

What it holds: :func:`colour_features`, :func:`shape_features`,
:func:`feature_vector` and :data:`FEATURE_NAMES` (its fixed order),
:data:`COLOUR_NAMES`, :data:`SHAPE_NAMES`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.tabletop.segmentation import Segment

__all__ = ["COLOUR_NAMES", "FEATURE_NAMES", "SHAPE_NAMES", "colour_features", "feature_vector", "shape_features", "top_pixels"]

COLOUR_NAMES = ("L", "a", "b", "chroma", "hue_cos", "hue_sin", "L_p10", "L_p90", "a_p10", "a_p90", "b_p10", "b_p90", "chroma_r", "chroma_g")
SHAPE_NAMES = (
    "length",
    "width",
    "height",
    "width_over_length",
    "height_over_width",
    "height_over_length",
    "fill_rect",
    "fill_hull",
    "image_fill_hull",
    "top_spread",
    "top_spread_m",
    "near_top_fraction",
    "sphere_residual",
    "sphere_radius_over_height",
    "peak_major",
    "peak_minor",
    "peak_max",
    "peak_min",
    "dip_major",
    "dip_minor",
)
FEATURE_NAMES = COLOUR_NAMES + SHAPE_NAMES

_TOP_FRACTION = 0.6  # colour from points above this share of the height
_CELL_M = 0.003  # footprint grid, about one pixel's footprint at the shoulder camera's range
_BINS = 8  # profile slices per axis


def top_pixels(segment: Segment) -> np.ndarray:
    """The segment's pixels on its top (the faces facing up, which carry its colour best)."""
    heights = segment.heights if len(segment.heights) == len(segment.pixels) else segment.points[:, 2]
    top = heights >= _TOP_FRACTION * max(segment.height, float(np.max(heights)) if len(heights) else 0.0)
    return segment.pixels[top] if top.sum() >= 10 else segment.pixels


def colour_features(frame: RGBDFrame, segment: Segment) -> dict[str, float]:
    """Robust Lab statistics of the segment's top-facing pixels (see the module docstring)."""
    px = top_pixels(segment)
    rgb = frame.rgb[px[:, 0], px[:, 1]].astype(np.float32)
    lab = cv2.cvtColor((rgb / 255.0)[:, None, :], cv2.COLOR_RGB2Lab)[:, 0, :]
    L, a, b = np.median(lab, axis=0)
    chroma = math.hypot(a, b)
    hue = math.atan2(b, a)
    p = np.percentile(lab, [10, 90], axis=0)
    total = rgb.sum(axis=1) + 30.0
    return {
        "L": float(L),
        "a": float(a),
        "b": float(b),
        "chroma": chroma,
        "hue_cos": math.cos(hue) if chroma > 1e-6 else 0.0,
        "hue_sin": math.sin(hue) if chroma > 1e-6 else 0.0,
        "L_p10": float(p[0, 0]),
        "L_p90": float(p[1, 0]),
        "a_p10": float(p[0, 1]),
        "a_p90": float(p[1, 1]),
        "b_p10": float(p[0, 2]),
        "b_p90": float(p[1, 2]),
        "chroma_r": float(np.median(rgb[:, 0] / total)),
        "chroma_g": float(np.median(rgb[:, 1] / total)),
    }


def _fills(local: np.ndarray) -> tuple[float, float]:
    """Covered share of the footprint's minimum-area rectangle and convex hull, on a grid of ``_CELL_M`` cells."""
    cells = np.floor((local - local.min(axis=0)) / _CELL_M).astype(np.int32)
    shape = cells.max(axis=0) + 3
    grid: np.ndarray = np.zeros((int(shape[1]), int(shape[0])), np.uint8)
    grid[cells[:, 1] + 1, cells[:, 0] + 1] = 1
    grid = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))  # the gaps between pixel samples
    area = float(grid.sum())
    ys, xs = np.nonzero(grid)
    corners = np.concatenate([np.stack([xs + dx, ys + dy], axis=1) for dx in (0, 1) for dy in (0, 1)]).astype(np.float32)
    (_, _), (w, h), _ = cv2.minAreaRect(corners)  # cell corners, so the rectangle covers whole cells
    hull = cv2.convexHull(corners)
    return min(1.0, area / max(w * h, 1.0)), min(1.0, area / max(cv2.contourArea(hull), 1.0))


def _image_fill(segment: Segment) -> float:
    px = segment.pixels
    corners = np.concatenate([px[:, ::-1] + np.array([dx, dy]) for dx in (0, 1) for dy in (0, 1)]).astype(np.float32)
    hull = cv2.convexHull(corners)
    return min(1.0, len(px) / max(cv2.contourArea(hull), 1.0))


def _profile(coord: np.ndarray, h: np.ndarray, top: float) -> tuple[float, float]:
    """(peakedness of the slice maxima, middle-over-ends dip of the slice minima), both relative to the height."""
    lo, hi = np.percentile(coord, [1, 99])
    if hi - lo < 1e-6 or top <= 0:
        return 0.0, 0.0
    k = np.clip(((coord - lo) / (hi - lo) * _BINS).astype(int), 0, _BINS - 1)
    highest = np.full(_BINS, -np.inf)
    lowest = np.full(_BINS, np.inf)
    np.maximum.at(highest, k, h)
    np.minimum.at(lowest, k, h)
    filled = np.isfinite(highest)
    inner = filled.copy()
    inner[[0, -1]] = False  # the end slices are the object's edges, low for every shape
    peak = 1.0 - float(np.mean(highest[inner] if inner.any() else highest[filled])) / top
    ends = np.concatenate([lowest[:2], lowest[-2:]])
    middle = lowest[_BINS // 2 - 1 : _BINS // 2 + 1]
    ends, middle = ends[np.isfinite(ends)], middle[np.isfinite(middle)]
    dip = (float(np.mean(middle)) - float(np.mean(ends))) / top if len(ends) and len(middle) else 0.0
    return peak, dip


def _sphere_fit(points: np.ndarray, top: float) -> tuple[float, float]:
    """(rms residual / height, radius / height) of an algebraic least-squares sphere."""
    centred = points - points.mean(axis=0)
    A = np.concatenate([2.0 * centred, np.ones((len(centred), 1))], axis=1)
    rhs = (centred * centred).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    centre = sol[:3]
    radius = math.sqrt(max(float(sol[3] + centre @ centre), 1e-12))
    residual = np.linalg.norm(centred - centre, axis=1) - radius
    return min(float(np.sqrt(np.mean(residual**2))) / top, 5.0), min(radius / top, 10.0)


def shape_features(segment: Segment) -> dict[str, float]:
    """Geometric cues of the segment's visible surface (see the module docstring)."""
    points = segment.points
    heights = segment.heights if len(segment.heights) == len(points) else points[:, 2] - points[:, 2].min()
    top = max(float(segment.height), 1e-3)
    length, width = max(segment.extent[0], 1e-3), max(segment.extent[1], 1e-3)
    c, s = math.cos(segment.yaw), math.sin(segment.yaw)
    d = points[:, :2] - segment.centroid[:2]
    local = np.stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c], axis=1)
    fill_rect, fill_hull = _fills(local)
    upper = heights >= np.percentile(heights, 70)
    spread = float(np.std(heights[upper]))
    peak_major, dip_major = _profile(local[:, 0], heights, top)
    peak_minor, dip_minor = _profile(local[:, 1], heights, top)
    residual, radius = _sphere_fit(points, top)
    return {
        "length": length,
        "width": width,
        "height": top,
        "width_over_length": width / length,
        "height_over_width": top / width,
        "height_over_length": top / length,
        "fill_rect": fill_rect,
        "fill_hull": fill_hull,
        "image_fill_hull": _image_fill(segment),
        "top_spread": spread / top,
        "top_spread_m": spread,
        "near_top_fraction": float(np.mean(heights >= top - 0.005)),
        "sphere_residual": residual,
        "sphere_radius_over_height": radius,
        "peak_major": peak_major,
        "peak_minor": peak_minor,
        "peak_max": max(peak_major, peak_minor),
        "peak_min": min(peak_major, peak_minor),
        "dip_major": dip_major,
        "dip_minor": dip_minor,
    }


def feature_vector(frame: RGBDFrame, segment: Segment) -> np.ndarray:
    """Colour then shape features as one float vector in :data:`FEATURE_NAMES` order."""
    values = {**colour_features(frame, segment), **shape_features(segment)}
    return np.array([values[name] for name in FEATURE_NAMES], dtype=float)
