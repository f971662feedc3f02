"""The simulated depth camera: pybullet renders the pinhole model exactly, and the PrimeSense model is a PrimeSense.

The render tests build a small scene (a ground slab, two boxes, a sphere) at
known poses, render it through ``opengl_view`` / ``opengl_projection`` with the
CPU renderer, and check the geometry both ways: known points land where
``project`` says, and every back-projected pixel lies on the surface it shows.
The sensor tests feed the PrimeSense model synthetic depth images whose truth
is known exactly.
"""

from __future__ import annotations

import math
import typing

import numpy as np
import pybullet
import pytest

from groundling.plugins.actuators.simarm.camera_model import (
    Intrinsics,
    PrimeSenseModel,
    back_project,
    linear_depth,
    opengl_projection,
    opengl_view,
    project,
)

NEAR, FAR = 0.05, 8.0
SURFACE_TOLERANCE_M = 0.002
SPHERE_MESH_SAG = 0.07  # pybullet tessellates GEOM_SPHERE; its faces sit up to 0.066 r inside the sphere


# -- a scene with known geometry -------------------------------------------------------


class Solid(typing.NamedTuple):
    """A body in the scene and what it is: a box (centre, rotation, half extents) or a sphere (centre, radius)."""

    kind: str
    centre: np.ndarray
    rotation: np.ndarray
    size: np.ndarray

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance from each point to the true surface."""
        local = (points - self.centre) @ self.rotation
        if self.kind == "sphere":
            return np.abs(np.linalg.norm(local, axis=1) - self.size[0])
        q = np.abs(local) - self.size
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return np.abs(outside + np.minimum(q.max(axis=1), 0.0))

    def top_corners(self) -> np.ndarray:
        """The four corners of a box's top face, in order around it."""
        hx, hy, hz = self.size
        local = np.array([[hx, hy, hz], [-hx, hy, hz], [-hx, -hy, hz], [hx, -hy, hz]])
        return local @ self.rotation.T + self.centre


def _add(client: int, solid: Solid) -> int:
    if solid.kind == "sphere":
        collision = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=float(solid.size[0]), physicsClientId=client)
        visual = pybullet.createVisualShape(pybullet.GEOM_SPHERE, radius=float(solid.size[0]), physicsClientId=client)
        orientation = [0.0, 0.0, 0.0, 1.0]
    else:
        collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=solid.size.tolist(), physicsClientId=client)
        visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=solid.size.tolist(), physicsClientId=client)
        orientation = _quaternion(solid.rotation)
    return pybullet.createMultiBody(0.0, collision, visual, solid.centre.tolist(), orientation, physicsClientId=client)


def _quaternion(R: np.ndarray) -> list[float]:
    """(x, y, z, w) of a rotation about z (all the boxes here are turned about z only)."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    return [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box(centre: typing.Sequence[float], half: typing.Sequence[float], yaw: float = 0.0) -> Solid:
    return Solid("box", np.asarray(centre, float), _rot_z(yaw), np.asarray(half, float))


GROUND = _box([0.0, 0.0, -0.01], [3.0, 3.0, 0.01])
BOX_A = _box([0.10, -0.06, 0.03], [0.05, 0.04, 0.03])
BOX_B = _box([-0.08, -0.10, 0.045], [0.03, 0.06, 0.045], yaw=0.5)
BALL = Solid("sphere", np.array([-0.10, 0.10, 0.05]), np.eye(3), np.array([0.05]))
SOLIDS = (GROUND, BOX_A, BOX_B, BALL)


@pytest.fixture(scope="module")
def scene() -> typing.Iterator[tuple[int, dict[int, Solid]]]:
    client = pybullet.connect(pybullet.DIRECT)
    try:
        bodies = {_add(client, solid): solid for solid in SOLIDS}
        yield client, bodies
    finally:
        pybullet.disconnect(client)


def _look_at(eye: typing.Sequence[float], target: typing.Sequence[float], up: typing.Sequence[float]) -> np.ndarray:
    """T_base_camera of an optical frame at ``eye`` looking at ``target``, image up towards ``up``."""
    eye_v, target_v = np.asarray(eye, float), np.asarray(target, float)
    z = target_v - eye_v
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye_v
    return T


# straight down from 1 m, image turned 20 deg; and obliquely from the side, about 1 m away
POSE_DOWN = _look_at([0.02, 0.01, 1.0], [0.02, 0.01, 0.0], up=[math.cos(0.35), math.sin(0.35), 0.0])
POSE_OBLIQUE = _look_at([0.55, -0.55, 0.60], [0.0, 0.0, 0.03], up=[0.0, 0.0, 1.0])
CENTRED = Intrinsics.from_fov(160, 120, 58.0)
OFF_CENTRE = Intrinsics(160, 120, fx=150.0, fy=146.0, cx=66.3, cy=68.8)


def _render(client: int, intr: Intrinsics, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True z-depth in metres and the body id of every pixel (-1 where nothing was hit)."""
    _, _, _, depth_buffer, seg = pybullet.getCameraImage(
        intr.width, intr.height, opengl_view(T), opengl_projection(intr, NEAR, FAR), renderer=pybullet.ER_TINY_RENDERER, physicsClientId=client
    )
    shape = (intr.height, intr.width)
    return linear_depth(np.reshape(depth_buffer, shape), NEAR, FAR), np.reshape(seg, shape)


def _polygon_centroid_area(corners: np.ndarray) -> tuple[np.ndarray, float]:
    """Centroid and area of a simple polygon (shoelace formula)."""
    x, y = corners[:, 0], corners[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2.0
    cx = ((x + np.roll(x, -1)) * cross).sum() / (6.0 * area)
    cy = ((y + np.roll(y, -1)) * cross).sum() / (6.0 * area)
    return np.array([cx, cy]), abs(area)


# -- intrinsics and the matrices ---------------------------------------------------------


def test_primesense_intrinsics_from_the_field_of_view():
    intr = Intrinsics.from_fov(640, 480, 58.0)
    assert intr.fx == pytest.approx(577.3, abs=0.05) and intr.fy == intr.fx
    assert (intr.cx, intr.cy) == (319.5, 239.5)
    np.testing.assert_allclose(intr.K, np.array([[intr.fx, 0, 319.5], [0, intr.fx, 239.5], [0, 0, 1]]))
    half = intr.scaled(320, 240)
    assert (half.fx, half.cx, half.cy) == pytest.approx((intr.fx / 2, 159.5, 119.5))
    back = half.scaled(640, 480)
    assert (back.fx, back.fy, back.cx, back.cy) == pytest.approx((intr.fx, intr.fy, intr.cx, intr.cy))


def test_view_matrix_agrees_with_pybullet_look_at():
    eye, target = [0.3, -0.2, 0.9], [0.0, 0.1, 0.0]
    ours = np.reshape(opengl_view(_look_at(eye, target, up=[0, 0, 1])), (4, 4))
    theirs = np.reshape(pybullet.computeViewMatrix(eye, target, [0, 0, 1]), (4, 4))
    np.testing.assert_allclose(ours, theirs, atol=1e-6)


def test_projection_and_back_projection_invert_each_other():
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.6, 3.0, size=(OFF_CENTRE.height, OFF_CENTRE.width))
    points = back_project(depth, OFF_CENTRE, POSE_OBLIQUE)
    v, u = np.mgrid[0 : OFF_CENTRE.height, 0 : OFF_CENTRE.width]
    np.testing.assert_allclose(project(points, OFF_CENTRE, POSE_OBLIQUE), np.stack([u.ravel(), v.ravel()], axis=1), atol=1e-9)
    assert len(back_project(depth, OFF_CENTRE, POSE_OBLIQUE, stride=4)) == (120 // 4) * (160 // 4)
    assert np.isnan(project(POSE_DOWN[:3, 3] + [0.0, 0.0, 0.5], CENTRED, POSE_DOWN)).all()  # behind the camera


# -- rendering reproduces the pinhole model -------------------------------------------


@pytest.mark.parametrize("intr", [CENTRED, OFF_CENTRE], ids=["centred", "off-centre"])
@pytest.mark.parametrize("pose", [POSE_DOWN, POSE_OBLIQUE], ids=["down", "oblique"])
def test_back_projected_pixels_lie_on_the_surfaces_they_show(scene, intr, pose):
    client, bodies = scene
    depth, seg = _render(client, intr, pose)
    assert set(np.unique(seg)) == set(bodies), "every body is in view, nothing else is"
    points = back_project(depth, intr, pose)
    ids = seg[np.isfinite(depth)]
    assert len(points) == len(ids) == depth.size
    for body, solid in bodies.items():
        mine = points[ids == body]
        if solid.kind == "sphere":
            # the renderer draws a sphere as an inscribed mesh, up to 6.6 % of r
            # inside it: any point outside the true sphere is the camera's fault
            inside = solid.size[0] - np.linalg.norm(mine - solid.centre, axis=1)
            assert inside.min() > -5e-5 and inside.max() < SPHERE_MESH_SAG * solid.size[0]
            continue
        error = solid.distance(mine)
        assert error.max() < SURFACE_TOLERANCE_M, f"{solid.kind} at {solid.centre}: {error.max() * 1e3:.3f} mm"


@pytest.mark.parametrize("intr", [CENTRED, OFF_CENTRE], ids=["centred", "off-centre"])
@pytest.mark.parametrize("pose", [POSE_DOWN, POSE_OBLIQUE], ids=["down", "oblique"])
def test_box_tops_appear_where_project_puts_them(scene, intr, pose):
    client, bodies = scene
    depth, seg = _render(client, intr, pose)
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    points = back_project(depth, intr, pose).reshape(intr.height, intr.width, 3)
    for body, box in bodies.items():
        if box is GROUND or box.kind != "box":
            continue
        top_z = box.centre[2] + box.size[2]
        top = (seg == body) & (np.abs(points[..., 2] - top_z) < 5e-4)
        # a planar quad projects to the quad of its projected corners, so the
        # rendered face's pixel centroid and count must match that polygon
        centroid, area = _polygon_centroid_area(project(box.top_corners(), intr, pose))
        seen = np.array([u[top].mean(), v[top].mean()])
        assert np.linalg.norm(seen - centroid) < 0.25, f"face centroid {seen} vs projected {centroid}"
        assert top.sum() == pytest.approx(area, rel=0.06)
        centre_px = np.round(project(box.centre + [0, 0, box.size[2]], intr, pose)[0]).astype(int)
        assert top[centre_px[1], centre_px[0]], "the centre of the top face is at the pixel project predicts"


def test_nothing_hit_is_infinite(scene):
    client, _ = scene
    skyward = _look_at([0.0, 0.0, 0.5], [0.0, 0.0, 2.0], up=[1.0, 0.0, 0.0])
    depth, seg = _render(client, CENTRED, skyward)
    assert (seg == -1).all() and np.isposinf(depth).all()
    assert len(back_project(depth, CENTRED, skyward)) == 0


# -- the PrimeSense model --------------------------------------------------------------------

VGA = Intrinsics.from_fov(640, 480, 58.0)
MODEL = PrimeSenseModel()


def _flat(z: float, intr: Intrinsics = VGA) -> np.ndarray:
    return np.full((intr.height, intr.width), z)


@pytest.mark.parametrize("z", [1.0, 3.0])
def test_axial_noise_grows_with_the_square_of_range(z):
    measured = MODEL.apply(_flat(z), VGA, np.random.default_rng(7))
    assert np.isfinite(measured).all(), "a flat plane in range has no edges and no shadow"
    error = measured.astype(np.float64) - z
    assert error.std() == pytest.approx(MODEL.k_axial_per_m * z**2, rel=0.2)
    assert abs(error.mean()) < MODEL.depth_step_m(z, VGA)
    # every value is the depth of a whole number of 1/8-pixel disparity steps
    steps = MODEL.focal_px(VGA) * MODEL.baseline_m / measured.astype(np.float64) / MODEL.subpixel
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
    assert len(np.unique(measured)) < 12


def test_disparity_grid_belongs_to_the_sensor_not_the_render_size():
    small = Intrinsics.from_fov(160, 120, 58.0)
    assert MODEL.focal_px(small) == pytest.approx(MODEL.focal_px(VGA))
    measured = MODEL.apply(_flat(3.0, small), small, np.random.default_rng(7)).astype(np.float64)
    assert (measured - 3.0).std() == pytest.approx(MODEL.k_axial_per_m * 9.0, rel=0.2)


@pytest.mark.parametrize("z", [0.3, 0.49, 5.2, 7.0, math.inf, math.nan])
def test_out_of_range_is_missing(z):
    assert np.isnan(MODEL.apply(_flat(z), VGA, np.random.default_rng(0))).all()


@pytest.mark.parametrize("z", [0.52, 4.5])
def test_just_in_range_is_measured(z):
    assert np.isfinite(MODEL.apply(_flat(z), VGA, np.random.default_rng(0))).all()


def _step_scene() -> tuple[np.ndarray, slice]:
    """A foreground slab at 1 m in columns 200..399 in front of a wall at 2 m."""
    depth = _flat(2.0)
    columns = slice(200, 400)
    depth[:, columns] = 1.0
    return depth, columns


def test_depth_edges_are_missing():
    depth, _ = _step_scene()
    measured = MODEL.apply(depth, VGA, np.random.default_rng(11))
    missing = np.isnan(measured)
    for column in (199, 200, 399, 400):  # both sides of both discontinuities
        assert missing[:, column].all(), f"column {column}"
    # a ragged border: some, not all, pixels next to the right-hand edge are dropped
    band = missing[:, 401:403].mean()
    assert 0.1 < band < 0.3
    assert not missing[:, 405:].any() and not missing[:, 205:395].any()


def test_the_projector_casts_a_shadow_left_of_a_foreground_object():
    depth, _ = _step_scene()
    measured = MODEL.apply(depth, VGA, np.random.default_rng(11))
    # the projector sits baseline to the right: the wall loses f b (1/z1 - 1/z2) pixels left of the slab
    width = MODEL.focal_px(VGA) * MODEL.baseline_m * (1.0 / 1.0 - 1.0 / 2.0)
    assert width == pytest.approx(21.6, abs=0.1)
    shadow = np.isnan(measured[:, :200]).all(axis=0)
    assert shadow[200 - int(width) + 1 :].all() and not shadow[: 200 - int(width) - 2].any()
    no_shadow = PrimeSenseModel(projector_shadow=False).apply(depth, VGA, np.random.default_rng(11))
    assert np.isfinite(no_shadow[:, :195]).all()


def test_a_smooth_slope_is_not_an_edge():
    v, u = np.mgrid[0 : VGA.height, 0 : VGA.width]
    slope = 1.0 + 0.004 * u + 0.002 * v  # 1.0 m to 3.5 m across the image, seen at about 70 deg
    assert np.isfinite(MODEL.apply(slope, VGA, np.random.default_rng(5))).all()


# -- determinism ---------------------------------------------------------------------


def test_a_seeded_generator_reproduces_a_frame_exactly():
    depth, _ = _step_scene()
    first = MODEL.apply(depth, VGA, np.random.default_rng(42))
    again = MODEL.apply(depth, VGA, np.random.default_rng(42))
    other = MODEL.apply(depth, VGA, np.random.default_rng(43))
    assert first.dtype == np.float32
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other, equal_nan=True)
