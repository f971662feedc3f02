"""A closer look before the grasp: one object's footprint from the palm camera straight above it.

The shoulder camera sees the table from 1.4 m at a slant. Its depth noise
(several millimetres there) and the faces it cannot see put a segment's
heading off by 5-20 degrees on a prism, and a ball's centre a few millimetres
towards the camera. A parallel gripper closing on a prism's triangular faces
that far off pinches two corners, turns the prism and squeezes it out. So
before going down the robot looks again, the way the original's palm camera
checked a chess piece: the hand stops with the palm camera straight above the
object, and the object's silhouette in that RGB view gives its centre,
heading and size on the table.

The palm camera has no depth. Its pixels are told apart by colour: each pixel
is compared with the table's colour (the median of the view, which is mostly
table) and the object's (from the shoulder segment), in Lab with lightness
counted half, since shading changes lightness more than hue. The object is
the connected part of the object-coloured pixels at the expected place. Its
pixels' rays are cut with the horizontal plane of its widest section (the
caller knows it from the shape it believes: a box's top, a ball's middle, a
prism's base, which its roof covers), and the minimum-area rectangle of those
points is the answer.

A neighbour of the same colour touching the object joins its silhouette; the
answer is then too large or off-centre and :func:`footprint_from_above`
returns ``None``, so the caller keeps the shoulder's estimate.

The module holds :class:`TopView`, :func:`object_lab`, :func:`outline_height` and :func:`footprint_from_above`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import typing

import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame

__all__ = ["TopView", "footprint_from_above", "object_lab", "outline_height"]

log = logging.getLogger("groundling.tabletop")

_L_WEIGHT = 0.5  # lightness counts half: faces turned from the light are darker, not another hue
_MAX_COLOUR_DIST = 30.0  # an object pixel is within this (weighted Lab) of the object's colour
_MAX_SHIFT_M = 0.05  # how far the object may stand from where the shoulder saw it (a grasp nearby may nudge it)
_AREA_RANGE = (0.45, 1.6)  # and find a footprint this many times the shoulder's


@dataclasses.dataclass(frozen=True)
class TopView:
    """An object's footprint seen from above: centre ``xy`` (base frame, m), ``yaw`` of its major axis, ``extent`` (length, width)."""

    xy: np.ndarray
    yaw: float
    extent: tuple[float, float]
    pixels: int

    def __repr__(self) -> str:
        return (
            f"<TopView at ({self.xy[0]:.3f}, {self.xy[1]:.3f}) m, {self.extent[0] * 1000:.0f} x {self.extent[1] * 1000:.0f} mm, "
            f"yaw {math.degrees(self.yaw):.0f} deg, {self.pixels} px>"
        )


def outline_height(shape: str, table_z: float, top_z: float) -> float:
    """The height of a toy's widest section, which is its silhouette from above: a ball's middle, a prism's base, else its top."""
    if shape == "ball":
        return (table_z + top_z) / 2
    if shape == "triangle":
        return table_z
    return top_z


def _lab(rgb: np.ndarray) -> np.ndarray:
    lab = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    return lab * np.array([_L_WEIGHT, 1.0, 1.0], dtype=np.float32)


def object_lab(frame: RGBDFrame, pixels: np.ndarray) -> np.ndarray:
    """The median colour (Lab, L weighted as the matching weighs it) of an object's ``pixels`` ``(row, col)`` in ``frame``."""
    px = np.asarray(pixels, dtype=int)
    rgb = frame.rgb[px[:, 0], px[:, 1]][:, None, :]
    return np.median(_lab(rgb)[:, 0, :], axis=0)


def _rays_to_plane(frame: RGBDFrame, rows: np.ndarray, cols: np.ndarray, z: float) -> np.ndarray:
    """Where the pixels' rays meet the horizontal plane at height ``z`` (base frame), as (n, 2)."""
    T = frame.T_base_camera
    rays = np.stack([(cols + 0.5 - frame.cx) / frame.fx, (rows + 0.5 - frame.cy) / frame.fy, np.ones(len(rows))], axis=1) @ T[:3, :3].T
    origin = T[:3, 3]
    t = (z - origin[2]) / rays[:, 2]
    return origin[:2] + t[:, None] * rays[:, :2]


def _none(why: str) -> TopView | None:
    log.info("closer look: %s", why)
    return None


def footprint_from_above(
    frame: RGBDFrame, expected_xy: typing.Sequence[float], expected_extent: typing.Sequence[float], outline_z: float, colour: np.ndarray
) -> TopView | None:
    """The footprint of the object of ``colour`` (:func:`object_lab`) expected at ``expected_xy``, from a palm ``frame`` above it.

    ``outline_z`` is the height (base frame) of the object's widest section,
    whose edge is the silhouette seen from above: its top for a box or a
    standing cylinder, its middle for a ball, the table for a prism's roof.
    Cut at another height the size comes out scaled by the ratio of distances.

    ``None`` when no such silhouette is there or it is not plausibly the same
    object (moved too far, or of another size: merged with a neighbour, half hidden).
    """
    lab = _lab(frame.rgb)
    table = np.median(lab.reshape(-1, 3)[::7], axis=0)
    colour = np.asarray(colour, dtype=np.float32)
    d_obj = np.linalg.norm(lab - colour, axis=2)
    d_table = np.linalg.norm(lab - table, axis=2)
    if float(np.linalg.norm(colour - table)) < 8.0:
        return _none("the object looks like the table")
    mask = ((d_obj < d_table) & (d_obj < _MAX_COLOUR_DIST)).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count < 2:
        return _none("nothing of the object's colour in view")
    expected = np.asarray(expected_xy[:2], dtype=float)
    expected_area = max(float(expected_extent[0]) * float(expected_extent[1]), 1e-6)
    best: TopView | None = None
    best_shift = math.inf
    seen = []
    for k in range(1, count):
        if stats[k, cv2.CC_STAT_AREA] < 20:
            continue
        x0, y0 = stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_TOP]
        x1, y1 = x0 + stats[k, cv2.CC_STAT_WIDTH], y0 + stats[k, cv2.CC_STAT_HEIGHT]
        if x0 == 0 or y0 == 0 or x1 == frame.width or y1 == frame.height:
            continue  # cut by the image border: not a whole footprint
        rows, cols = np.nonzero(labels[y0:y1, x0:x1] == k)
        view = _footprint(frame, rows + y0, cols + x0, outline_z)
        shift = float(np.linalg.norm(view.xy - expected))
        ratio = view.extent[0] * view.extent[1] / expected_area
        seen.append(f"{shift * 1000:.0f} mm away, {ratio:.2f} times the area")
        if shift <= _MAX_SHIFT_M and _AREA_RANGE[0] <= ratio <= _AREA_RANGE[1] and shift < best_shift:
            best, best_shift = view, shift
    if best is None:
        return _none("no silhouette of the object's colour and size near it (" + ("; ".join(seen) or "none whole in view") + ")")
    return best


def _footprint(frame: RGBDFrame, rows: np.ndarray, cols: np.ndarray, z: float) -> TopView:
    """The minimum-area rectangle of a silhouette's pixels cut with the horizontal plane at ``z``."""
    xy = _rays_to_plane(frame, rows, cols, z)
    (cx, cy), (w, h), angle = cv2.minAreaRect(xy.astype(np.float32))
    yaw = math.radians(angle) if w >= h else math.radians(angle) + math.pi / 2
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    length, width = max(w, h), min(w, h)
    centre = np.array([cx, cy])
    return TopView(centre, float(yaw), (float(length), float(width)), len(rows))
