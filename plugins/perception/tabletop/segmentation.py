"""Tabletop segmentation: the table plane and the things standing on it, from one shoulder RGB-D frame.

Everything a picker or a classifier needs about "what is on the table" comes
from the camera frame alone (:class:`groundling.bus.sensors.RGBDFrame`); the
module never touches the simulator. The steps, each a handful of array
operations over the whole image (no per-pixel Python):

1. **Plane.** A seeded RANSAC (the general one of the chess board locator,
   :func:`~groundling.plugins.perception.chess.board.fit_plane_ransac`) on a
   sparse depth cloud finds the dominant plane; it is the table only if it is
   roughly horizontal in the base frame (gravity is known, the table's height
   is not assumed) and explains enough of the view. A plane from a previous
   frame (``table_model``) is refitted instead of searched when it still holds.
2. **Height map.** Height above the plane is linear in depth along each
   pixel's ray, ``h = z * g(u, v) + c``, so the whole map costs one multiply
   and add. It is median-filtered (5 x 5) before thresholding, which brings the
   PrimeSense noise (sigma = k z^2, about 3 mm at 1.5 m) under a millimetre; a
   pixel stands on the table when its smoothed height exceeds ``min_height_m``
   or four sigmas of that residual noise, whichever is larger.
3. **Cuts.** Inside the above-table mask, pixels on a jump of height (one
   object seen in front of another) or on an edge of chromaticity (two
   touching objects of different colours) are taken out before labelling.
   Chromaticity ``(r, g) / (r + g + b)`` does not change with shading, so the
   lit top and shaded sides of one object are not cut apart.
4. **Components.** ``cv2.connectedComponentsWithStats`` labels the cut mask;
   specks are dropped and the cut pixels are given back to the neighbouring
   component by a few masked dilations, so outlines are not eroded.
5. **Classes.** A component taller than ``max_object_height_m`` is the arm
   (or a hand); a wide, low one with a hollow footprint is the bin, reported as
   :class:`BinEstimate` so a picker can place into it; anything else too large
   to be a toy is left out. The rest are :class:`Segment` objects.
6. **Twins.** Touching toys of one colour and height leave no cut between
   them. A segment longer than any toy (``max_toy_length_m``; toys are 3-6 cm)
   is two of them, and is measured again as two halves split across its major
   axis where the two means of its points along that axis meet.

Geometry of a segment is measured on its base-frame points dropped onto the
table plane: yaw from the footprint's principal axis (from the minimum-area
rectangle when the footprint is near-square and PCA's axis is arbitrary),
extent as the robust range along the two axes plus one pixel's footprint (the
samples sit at pixel centres), the centroid's xy at the middle of those
ranges, its z half way up.

A frame without depth, or without a table in view, gives
``status="no_table"`` with a reason; nothing raises for a frame's content.

What it holds:

* :func:`segment_frame` -- the whole pass.
* :class:`SegmentationResult`, :class:`Segment`, :class:`BinEstimate` -- its results.
* :func:`fit_table` -- the plane step on its own.
* :func:`measure_pixels` -- a segment measured at given pixels (another segmenter's object).
"""

from __future__ import annotations

import dataclasses
import math
import typing

import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.board import fit_plane_ransac

__all__ = ["NO_TABLE", "OK", "BinEstimate", "Segment", "SegmentationResult", "Segmenter", "fit_table", "measure_pixels", "segment_frame"]

OK = "ok"
NO_TABLE = "no_table"
_K_AXIAL_PER_M = 1.425e-3  # PrimeSense axial noise, sigma = k z^2 (the simulated camera's model)
_MEDIAN_NOISE_FACTOR = 0.35  # residual sigma of a 5 x 5 median of quantised noisy depth, relative to sigma


@dataclasses.dataclass(eq=False)
class Segment:
    """One object standing on the table (see docs/tabletop.md, "Perception").

    ``points`` are base-frame points of its visible surface, ``centroid`` the
    top-surface centre in xy at mid height, ``top_z`` a robust highest point
    (98th percentile of the median-filtered height map, so the sensor noise
    does not lift it), ``yaw`` the
    footprint's major axis in the base frame (in [-pi/2, pi/2)), ``extent``
    the footprint's length and width along the major and minor axes.
    ``pixels`` are (row, col) image pixels, ``bbox`` (row0, col0, row1, col1)
    with exclusive ends, ``crop`` the RGB image inside it. ``height`` is
    ``top_z`` above the table under the object, ``heights`` each point's
    height above the table from the median-filtered map (the raw one is noise
    at the scale of a ball's curvature), ``in_bin`` says it stands inside the bin's footprint.
    """

    index: int
    points: np.ndarray
    centroid: np.ndarray
    top_z: float
    yaw: float
    extent: tuple[float, float]
    pixels: np.ndarray
    bbox: tuple[int, int, int, int]
    crop: np.ndarray
    height: float = 0.0
    heights: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    in_bin: bool = False

    def __repr__(self) -> str:
        c = self.centroid
        return (
            f"<Segment {self.index} at ({c[0]:.3f}, {c[1]:.3f}) m, {self.extent[0] * 1000:.0f} x "
            f"{self.extent[1] * 1000:.0f} x {self.height * 1000:.0f} mm, yaw {math.degrees(self.yaw):.0f} deg, "
            f"{len(self.pixels)} px{', in bin' if self.in_bin else ''}>"
        )


@dataclasses.dataclass(eq=False)
class BinEstimate:
    """The open bin: its outer footprint (centre, yaw, size along its own axes), rim height and wall thickness.

    ``inner`` is the footprint inside the walls, where a picker should aim.
    """

    centre: np.ndarray  # (3,) base frame, on the table
    yaw: float
    outer: tuple[float, float]
    inner: tuple[float, float]
    rim_z: float
    wall_m: float
    pixels: np.ndarray

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which base-frame xy points (N, 2) lie inside the walls (shrunk by ``margin``)."""
        local = _to_local(np.atleast_2d(np.asarray(xy, dtype=float)), self.centre[:2], self.yaw)
        return (np.abs(local[:, 0]) <= self.inner[0] / 2 - margin) & (np.abs(local[:, 1]) <= self.inner[1] / 2 - margin)

    def __repr__(self) -> str:
        return (
            f"<BinEstimate at ({self.centre[0]:.3f}, {self.centre[1]:.3f}) m, outer {self.outer[0] * 1000:.0f} x "
            f"{self.outer[1] * 1000:.0f} mm, rim {self.rim_z * 1000:.0f} mm>"
        )


@dataclasses.dataclass(eq=False)
class SegmentationResult:
    """The segments of one frame, the table plane ``(a, b, c, d)`` (unit normal up, ax + by + cz + d = 0), and what was left out.

    ``excluded`` lists ``(reason, pixel count)`` for components that are not
    objects (the arm, oversize things); ``bin`` is the bin when one is seen.
    ``height_map`` is the smoothed height above the plane (m, 0 where no depth).
    """

    status: str
    reason: str = ""
    segments: list[Segment] = dataclasses.field(default_factory=list)
    plane: tuple[float, float, float, float] | None = None
    bin: BinEstimate | None = None
    excluded: list[tuple[str, int]] = dataclasses.field(default_factory=list)
    height_map: np.ndarray | None = None
    stamp: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == OK

    def __repr__(self) -> str:
        if not self.ok:
            return f"<SegmentationResult {self.status}: {self.reason}>"
        extra = f", bin at ({self.bin.centre[0]:.2f}, {self.bin.centre[1]:.2f})" if self.bin is not None else ""
        return f"<SegmentationResult ok, {len(self.segments)} segments{extra}, {len(self.excluded)} excluded>"


# -- the plane -----------------------------------------------------------------------------


def fit_table(
    frame: RGBDFrame,
    *,
    previous: tuple[float, float, float, float] | np.ndarray | None = None,
    seed: int = 0,
    stride: int = 8,
    max_tilt_deg: float = 15.0,
    min_fraction: float = 0.25,
) -> tuple[np.ndarray | None, str]:
    """The table plane ``(a, b, c, d)`` with its normal pointing up, or ``(None, reason)``.

    The plane must be within ``max_tilt_deg`` of horizontal in the base frame,
    below the camera, and hold ``min_fraction`` of the sparse cloud; a
    ``previous`` plane is refitted to its inliers when it still holds that
    share, which skips the search.
    """
    if frame.depth is None:
        return None, "the camera sends no depth"
    cloud = frame.point_cloud(stride=stride)
    if len(cloud) < 50:
        return None, f"only {len(cloud)} depth readings in the sparse cloud"
    camera = frame.T_base_camera[:3, 3]
    threshold = max(0.012, 4.0 * _K_AXIAL_PER_M * float(np.median(np.linalg.norm(cloud - camera, axis=1))) ** 2)
    normal: np.ndarray | None = None
    offset = 0.0
    inliers: np.ndarray | None = None
    if previous is not None:
        p = np.asarray(previous, dtype=float)
        near = np.abs(cloud @ p[:3] + p[3]) < threshold
        if near.mean() >= min_fraction:
            normal, offset = _lsq_plane(cloud[near])
            inliers = np.abs(cloud @ normal + offset) < threshold
    if normal is None:
        # hypotheses are scored on a quarter of the sparse cloud (the search dominates the pass), then refitted on all of it
        fit = fit_plane_ransac(cloud[::4], threshold, np.random.default_rng(seed), iterations=120)
        if fit is None:
            return None, "no plane in the depth cloud"
        near = np.abs(cloud @ fit[0] + fit[1]) < threshold
        normal, offset = _lsq_plane(cloud[near]) if near.sum() >= 3 else fit[:2]
        inliers = np.abs(cloud @ normal + offset) < threshold
    assert normal is not None and inliers is not None
    if normal @ camera + offset < 0:
        normal, offset = -normal, -offset
    tilt = math.degrees(math.acos(min(1.0, abs(float(normal[2])))))
    if normal[2] < 0 or tilt > max_tilt_deg:
        return None, f"the dominant plane is tilted {tilt:.0f} deg from horizontal, not a table"
    fraction = float(inliers.mean())
    if fraction < min_fraction:
        return None, f"the best horizontal plane holds only {fraction:.0%} of the depth readings"
    return np.array([*normal, offset]), ""


def _lsq_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal = vectors[:, 0]
    return normal, -float(normal @ centroid)


# -- geometry helpers ------------------------------------------------------------------------


def _to_local(xy: np.ndarray, centre: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    d = xy - centre
    return np.stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c], axis=1)


def _wrap_axis(angle: float) -> float:
    """An axis direction folded into [-pi/2, pi/2)."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


def footprint_axes(xy: np.ndarray) -> float:
    """The yaw of a footprint's major axis: PCA, or the minimum-area rectangle's side when PCA's axis is arbitrary.

    A square or round footprint has two equal principal variances, so PCA's
    axis is noise; the rectangle's side is then the one a gripper should align with.
    """
    centred = xy - xy.mean(axis=0)
    values, vectors = np.linalg.eigh(centred.T @ centred)
    major = vectors[:, 1]
    if values[1] > 1.3 * max(values[0], 1e-12):
        return _wrap_axis(math.atan2(major[1], major[0]))
    (_, _), (w, h), angle = cv2.minAreaRect(xy.astype(np.float32))
    yaw = math.radians(angle) if w >= h else math.radians(angle) + math.pi / 2
    return _wrap_axis(yaw)


def _major_coordinate(segment: Segment, plane: np.ndarray) -> np.ndarray:
    """Each of the segment's points (pixels) along its major axis, on the table, from its centre (m)."""
    n = np.asarray(plane[:3], dtype=float)
    flat = segment.points - segment.heights[:, None] * n if len(segment.heights) == len(segment.points) else segment.points
    axis = np.array([math.cos(segment.yaw), math.sin(segment.yaw)])
    return (flat[:, :2] - segment.centroid[:2]) @ axis


def _robust_range(values: np.ndarray, trim: float = 1.0) -> tuple[float, float]:
    lo, hi = np.percentile(values, [trim, 100.0 - trim])
    return float(lo), float(hi)


# -- the pass --------------------------------------------------------------------------------


@dataclasses.dataclass
class Segmenter:
    """The segmentation pass with its parameters (see the module docstring for what each step does).

    Sizes in metres: ``min_height_m`` above the table to count as an object,
    ``max_object_height_m`` and ``max_object_extent_m`` for a toy (taller is the
    arm, larger is the bin or something else), ``max_toy_length_m`` (a longer
    segment is split in two: touching toys of one colour), ``min_object_width_m`` (narrower
    is a sliver of the bin or the arm), ``min_area_m2`` of visible
    surface for a component to count; ``height_jump_m`` per pixel and
    ``chroma_edge`` (chromaticity per pixel) for the cuts; ``seed`` seeds the RANSAC.
    """

    min_height_m: float = 0.006
    max_object_height_m: float = 0.12
    max_object_extent_m: float = 0.13
    max_toy_length_m: float = 0.072
    min_area_m2: float = 1.0e-4
    min_object_width_m: float = 0.015
    height_jump_m: float = 0.012
    chroma_edge: float = 0.06
    cut_colour: bool = True
    seed: int = 0

    def segment(self, frame: RGBDFrame, table_model=None) -> SegmentationResult:
        plane, reason = fit_table(frame, previous=table_model, seed=self.seed)
        if plane is None:
            return SegmentationResult(NO_TABLE, reason, stamp=frame.stamp)
        depth, valid, z, gain, c0, smooth = _height_map(frame, plane)
        sigma = _K_AXIAL_PER_M * z * z * np.abs(gain)
        threshold = np.maximum(np.float32(self.min_height_m), 4.0 * _MEDIAN_NOISE_FACTOR * sigma)
        mask = valid & (smooth > threshold)
        result = SegmentationResult(OK, plane=(float(plane[0]), float(plane[1]), float(plane[2]), float(plane[3])), height_map=smooth, stamp=frame.stamp)
        if not mask.any():
            return result

        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        r0, r1 = max(rows[0] - 2, 0), min(rows[-1] + 3, frame.height)
        q0, q1 = max(cols[0] - 2, 0), min(cols[-1] + 3, frame.width)
        roi_mask = mask[r0:r1, q0:q1]
        cut = self._cuts(frame.rgb[r0:r1, q0:q1], smooth[r0:r1, q0:q1])
        keep = (roi_mask & ~cut).astype(np.uint8)
        _, labels, stats, _ = cv2.connectedComponentsWithStats(keep, connectivity=4)
        # specks go: a pixel at depth z sees (z / f)^2 of surface, so the area floor does not depend on range;
        # z is the table's (most of the view), not the mask's, which an arm close to the camera would dominate
        pixel_area = float(np.median(z[valid][::16])) ** 2 / (frame.fx * frame.fy)
        small = stats[:, cv2.CC_STAT_AREA] * pixel_area < self.min_area_m2
        small[0] = True
        labels[small[labels]] = 0
        labels = labels.astype(np.float32)  # cv2.dilate takes float labels (exact below 2^24)
        kernel = np.ones((3, 3), np.uint8)
        for _ in range(3):  # give the cut pixels back to their neighbours
            grow = roi_mask & (labels == 0)
            if not grow.any():
                break
            labels = np.where(grow, cv2.dilate(labels, kernel), labels)
        labels = labels.astype(np.int32)

        flat = labels.ravel()
        idx = np.flatnonzero(flat)
        if len(idx) == 0:
            return result
        order = idx[np.argsort(flat[idx], kind="stable")]
        _, starts = np.unique(flat[order], return_index=True)
        groups = np.split(order, starts[1:])
        roi_w = q1 - q0
        candidates = []
        for group in groups:
            pr, pc = group // roi_w + r0, group % roi_w + q0
            candidates += self._measure_split(frame, plane, depth, pr, pc, smooth, gain, float(c0))
        bins = [c for c in candidates if c is not None and c[0] == "bin"]
        if bins:
            result.bin = max(bins, key=lambda c: len(c[1].pixels))[1]
        for c in candidates:
            if c is None:
                continue
            kind, item = c
            if kind == "object":
                item.index = len(result.segments)
                if result.bin is not None:
                    item.in_bin = bool(result.bin.contains(item.centroid[None, :2])[0])
                result.segments.append(item)
            elif kind == "bin":
                if item is not result.bin:
                    result.excluded.append(("a second bin-like component", len(item.pixels)))
            else:
                result.excluded.append((kind, int(item)))
        return result

    def _cuts(self, rgb: np.ndarray, height: np.ndarray) -> np.ndarray:
        """Pixels on a height jump or a chromaticity edge, where touching or overlapping objects meet."""
        gx = cv2.Sobel(height, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(height, cv2.CV_32F, 0, 1, ksize=3)
        cut = np.maximum(np.abs(gx), np.abs(gy)) > 8.0 * self.height_jump_m  # Sobel is 8x the per-pixel slope
        if self.cut_colour:
            f = rgb.astype(np.float32)
            total = f.sum(axis=2) + 30.0  # regularised: dark pixels have noisy chromaticity
            edge = np.zeros(height.shape, np.float32)
            for channel in (0, 1):
                chroma = f[:, :, channel] / total
                cx = cv2.Sobel(chroma, cv2.CV_32F, 1, 0, ksize=3)
                cy = cv2.Sobel(chroma, cv2.CV_32F, 0, 1, ksize=3)
                edge += cx * cx + cy * cy
            cut |= edge > (8.0 * self.chroma_edge) ** 2
        return cut

    def _measure_split(
        self,
        frame: RGBDFrame,
        plane: np.ndarray,
        depth: np.ndarray,
        pr: np.ndarray,
        pc: np.ndarray,
        smooth: np.ndarray,
        gain: np.ndarray,
        c0: float,
        depth_left: int = 2,
    ) -> list:
        """:meth:`_measure`, and a segment too long for one toy measured again as two halves.

        Touching toys of one colour and height leave no cut between them; their
        footprint is longer than any toy's (``max_toy_length_m``), so it is
        split across its major axis where two means of the points along that
        axis meet: two toys side by side put it near their common face.
        """
        measured = self._measure(frame, plane, depth, pr, pc, smooth, gain, c0)
        if measured is None or measured[0] != "object" or depth_left == 0 or measured[1].extent[0] <= self.max_toy_length_m:
            return [measured]
        seg = measured[1]
        u = _major_coordinate(seg, plane)
        pr, pc = seg.pixels[:, 0], seg.pixels[:, 1]  # the pixels its points came from (those with depth, raised)
        if len(u) != len(pr):
            return [measured]
        lo, hi = np.percentile(u, [25, 75])
        for _ in range(10):  # 1-D two-means
            cut = (lo + hi) / 2
            left, right = u < cut, u >= cut
            if not left.any() or not right.any():
                return [measured]
            lo, hi = float(u[left].mean()), float(u[right].mean())
        halves = []
        for side in (u < (lo + hi) / 2, u >= (lo + hi) / 2):
            halves += self._measure_split(frame, plane, depth, pr[side], pc[side], smooth, gain, c0, depth_left - 1)
        return halves if any(h is not None and h[0] == "object" for h in halves) else [measured]

    def _measure(self, frame: RGBDFrame, plane: np.ndarray, depth: np.ndarray, pr: np.ndarray, pc: np.ndarray, smooth: np.ndarray, gain: np.ndarray, c0: float):
        """One component's class and, for an object or the bin, its geometry.

        Points are placed on each pixel's ray at the median-filtered height
        (``z = (h - c0) / gain``): raw depth noise moves a point along its ray,
        which smears a side face's footprint towards the camera by millimetres.
        """
        zz = depth[pr, pc].astype(np.float64)
        good = np.isfinite(zz) & (zz > 0)
        pr, pc, zz = pr[good], pc[good], zz[good]
        if len(zz) < 10:
            return None
        optical = np.stack([(pc - frame.cx) / frame.fx * zz, (pr - frame.cy) / frame.fy * zz, zz], axis=1)
        T = frame.T_base_camera
        points = optical @ T[:3, :3].T + T[:3, 3]
        n, d = plane[:3], plane[3]
        h = points @ n + d
        # the median filter lets a few table pixels next to an object into the mask; their raw height gives them away
        sigma = _K_AXIAL_PER_M * zz * zz
        raised = h > np.maximum(self.min_height_m, 2.0 * sigma)
        if raised.sum() < 10:
            return None
        pr, pc, zz = pr[raised], pc[raised], zz[raised]
        h = smooth[pr, pc].astype(np.float64)
        g = gain[pr, pc].astype(np.float64)
        steep = np.abs(g) > 0.05
        zz = np.where(steep, (h - c0) / np.where(steep, g, 1.0), zz)
        optical = np.stack([(pc - frame.cx) / frame.fx * zz, (pr - frame.cy) / frame.fy * zz, zz], axis=1)
        points = optical @ T[:3, :3].T + T[:3, 3]
        flat = points - h[:, None] * n  # dropped onto the table
        xy = flat[:, :2]
        top_h = float(np.percentile(h, 98))  # median-filtered heights: raw maxima are lifted by the noise
        if top_h > self.max_object_height_m:
            return ("arm or hand (too tall)", len(pr))
        yaw = footprint_axes(xy)
        mid = np.median(xy, axis=0)
        local = _to_local(xy, mid, yaw)
        pixel_m = float(np.median(zz)) / frame.fx
        (a0, a1), (b0, b1) = _robust_range(local[:, 0]), _robust_range(local[:, 1])
        length, width = a1 - a0, b1 - b0
        centre_local = np.array([[(a0 + a1) / 2, (b0 + b1) / 2]])
        c, s = math.cos(yaw), math.sin(yaw)
        centre_xy = mid + np.array([centre_local[0, 0] * c - centre_local[0, 1] * s, centre_local[0, 0] * s + centre_local[0, 1] * c])
        if max(length, width) > self.max_object_extent_m:
            bin_ = self._as_bin(frame, plane, pr, pc, xy, h, top_h, pixel_m)
            if bin_ is not None:
                return ("bin", bin_)
            return ("too large for a toy", len(pr))
        if width < self.min_object_width_m:  # a sliver: a bin wall's face or an arm link's edge cut off by a height jump
            return ("too thin for a toy", len(pr))
        # the table height under the centre, for the mid-height centroid (the plane need not be z = 0)
        table_z = float(-(n[0] * centre_xy[0] + n[1] * centre_xy[1] + d) / n[2])
        top_z = table_z + top_h
        centroid = np.array([centre_xy[0], centre_xy[1], (table_z + top_z) / 2])
        row0, col0, row1, col1 = int(pr.min()), int(pc.min()), int(pr.max()) + 1, int(pc.max()) + 1
        return (
            "object",
            Segment(
                index=0,
                points=points,
                centroid=centroid,
                top_z=top_z,
                yaw=yaw,
                extent=(float(length), float(width)),
                pixels=np.stack([pr, pc], axis=1),
                bbox=(row0, col0, row1, col1),
                crop=frame.rgb[row0:row1, col0:col1].copy(),
                height=top_h,
                heights=h,
            ),
        )

    def _as_bin(self, frame: RGBDFrame, plane: np.ndarray, pr, pc, xy: np.ndarray, h: np.ndarray, top_h: float, pixel_m: float) -> BinEstimate | None:
        """The bin when a large component is a low rectangle whose walls stand high and whose middle does not."""
        if not 0.02 <= top_h <= self.max_object_height_m:
            return None
        wall = h > 0.6 * top_h
        if wall.sum() < 20:
            return None
        (cx, cy), (w, breadth), angle = cv2.minAreaRect(xy[wall].astype(np.float32))
        yaw = math.radians(angle)
        if w < breadth:
            w, breadth, yaw = breadth, w, yaw + math.pi / 2
        if breadth < 0.06:
            return None
        local = _to_local(xy[wall], np.array([cx, cy]), yaw)
        inside = (np.abs(local[:, 0]) < w / 2 - 0.02) & (np.abs(local[:, 1]) < breadth / 2 - 0.02)
        if inside.mean() > 0.2:  # high points fill the rectangle: a solid block, not an open bin
            return None
        # wall thickness: the high points' distance in from the outer edge, robustly
        edge = np.minimum(w / 2 - np.abs(local[:, 0]), breadth / 2 - np.abs(local[:, 1]))
        wall_m = float(np.clip(np.percentile(edge, 90) + pixel_m / 2, 0.002, 0.03))
        n, d = plane[:3], plane[3]
        table_z = float(-(n[0] * cx + n[1] * cy + d) / n[2])
        return BinEstimate(
            centre=np.array([cx, cy, table_z]),
            yaw=_wrap_axis(yaw),
            outer=(float(w + pixel_m), float(breadth + pixel_m)),
            inner=(float(w - 2 * wall_m), float(breadth - 2 * wall_m)),
            rim_z=table_z + top_h,
            wall_m=wall_m,
            pixels=np.stack([pr, pc], axis=1),
        )


def _height_map(frame: RGBDFrame, plane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.float32, np.ndarray]:
    """Depth, its validity, depth with 0 where invalid, the per-pixel gain and offset of height in depth, the smoothed height map."""
    depth = np.asarray(frame.depth, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    z = np.where(valid, depth, 0.0).astype(np.float32)
    T = frame.T_base_camera
    normal_c = T[:3, :3].T @ plane[:3]  # the plane normal in the optical frame
    u = (np.arange(frame.width, dtype=np.float32) - frame.cx) / frame.fx
    v = (np.arange(frame.height, dtype=np.float32) - frame.cy) / frame.fy
    gain = (normal_c[0] * u[None, :] + normal_c[1] * v[:, None] + normal_c[2]).astype(np.float32)
    c0 = np.float32(plane[:3] @ T[:3, 3] + plane[3])
    height = np.where(valid, z * gain + c0, 0.0).astype(np.float32)
    return depth, valid, z, gain, c0, cv2.medianBlur(height, 5)


_DEFAULT = Segmenter()


def measure_pixels(
    frame: RGBDFrame, plane: typing.Sequence[float] | np.ndarray, pixels: typing.Sequence[np.ndarray], segmenter: Segmenter | None = None
) -> list[Segment | None]:
    """The :class:`Segment` standing at each array of ``pixels`` ``(row, col)`` of ``frame`` over the table ``plane``.

    What another segmenter found can be measured here as if this one had
    found it, so the colour and shape features (:mod:`.features`) work on
    any segmenter's objects; measuring a segment's own ``pixels`` again gives
    the same segment. None for pixels too few of which have depth above the
    table, or that are not an object (the arm, the bin, something too large).
    """
    if frame.depth is None:
        return [None for _ in pixels]
    p = np.asarray(plane, dtype=float)
    depth, _, _, gain, c0, smooth = _height_map(frame, p)
    out: list[Segment | None] = []
    for k, array in enumerate(pixels):
        px = np.asarray(array, dtype=np.int64).reshape(-1, 2)
        px = px[(px[:, 0] >= 0) & (px[:, 0] < frame.height) & (px[:, 1] >= 0) & (px[:, 1] < frame.width)]
        measured = (segmenter or _DEFAULT)._measure(frame, p, depth, px[:, 0], px[:, 1], smooth, gain, float(c0))
        if measured is None or measured[0] != "object":
            out.append(None)
            continue
        segment = typing.cast(Segment, measured[1])
        segment.index = k
        out.append(segment)
    return out


def segment_frame(frame: RGBDFrame, *, table_model=None, segmenter: Segmenter | None = None) -> SegmentationResult:
    """The objects on the table in one frame (see the module docstring); ``table_model`` is a previous result's plane."""
    return (segmenter or _DEFAULT).segment(frame, table_model)
