"""What stands on the board and beside it, from the shoulder camera's depth: one :class:`Obstacle` per piece.

The grasp search needs the neighbours' shapes, not only where they stand: a
pawn beside the grasp passes under the palm, a king does not. Each blob of
depth points becomes the convex hull of a body of revolution fitted to what
the camera sees of it (the hidden far side taken to mirror the near side), so
the model is conservative: 2-4 mm wider than the real feet.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import cv2
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.board import BoardEstimate

__all__ = ["Obstacle", "ObstacleMap"]


@dataclasses.dataclass
class Obstacle:
    """Something standing near the hand, as the convex hull of a body of revolution (board frame, metres).

    ``xy`` is its axis, ``base_z`` / ``top_z`` the heights of its foot and
    top; ``radii[k]`` is its hull's radius at height ``levels[k]`` (ascending).
    """

    xy: np.ndarray
    base_z: float
    top_z: float
    levels: np.ndarray
    radii: np.ndarray
    elongation: float = 1.0  # how much longer than wide it looks from above
    minor_angle: float = 0.0  # the direction (board frame) it is narrowest in
    points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))  # some of its points: x, y, z

    def reach_along(self, origin: np.ndarray, angle: float, above: float) -> float:
        """How far its points higher than ``above`` reach from ``origin`` along the line at ``angle`` (either way)."""
        if len(self.points) == 0:
            return 0.0
        p = self.points[self.points[:, 2] >= above]
        if len(p) == 0:
            return 0.0
        along = (p[:, :2] - origin[:2]) @ np.array([math.cos(angle), math.sin(angle)])
        return float(np.percentile(np.abs(along), 99.5)) + 0.001  # the far edge, less the sensor's noise

    def radius_above(self, z: float) -> float:
        """The widest the obstacle is at height ``z`` or above (what a box reaching down to ``z`` meets)."""
        if z >= self.top_z:
            return 0.0
        above = self.radii[self.levels >= z]
        return float(above.max()) if len(above) else float(self.radii[-1])

    def radii_above(self, z: np.ndarray) -> np.ndarray:
        """:meth:`radius_above` for several heights at once (each below the top)."""
        widest = np.maximum.accumulate(self.radii[::-1])[::-1]  # the widest at or above each level
        k = np.searchsorted(self.levels, np.asarray(z, dtype=float), side="left")
        return np.where(k < len(self.levels), widest[np.minimum(k, len(self.levels) - 1)], self.radii[-1])

    def moved(self, xy: np.ndarray, base_z: float) -> Obstacle:
        """The same body standing at ``xy`` on a surface at ``base_z``."""
        lift = base_z - self.base_z
        shift = np.concatenate([np.asarray(xy, dtype=float)[:2] - self.xy, [lift]])
        return Obstacle(
            np.asarray(xy, dtype=float)[:2].copy(),
            base_z,
            self.top_z + lift,
            self.levels + lift,
            self.radii.copy(),
            self.elongation,
            self.minor_angle,
            self.points + shift if len(self.points) else self.points,
        )


def _axis_of(xy: np.ndarray, height: np.ndarray, top: float, max_radius: float) -> np.ndarray:
    """The axis of a body of revolution seen from one side: the centre its horizontal slices are circles about.

    The camera sees the near side only, so a centroid leans towards it.
    Points of one slice lie on an arc about the axis: the axis is the point
    from which the distances within every slice vary least (Gauss-Newton on
    the within-slice variance), started from the centroid of the top.
    """
    upper = xy[height > 0.7 * top]
    centre = upper.mean(axis=0) if len(upper) >= 3 else xy.mean(axis=0)
    bands = np.floor(height / 0.004).astype(int)
    use = height > 0.1 * top
    pts, lab = xy[use], bands[use]
    if len(pts) < 20:
        return centre
    _, lab = np.unique(lab, return_inverse=True)
    counts = np.bincount(lab).astype(float)
    start = centre.copy()
    for _ in range(8):
        diff = pts - centre
        d = np.maximum(np.linalg.norm(diff, axis=1), 1e-6)
        r = d - (np.bincount(lab, d) / counts)[lab]
        J = -diff / d[:, None]
        J = J - (np.stack([np.bincount(lab, J[:, 0]), np.bincount(lab, J[:, 1])], axis=1) / counts[:, None])[lab]
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        centre = centre + np.clip(step, -0.005, 0.005)
        if np.linalg.norm(step) < 1e-5:
            break
    return centre if np.linalg.norm(centre - start) < max_radius else start


def _upper_concave(z: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The least concave function of z above the points (z, r), evaluated at ``z`` (sorted ascending)."""
    hull: list[int] = []
    for i in range(len(z)):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (r[b] - r[a]) * (z[i] - z[a]) <= (r[i] - r[a]) * (z[b] - z[a]):
                hull.pop()
            else:
                break
        hull.append(i)
    return np.interp(z, z[hull], r[hull])


class ObstacleMap:
    """The pieces (and anything else) standing on the board and beside it, from one depth frame.

    Points above the surface (``min_height_m`` over the board, the same over
    the table beside it, whose height ``table_z`` is measured) are grouped
    into connected blobs on a ``cell_m`` grid in the board frame; each blob
    is one :class:`Obstacle`: its axis is the centre of its top, its height
    the top of its points, and its radius profile the upper concave envelope
    of its points' distances from the axis, which is the convex hull of the
    body of revolution through what was seen (the far side, hidden from the
    camera, is taken to mirror the near side). Below the lowest points seen,
    the profile keeps the widest radius of its lower third, widened by
    ``foot_widening`` (a piece's foot, hidden in the sensor noise near the
    surface, is its widest part). Points more than ``max_height_m`` above the
    board are dropped (take the frame with the arm parked). :meth:`clear`
    and :meth:`add` keep the map right as the robot moves pieces itself.
    """

    def __init__(
        self,
        estimate: BoardEstimate,
        *,
        cell_m: float = 0.0025,
        margin_squares: float = 4.6,
        max_height_m: float = 0.2,
        min_height_m: float = 0.007,
        body_m: float = 0.012,
        foot_widening: float = 1.06,
        min_cells: int = 12,
    ) -> None:
        self.estimate = estimate
        self.cell_m = float(cell_m)
        self.half = (4.0 + margin_squares) * estimate.square_m
        self.n = math.ceil(2 * self.half / self.cell_m)
        self.max_height_m = max_height_m
        self.min_height_m = min_height_m
        self.body_m = body_m
        self.foot_widening = foot_widening
        self.min_cells = min_cells
        self.table_z = -0.014
        self.obstacles: list[Obstacle] = []
        self.stamp = -math.inf

    def update(self, frame: RGBDFrame) -> ObstacleMap:
        """Rebuild from one depth frame."""
        s = self.estimate.square_m
        local = self.estimate.to_board(frame.point_cloud())
        inside = (np.abs(local[:, 0]) < self.half) & (np.abs(local[:, 1]) < self.half) & (local[:, 2] < self.max_height_m)
        local = local[inside]
        off = (np.abs(local[:, 0]) > 4.7 * s) | (np.abs(local[:, 1]) > 4.7 * s)
        table = off & (local[:, 2] < 0.02) & (local[:, 2] > -0.05)  # mostly bare table: its median is the table
        if table.sum() > 500:
            self.table_z = float(np.median(local[table, 2]))
        floor = np.where(off, self.table_z, 0.0)
        points = local[local[:, 2] > floor + self.min_height_m]
        bases = np.where((np.abs(points[:, 0]) > 4.7 * s) | (np.abs(points[:, 1]) > 4.7 * s), self.table_z, 0.0)
        # Blobs are found on the pieces' bodies (``body_m`` up): neighbours' feet may nearly touch, their bodies do
        # not. The low points then join the body they stand under.
        height_all = points[:, 2] - bases
        high = height_all > self.body_m
        ix = np.clip(((points[:, 0] + self.half) / self.cell_m).astype(int), 0, self.n - 1)
        iy = np.clip(((points[:, 1] + self.half) / self.cell_m).astype(int), 0, self.n - 1)
        grid = np.zeros((self.n, self.n), np.uint8)
        grid[ix[high], iy[high]] = 1
        grid = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(grid, connectivity=8)
        point_label = np.where(high, labels[ix, iy], 0)
        keep = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= self.min_cells]
        if keep:
            # a foot is at most about a third wider than the body just above it
            centres = np.array([points[point_label == k, :2].mean(axis=0) for k in keep])
            reach = np.array([np.percentile(np.linalg.norm(points[point_label == k, :2] - c, axis=1), 98) for k, c in zip(keep, centres)]) * 1.35 + 0.002
            low = np.flatnonzero(~high)
            if len(low):
                d = np.linalg.norm(points[low, None, :2] - centres[None], axis=-1) / reach[None]
                nearest = np.argmin(d, axis=1)
                close = d[np.arange(len(low)), nearest] <= 1.0
                point_label[low[close]] = np.asarray(keep)[nearest[close]]
        self.obstacles = []
        for label in keep:
            mine = point_label == label
            if mine.sum() < 10:
                continue
            p, base = points[mine], float(np.median(bases[mine]))
            height = p[:, 2] - base
            top = float(np.percentile(height, 98.0))
            axis = _axis_of(p[:, :2], height, top, 0.5 * s)
            obstacle = self._profile(axis, base, top, height, np.linalg.norm(p[:, :2] - axis, axis=1))
            body = p[height > 0.3 * top, :2]
            if len(body) >= 10:  # the shape from above: a knight's head is longer than wide
                values, vectors = np.linalg.eigh(np.cov((body - body.mean(axis=0)).T))
                obstacle.elongation = float(math.sqrt(max(values[1], 1e-12) / max(values[0], 1e-12)))
                obstacle.minor_angle = float(math.atan2(vectors[1, 0], vectors[0, 0]))
            pick = np.linspace(0, len(p) - 1, min(len(p), 400)).astype(int)
            obstacle.points = np.column_stack([p[pick, :2], height[pick] + base])
            self.obstacles.append(obstacle)
        self.stamp = frame.stamp
        return self

    def _profile(self, axis: np.ndarray, base: float, top: float, height: np.ndarray, radius: np.ndarray) -> Obstacle:
        step = 0.003
        bins = np.clip((height / step).astype(int), 0, int(top / step) + 1)
        levels, radii = [], []
        for b in np.unique(bins):
            r = radius[bins == b]
            levels.append((b + 0.5) * step)
            radii.append(float(np.percentile(r, 90)) if len(r) >= 4 else float(r.max()))
        levels_a, radii_a = np.array(levels), np.array(radii)
        low = levels_a <= max(levels_a[0], top / 3)
        foot = float(radii_a[low].max()) * self.foot_widening
        levels_a = np.concatenate([[0.0], levels_a])
        envelope = _upper_concave(levels_a, np.concatenate([[foot], radii_a]))
        return Obstacle(axis, base, base + top, base + levels_a, envelope)

    def tallest(self) -> float:
        """The highest top in the map, board frame (0 when empty)."""
        return max((o.top_z for o in self.obstacles), default=0.0)

    def take(self, xy_board: typing.Sequence[float], radius: float) -> Obstacle | None:
        """Remove and return the obstacle whose axis is nearest a board-frame point, if within ``radius``."""
        xy = np.asarray(xy_board, dtype=float)[:2]
        if not self.obstacles:
            return None
        d = [float(np.linalg.norm(o.xy - xy)) for o in self.obstacles]
        k = int(np.argmin(d))
        return self.obstacles.pop(k) if d[k] <= radius else None

    def add(self, obstacle: Obstacle) -> None:
        self.obstacles.append(obstacle)

    def near(self, xy_board: np.ndarray, radius: float, exclude_radius: float = 0.0) -> list[Obstacle]:
        """The obstacles whose axes lie within ``radius`` of a board-frame point (and not within ``exclude_radius``)."""
        out = []
        for o in self.obstacles:
            d = float(np.linalg.norm(o.xy - np.asarray(xy_board, dtype=float)[:2]))
            if exclude_radius < d <= radius:
                out.append(o)
        return out
