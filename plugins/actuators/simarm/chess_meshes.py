"""Chess-piece meshes for the simulator, generated in numpy and cached as Wavefront OBJ files.

The robot has to recognise pieces it was never tuned on, so the world side ships
three families with different silhouettes rather than one model set:

* ``staunton``: the classic tournament design in real proportions for a 50 mm
  square (king 95 mm tall with a 37.5 mm foot, pawn 48 mm with a 27.5 mm foot);
* ``lewis``: squat, blocky, carved figures after the Lewis chessmen (seated king,
  queen and bishop on thrones, a warder with a shield as rook, a rider as
  knight, an octagonal stele as pawn): shorter, wider and much alike in height;
* ``ball``: stylised turned pieces, cylinder or cone bodies topped with balls
  whose size and number tell the type.

A piece is built from closed shells — surfaces of revolution of a 2-D profile
(:func:`revolve`), straight extrusions of a 2-D outline (:func:`extrude`) and
boxes — merged into one mesh. Every shell is closed and oriented outwards, so
the merged mesh is closed too (every edge is shared by exactly two triangles
running opposite ways); shells may overlap, which rendering and a convex-hull
collision shape do not mind.

Conventions: metres at scale 1 for a 50 mm square; the origin is the centre of
the foot on the surface the piece stands on, z up, so a piece's position is the
point where it stands. The knight (and the ball knight's head, the Lewis shield
and crozier) faces +x.

Files: :func:`mesh_path` writes ``<cache>/groundling/chess_meshes/<digest>/<family>/<type>.obj``
(and a coarser ``<type>.collision.obj`` for the physics' convex hull) on first
use, where ``<cache>`` is ``$XDG_CACHE_HOME`` (default ``~/.cache``) and the
digest is a hash of this module's source: a changed generator writes new files
instead of reusing stale ones. Writes go through a temporary file and a rename,
so the driver and the renderer process may ask for the same file at once.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import math
import os
import tempfile
import typing
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from groundling import atomic

FAMILIES = ("staunton", "lewis", "ball")
PIECE_TYPES = ("king", "queen", "rook", "bishop", "knight", "pawn")
SQUARE_M = 0.05  # the square the meshes are drawn for at scale 1
COLLISION_SEGMENTS = 16  # the physics only needs a coarse hull
_MM = 0.001


@dataclasses.dataclass(frozen=True)
class Mesh:
    """A triangle mesh: vertices (n, 3) in metres, faces (m, 3) counter-clockwise seen from outside."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def height(self) -> float:
        return float(self.vertices[:, 2].max())

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def transformed(self, rotation: np.ndarray | None = None, offset: typing.Sequence[float] = (0, 0, 0), scale: float = 1.0) -> Mesh:
        """Rotated, then scaled, then moved (a proper rotation keeps the faces' orientation)."""
        v = self.vertices if rotation is None else self.vertices @ np.asarray(rotation, dtype=float).T
        return Mesh(v * scale + np.asarray(offset, dtype=float), self.faces)


def merge(parts: typing.Iterable[Mesh]) -> Mesh:
    """One mesh holding every part's shells (no boolean union: overlaps stay)."""
    parts = list(parts)
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    return Mesh(np.concatenate([p.vertices for p in parts]), np.concatenate([p.faces + o for p, o in zip(parts, offsets)]))


def signed_volume(mesh: Mesh) -> float:
    """Volume enclosed by a closed mesh; positive when its faces point outwards."""
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _outwards(mesh: Mesh) -> Mesh:
    """The same closed shell with its faces turned outwards (primitives build in one winding, whichever it is)."""
    return mesh if signed_volume(mesh) >= 0 else Mesh(mesh.vertices, mesh.faces[:, ::-1].copy())


def is_closed(mesh: Mesh) -> bool:
    """Every directed edge appears once and its reverse once: closed, consistently oriented, no dangling faces."""
    f = mesh.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).astype(np.int64)
    n = int(edges.max()) + 1
    forward = edges[:, 0] * n + edges[:, 1]
    backward = edges[:, 1] * n + edges[:, 0]
    unique, counts = np.unique(forward, return_counts=True)
    return bool(np.all(counts == 1) and np.all(np.isin(backward, unique)) and np.all(edges[:, 0] != edges[:, 1]))


# -- primitives (millimetres while building; pieces are scaled to metres at the end) --


def revolve(profile: typing.Sequence[typing.Sequence[float]], segments: int, *, centre: typing.Sequence[float] = (0.0, 0.0), phase: float = 0.0) -> Mesh:
    """The surface swept by a profile of (radius, z) points turned about a vertical axis.

    The profile runs from a point on the axis (radius 0) up to another point on
    the axis; points in between must be off it. The two axis points become
    poles with a triangle fan each, so the shell is closed. ``phase`` turns the
    first segment (so an octagon can show a flat face forwards).
    """
    p = np.asarray(profile, dtype=float)
    if len(p) < 3 or p[0, 0] != 0 or p[-1, 0] != 0 or np.any(p[1:-1, 0] <= 0):
        raise ValueError("a revolved profile starts and ends on the axis and stays off it in between")
    rings = p[1:-1]
    k = len(rings)
    theta = phase + 2 * np.pi * np.arange(segments) / segments
    ring_xyz = np.stack([rings[:, :1] * np.cos(theta), rings[:, :1] * np.sin(theta), np.broadcast_to(rings[:, 1:], (k, segments))], axis=-1).reshape(-1, 3)
    vertices = np.vstack([[0.0, 0.0, p[0, 1]], ring_xyz, [0.0, 0.0, p[-1, 1]]])
    vertices[:, :2] += np.asarray(centre, dtype=float)
    top = len(vertices) - 1
    j = np.arange(segments)
    jn = (j + 1) % segments

    def ring(i: typing.Any, col: typing.Any) -> typing.Any:  # the index of ring i, column col (ints or index arrays)
        return 1 + i * segments + col

    i = np.arange(k - 1)[:, None]
    a, b, c, d = ring(i, j), ring(i, jn), ring(i + 1, jn), ring(i + 1, j)
    quads = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    bottom = np.stack([np.zeros(segments, int), ring(0, jn), ring(0, j)], -1)
    cap = np.stack([np.full(segments, top), ring(k - 1, j), ring(k - 1, jn)], -1)
    return _outwards(Mesh(vertices, np.concatenate([bottom, quads, cap])))


def _polygon_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return float(0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def triangulate(polygon: np.ndarray) -> np.ndarray:
    """Triangles (indices into ``polygon``) covering a simple polygon, by ear clipping.

    Outlines here have a few dozen points, so the quadratic loop costs nothing;
    it handles the concave outlines a knight's head or a battlement needs.
    """
    pts = np.asarray(polygon, dtype=float)
    order = list(range(len(pts))) if _polygon_area(pts) > 0 else list(range(len(pts)))[::-1]
    triangles: list[tuple[int, ...]] = []
    while len(order) > 3:
        for n in range(len(order)):
            i, j, k = order[n - 1], order[n], order[(n + 1) % len(order)]
            a, b, c = pts[i], pts[j], pts[k]
            if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) <= 1e-12:
                continue  # reflex or flat corner: not an ear
            others = pts[[m for m in order if m not in (i, j, k)]]
            if len(others):
                d1 = (b[0] - a[0]) * (others[:, 1] - a[1]) - (b[1] - a[1]) * (others[:, 0] - a[0])
                d2 = (c[0] - b[0]) * (others[:, 1] - b[1]) - (c[1] - b[1]) * (others[:, 0] - b[0])
                d3 = (a[0] - c[0]) * (others[:, 1] - c[1]) - (a[1] - c[1]) * (others[:, 0] - c[0])
                if np.any((d1 >= 0) & (d2 >= 0) & (d3 >= 0)):
                    continue  # another corner lies inside
            triangles.append((i, j, k))
            order.pop(n)
            break
        else:
            raise ValueError("outline is not a simple polygon")
    triangles.append(tuple(order))
    return np.asarray(triangles, dtype=int)


_AXES = {"xy": (0, 1, 2), "xz": (0, 2, 1), "yz": (2, 0, 1)}  # (u, v, w) -> which column of x, y, z


def extrude(outline: ArrayLike, w0: float, w1: float, plane: str = "xz") -> Mesh:
    """A prism: a simple 2-D outline in ``plane`` (u, v) swept from ``w0`` to ``w1`` along the third axis.

    ``plane="xz"`` draws a side profile (u = x forward, v = z up) and gives it a
    thickness along y, which is how a knight's head is cut from a plank.
    """
    uv = np.asarray(outline, dtype=float)
    if _polygon_area(uv) < 0:
        uv = uv[::-1]
    n = len(uv)
    caps = triangulate(uv)
    uvw = np.vstack([np.column_stack([uv, np.full(n, w0)]), np.column_stack([uv, np.full(n, w1)])])
    columns = _AXES[plane]
    vertices = np.empty_like(uvw)
    for source, target in enumerate(columns):
        vertices[:, target] = uvw[:, source]
    j = np.arange(n)
    jn = (j + 1) % n
    sides = np.concatenate([np.stack([j, jn, jn + n], -1), np.stack([j, jn + n, j + n], -1)])
    faces = np.concatenate([caps[:, ::-1], caps + n, sides])
    return _outwards(Mesh(vertices, faces))


def box(lo: typing.Sequence[float], hi: typing.Sequence[float]) -> Mesh:
    """An axis-aligned box between two corners."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    return extrude([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z0, z1, plane="xy")


def arc(centre_r: float, centre_z: float, radius: float, start_deg: float, end_deg: float, count: int) -> list[tuple[float, float]]:
    """Points of a circular arc in the (radius, z) profile plane: balls, rolls and domes."""
    angles = np.radians(np.linspace(start_deg, end_deg, count))
    return [(float(centre_r + radius * math.cos(a)), float(centre_z + radius * math.sin(a))) for a in angles]


def sphere(centre: typing.Sequence[float], radius: float, segments: int) -> Mesh:
    """A ball (a revolved half circle), ``segments`` around and about half as many from pole to pole."""
    rows = max(4, segments // 2)
    profile = [(0.0, -radius)] + arc(0.0, 0.0, radius, -90, 90, rows + 1)[1:-1] + [(0.0, radius)]
    return revolve(profile, segments, centre=centre[:2]).transformed(offset=(0, 0, centre[2]))


def annular_sector(r0: float, r1: float, start_deg: float, end_deg: float, z0: float, z1: float, count: int = 5) -> Mesh:
    """A block of a ring between two angles: one merlon of a battlement."""
    a = np.radians(np.linspace(start_deg, end_deg, count))
    outline = np.vstack([np.column_stack([r1 * np.cos(a), r1 * np.sin(a)]), np.column_stack([r0 * np.cos(a[::-1]), r0 * np.sin(a[::-1])])])
    return extrude(outline, z0, z1, plane="xy")


def rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def densify(points: typing.Sequence[typing.Sequence[float]], step: float) -> list[tuple[float, float]]:
    """The same polyline with extra points so no segment is longer than ``step`` (for carving detail into it)."""
    p = np.asarray(points, dtype=float)
    out = [tuple(p[0])]
    for a, b in itertools.pairwise(p):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        out += [tuple(a + (b - a) * t) for t in np.arange(1, n + 1) / n]
    return [(float(r), float(z)) for r, z in out]


# -- Staunton ---------------------------------------------------------------------


def _staunton_foot(radius: float) -> list[tuple[float, float]]:
    """The turned foot every Staunton piece stands on: a plinth, a bead and a cove, scaled to the foot's radius."""
    shape = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.16), (0.94, 0.26), (0.84, 0.32), (0.84, 0.40), (0.87, 0.48), (0.78, 0.58), (0.66, 0.66)]
    return [(r * radius, z * radius) for r, z in shape]


def _collar(r: float, z: float) -> list[tuple[float, float]]:
    """The double collar under a Staunton head: a wide disc and a narrower bead."""
    return [
        (r * 0.64, z),
        (r, z + 1.5),
        (r * 1.09, z + 3.5),
        (r * 1.02, z + 5.5),
        (r * 0.73, z + 6.5),
        (r * 0.91, z + 8.0),
        (r * 0.91, z + 9.5),
        (r * 0.64, z + 10.5),
    ]


def _staunton_king(segments: int) -> Mesh:
    profile = (
        _staunton_foot(18.75)
        + [(10.0, 18.0), (8.6, 28.0), (7.6, 38.0), (7.1, 47.0), (7.0, 51.0)]
        + _collar(11.0, 51.5)
        + [(6.5, 64.0), (8.5, 68.0), (11.0, 73.0), (12.5, 76.5), (12.5, 78.0), (11.0, 79.0), (8.0, 79.8), (5.0, 81.0), (3.0, 82.0), (0.0, 82.3)]
    )
    cross = [box((-2.0, -2.0, 81.5), (2.0, 2.0, 95.0)), box((-2.0, -5.5, 87.0), (2.0, 5.5, 91.0))]  # faces the players
    return merge([revolve(profile, segments), *cross])


def _staunton_queen(segments: int) -> Mesh:
    profile = (
        _staunton_foot(17.5)
        + [(9.5, 17.0), (8.0, 27.0), (7.0, 37.0), (6.5, 45.0), (6.4, 48.0)]
        + _collar(10.5, 48.5)
        + [(6.0, 60.5), (8.0, 65.0), (10.5, 70.0), (12.0, 73.5), (12.0, 75.0), (10.5, 74.6), (8.5, 74.2), (6.5, 75.5), (4.5, 77.0), (2.5, 77.8), (0.0, 78.0)]
    )
    body = revolve(profile, segments)
    # the coronet: the crown's rim rises into eight points
    v = body.vertices.copy()
    theta = np.arctan2(v[:, 1], v[:, 0])
    rim = np.clip((v[:, 2] - 71.0) / 4.0, 0.0, 1.0) * (np.hypot(v[:, 0], v[:, 1]) > 10.0)
    v[:, 2] += 3.0 * rim * (0.5 + 0.5 * np.cos(8 * theta)) ** 3
    return merge([Mesh(v, body.faces), sphere((0.0, 0.0, 81.0), 4.0, max(12, segments // 2))])


def _staunton_bishop(segments: int) -> Mesh:
    mitre = densify([(4.5, 48.0), (6.5, 49.5), (8.2, 52.0), (8.8, 55.0), (8.5, 58.0), (7.4, 61.0), (5.5, 63.5), (3.2, 65.2), (1.8, 65.8)], 0.8)
    profile = _staunton_foot(15.5) + [(8.5, 15.0), (7.0, 24.0), (6.0, 33.0), (5.5, 38.0)] + _collar(9.0, 38.5) + mitre + [(0.0, 66.0)]
    body = revolve(profile, segments)
    # the mitre's slit: a groove where a plane tilted 45 degrees down to the front cuts the head
    v = body.vertices.copy()
    d = (v[:, 0] + (v[:, 2] - 57.0)) / math.sqrt(2.0)
    groove = np.clip(1.0 - (d / 1.3) ** 2, 0.0, 1.0) * (v[:, 0] > 0) * (v[:, 2] > 49.0) * (v[:, 2] < 65.0)
    radial = np.hypot(v[:, 0], v[:, 1])
    shrink = np.where(radial > 0, np.maximum(radial - 4.0 * groove, 0.5 * radial) / np.maximum(radial, 1e-9), 1.0)
    v[:, :2] *= shrink[:, None]
    return merge([Mesh(v, body.faces), sphere((0.0, 0.0, 67.4), 2.6, max(12, segments // 2))])


_STAUNTON_KNIGHT_HEAD = [
    (-12.0, 14.0),
    (11.0, 14.0),
    (12.0, 20.0),
    (9.5, 27.0),
    (9.0, 31.0),
    (13.0, 35.0),
    (19.0, 38.5),
    (22.5, 42.0),
    (22.0, 46.5),
    (18.0, 49.0),
    (11.0, 52.0),
    (6.0, 56.0),
    (2.5, 60.0),
    (0.0, 56.0),
    (-4.0, 55.0),
    (-9.0, 50.0),
    (-12.0, 43.0),
    (-14.0, 34.0),
    (-14.5, 24.0),
    (-13.0, 18.0),
]
_STAUNTON_KNIGHT_MANE = [
    (-14.5, 24.0),
    (-12.0, 23.0),
    (-9.5, 34.0),
    (-7.0, 43.0),
    (-3.0, 49.0),
    (0.0, 53.0),
    (-4.0, 55.0),
    (-9.0, 50.0),
    (-12.0, 43.0),
    (-14.0, 34.0),
]


def _staunton_knight(segments: int) -> Mesh:
    profile = _staunton_foot(16.0) + [(9.5, 13.0), (10.5, 14.0), (10.5, 15.5), (0.0, 15.5)]
    head = extrude(_STAUNTON_KNIGHT_HEAD, -6.5, 6.5)
    mane = extrude(_STAUNTON_KNIGHT_MANE, -8.0, 8.0)  # the mane is broader than the muzzle, as on a carved head
    return merge([revolve(profile, segments), head, mane])


def _staunton_rook(segments: int) -> Mesh:
    profile = _staunton_foot(16.0) + [
        (11.5, 13.0),
        (10.8, 20.0),
        (10.5, 30.0),
        (10.5, 38.0),
        (11.0, 40.5),
        (13.0, 41.5),
        (13.2, 43.5),
        (12.3, 44.5),
        (12.3, 51.5),
        (12.8, 52.0),
        (9.0, 52.0),
        (9.0, 49.5),
        (0.0, 49.5),
    ]
    merlons = [annular_sector(9.0, 12.8, 60 * k - 19, 60 * k + 19, 51.8, 55.0) for k in range(6)]
    return merge([revolve(profile, segments), *merlons])


def _staunton_pawn(segments: int) -> Mesh:
    profile = (
        _staunton_foot(13.75)
        + [(7.5, 12.0), (6.0, 18.0), (5.0, 24.0), (4.6, 27.0), (8.0, 28.0), (8.8, 29.2), (8.0, 30.4), (4.5, 31.0)]
        + arc(0.0, 39.5, 8.5, -62, 90, 14)[:-1]
        + [(0.0, 48.0)]
    )
    return revolve(profile, segments)


# -- Lewis ------------------------------------------------------------------------

_OCT = 8  # Lewis figures are cut, not turned: octagons instead of circles
_OCT_PHASE = math.pi / 8


def _octagon(profile: list[tuple[float, float]], centre: tuple[float, float] = (0.0, 0.0)) -> Mesh:
    return revolve(profile, _OCT, centre=centre, phase=_OCT_PHASE)


def _lewis_head(z: float, r: float = 6.5, centre: tuple[float, float] = (0.0, 0.0)) -> Mesh:
    """A faceted head: an octagonal ball."""
    return _octagon([(0.0, z - r)] + arc(0.0, z, r, -90, 90, 6)[1:-1] + [(0.0, z + r)], centre)


def _throne(back_height: float) -> list[Mesh]:
    """The seat and back every seated Lewis figure has, with the sitter's body."""
    return [
        box((-13.0, -14.0, 0.0), (13.0, 14.0, 24.0)),
        box((-16.5, -15.0, 0.0), (-10.0, 15.0, back_height)),
        _octagon([(0.0, 22.0), (10.5, 22.0), (10.0, 30.0), (8.5, 37.0), (6.0, 40.0), (0.0, 40.5)], (1.0, 0.0)),
    ]


def _lewis_king(segments: int) -> Mesh:
    crown = _octagon([(0.0, 49.0), (6.8, 49.0), (7.6, 57.0), (7.6, 58.5), (5.5, 57.5), (0.0, 57.0)], (1.0, 0.0))
    sword = box((12.5, -12.5, 19.0), (15.0, 12.5, 23.0))  # held across the knees
    blade = box((12.5, 9.0, 8.0), (15.0, 12.0, 24.0))
    return merge([*_throne(44.0), _lewis_head(46.0, centre=(1.0, 0.0)), crown, sword, blade])


def _lewis_queen(segments: int) -> Mesh:
    veil = _octagon([(0.0, 38.0), (10.0, 38.0), (7.5, 48.0), (6.0, 52.0), (3.0, 54.5), (0.0, 55.0)], (1.0, 0.0))
    hand = box((5.0, 5.5, 34.0), (10.0, 10.5, 47.0))  # the hand raised to the cheek
    return merge([*_throne(40.0), _lewis_head(45.5, 6.2, centre=(1.0, 0.0)), veil, hand])


def _lewis_bishop(segments: int) -> Mesh:
    mitre = extrude([(-6.5, 47.0), (6.5, 47.0), (7.0, 54.0), (5.0, 59.5), (0.0, 54.5), (-5.0, 59.5), (-7.0, 54.0)], -5.0, 5.0)
    crozier = _octagon([(0.0, 6.0), (1.8, 6.0), (1.8, 51.0), (0.0, 51.0)], (9.0, 11.0))
    crook = _lewis_head(53.0, 3.2, centre=(9.0, 11.0))
    return merge([*_throne(42.0), _lewis_head(44.0, 6.2, centre=(1.0, 0.0)), mitre, crozier, crook])


def _lewis_rook(segments: int) -> Mesh:
    body = _octagon([(0.0, 0.0), (16.0, 0.0), (16.0, 3.0), (14.5, 4.0), (13.0, 28.0), (10.5, 35.0), (0.0, 35.5)])
    helmet = _octagon([(0.0, 42.0), (7.8, 42.0), (0.0, 50.0)])
    shield = box((12.0, -10.5, 7.0), (16.5, 10.5, 33.0))  # the warder holds his shield before him
    return merge([body, _lewis_head(39.0, 6.2), helmet, shield])


def _lewis_knight(segments: int) -> Mesh:
    plinth = box((-17.0, -10.5, 0.0), (17.0, 10.5, 4.0))
    horse = box((-15.0, -6.5, 3.5), (12.0, 6.5, 24.0))
    neck = extrude([(6.0, 18.0), (14.0, 20.0), (21.0, 32.0), (24.0, 39.0), (20.5, 43.0), (12.0, 38.0), (6.0, 27.0)], -5.0, 5.0)
    rider = _octagon([(0.0, 22.0), (8.0, 22.0), (7.0, 34.0), (5.0, 37.0), (0.0, 37.5)], (-3.0, 0.0))
    helmet = _octagon([(0.0, 45.0), (6.5, 45.0), (0.0, 52.0)], (-3.0, 0.0))
    shield = box((-11.0, 7.0, 20.0), (4.0, 9.5, 37.0))
    return merge([plinth, horse, neck, rider, _lewis_head(41.5, 5.5, centre=(-3.0, 0.0)), helmet, shield])


def _lewis_pawn(segments: int) -> Mesh:
    return _octagon([(0.0, 0.0), (14.0, 0.0), (14.0, 2.0), (12.5, 3.5), (12.0, 26.0), (11.0, 31.0), (8.0, 34.5), (4.0, 36.0), (0.0, 36.3)])


# -- ball ---------------------------------------------------------------------------


def _ball_body(foot: float, top_r: float, top_z: float) -> list[tuple[float, float]]:
    """A plain turned body: a foot ring, then a straight cone (or cylinder) up to a flat top."""
    return [(0.0, 0.0), (foot, 0.0), (foot, 3.5), (foot - 3.0, 5.0), (top_r, top_z), (0.0, top_z)]


def _ball_king(segments: int) -> Mesh:
    s = max(12, segments // 2)
    balls = [
        sphere((0, 0, 68.0), 10.0, segments),
        sphere((0, 0, 82.0), 4.0, s),
        sphere((0, 11.5, 72.0), 4.0, s),
        sphere((0, -11.5, 72.0), 4.0, s),
    ]  # a cross of balls, facing the players
    return merge([revolve(_ball_body(16.0, 5.5, 60.0), segments), *balls])


def _ball_queen(segments: int) -> Mesh:
    s = max(12, segments // 2)
    ring = [sphere((8.5 * math.cos(a), 8.5 * math.sin(a), 55.0), 3.5, s) for a in 2 * np.pi * np.arange(6) / 6]
    return merge([revolve(_ball_body(15.0, 6.0, 53.0), segments), sphere((0, 0, 64.0), 10.0, segments), *ring])


def _ball_rook(segments: int) -> Mesh:
    s = max(12, segments // 2)
    body = revolve([(0.0, 0.0), (14.0, 0.0), (14.0, 4.0), (11.0, 5.5), (11.0, 40.0), (13.0, 41.0), (13.0, 43.5), (0.0, 43.5)], segments)
    ring = [sphere((8.5 * math.cos(a), 8.5 * math.sin(a), 46.0), 4.0, s) for a in np.pi / 4 + np.pi / 2 * np.arange(4)]
    return merge([body, *ring])


def _ball_bishop(segments: int) -> Mesh:
    return merge([revolve(_ball_body(13.0, 4.5, 45.0), segments), sphere((0, 0, 51.0), 8.0, segments), sphere((0, 0, 61.0), 3.0, max(12, segments // 2))])


def _ball_knight(segments: int) -> Mesh:
    tilt = math.atan2(9.0, 14.0)  # the neck leans forwards (+x)
    length = math.hypot(9.0, 14.0)
    neck = revolve([(0.0, 0.0), (4.0, 0.0), (4.0, length), (0.0, length)], segments).transformed(rotation_y(tilt), (0.0, 0.0, 26.0))
    return merge([revolve(_ball_body(13.0, 6.0, 29.0), segments), neck, sphere((11.0, 0.0, 44.0), 8.0, segments)])


def _ball_pawn(segments: int) -> Mesh:
    return merge([revolve(_ball_body(12.0, 5.5, 27.0), segments), sphere((0, 0, 33.0), 7.0, segments)])


_BUILDERS: dict[str, dict[str, typing.Callable[[int], Mesh]]] = {
    "staunton": {
        "king": _staunton_king,
        "queen": _staunton_queen,
        "rook": _staunton_rook,
        "bishop": _staunton_bishop,
        "knight": _staunton_knight,
        "pawn": _staunton_pawn,
    },
    "lewis": {"king": _lewis_king, "queen": _lewis_queen, "rook": _lewis_rook, "bishop": _lewis_bishop, "knight": _lewis_knight, "pawn": _lewis_pawn},
    "ball": {"king": _ball_king, "queen": _ball_queen, "rook": _ball_rook, "bishop": _ball_bishop, "knight": _ball_knight, "pawn": _ball_pawn},
}
_SEGMENTS = {"staunton": 48, "lewis": _OCT, "ball": 40}


def parse_name(name: str) -> tuple[str, str]:
    """``"<family>/<type>"`` -> (family, type); a one-line ValueError for anything else."""
    family, _, piece = str(name).partition("/")
    if family not in FAMILIES or piece not in PIECE_TYPES:
        raise ValueError(f"mesh must be '<family>/<type>' with family one of {', '.join(FAMILIES)} and type one of {', '.join(PIECE_TYPES)}, not {name!r}")
    return family, piece


@functools.cache
def piece_mesh(family: str, piece: str, collision: bool = False) -> Mesh:
    """The piece at scale 1 in metres (``collision``: the coarse version for the physics' convex hull)."""
    parse_name(f"{family}/{piece}")
    segments = _SEGMENTS[family]
    if collision:
        segments = min(segments, COLLISION_SEGMENTS)
    mesh = _BUILDERS[family][piece](segments)
    return Mesh(mesh.vertices * _MM, mesh.faces)


def piece_height(family: str, piece: str) -> float:
    """Height of the piece in metres at scale 1."""
    return piece_mesh(family, piece).height


def footprint_radius(family: str, piece: str) -> float:
    """How far the piece's foot (its lowest 5 mm) reaches from its centre, in metres at scale 1: what must fit in a square."""
    v = piece_mesh(family, piece).vertices
    foot = v[v[:, 2] < 0.005]
    return float(np.hypot(foot[:, 0], foot[:, 1]).max())


# -- files --------------------------------------------------------------------------


def to_obj(mesh: Mesh, name: str) -> str:
    """Wavefront OBJ text, one object, six decimals (micrometres): the same mesh always gives the same bytes."""
    lines = [f"# groundling chess piece {name}; metres, z up, standing on z = 0", f"o {name.replace('/', '_')}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"f {a} {b} {c}" for a, b, c in mesh.faces + 1]
    return "\n".join(lines) + "\n"


def read_obj(path: str | os.PathLike[str]) -> Mesh:
    """Vertices and triangles of an OBJ file (only ``v`` and triangular ``f`` lines; enough for our own files)."""
    vertices, faces = [], []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if line.startswith("v "):
            vertices.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            faces.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return Mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=int))


@functools.lru_cache(maxsize=1)
def _digest() -> str:
    """What the cached files were generated by: this module's source, so an edit never reuses stale meshes."""
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:12]


def cache_dir() -> Path:
    """Where the OBJ files go: ``$XDG_CACHE_HOME/groundling/chess_meshes/<digest>`` (``~/.cache`` by default)."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "groundling" / "chess_meshes" / _digest()


def _write_atomically(path: Path, text: str) -> None:
    atomic.write_text(path, text)


def mesh_path(name: str, *, collision: bool = False) -> Path:
    """The OBJ file of ``"<family>/<type>"``, written on first use; falls back to the temp folder if the cache is read-only."""
    family, piece = parse_name(name)
    filename = f"{piece}.collision.obj" if collision else f"{piece}.obj"
    for root in (cache_dir(), Path(tempfile.gettempdir()) / "groundling-chess-meshes" / _digest()):
        path = root / family / filename
        if path.is_file():
            return path
        try:
            _write_atomically(path, to_obj(piece_mesh(family, piece, collision), name))
            return path
        except OSError:
            continue
    raise OSError(f"cannot write the mesh {name} under {cache_dir()} or the temp folder")


def radius_profile(mesh: Mesh, edges: np.ndarray) -> np.ndarray:
    """The widest distance from the vertical axis in each height band (0 where the band is empty): a silhouette."""
    radial = np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1])
    band = np.digitize(mesh.vertices[:, 2], edges) - 1
    out = np.zeros(len(edges) - 1)
    inside = (band >= 0) & (band < len(out))
    np.maximum.at(out, band[inside], radial[inside])
    return out
