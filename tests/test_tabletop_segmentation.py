"""Tabletop segmentation and features on synthetic shoulder frames (ray-cast in numpy), and once through the simulator.

The synthetic frames are the shoulder camera of the tabletop task (640 x 480,
58 deg, at (-0.10, 0, 1.35) looking at (0.50, 0, 0)) over the table plane
z = 0, with boxes, upright cylinders and spheres ray-cast analytically,
Lambert-shaded, and PrimeSense-like depth noise (sigma = k z^2, seeded).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from groundling.bus.sensors import RGBDFrame
from groundling.camera import Intrinsics
from groundling.plugins.perception.tabletop.features import FEATURE_NAMES, colour_features, feature_vector, shape_features
from groundling.plugins.perception.tabletop.segmentation import NO_TABLE, OK, Segmenter, segment_frame

MM = 1e-3
TABLE_RGB = (158, 128, 97)
RED, BLUE, GREEN, YELLOW = (200, 30, 30), (30, 50, 200), (40, 160, 50), (230, 200, 40)


def look_at(eye, target) -> np.ndarray:
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


@dataclasses.dataclass
class Prim:
    shape: str  # box (size: x, y, z), cylinder (radius, height), sphere (radius); standing on z = 0
    xy: tuple[float, float]
    size: tuple[float, ...]
    rgb: tuple[int, int, int]
    yaw: float = 0.0


def render(prims: list[Prim], *, seed: int = 0, table: bool = True, width: int = 640, height: int = 480, noise: bool = True) -> RGBDFrame:
    """Ray-cast the table (a 1.0 x 1.2 m top at z = 0 over a floor at -0.75) and the primitives."""
    intr = Intrinsics.from_fov(width, height, 58.0)
    T = look_at((-0.10, 0.0, 1.35), (0.50, 0.0, 0.0))
    v, u = np.mgrid[0:height, 0:width].astype(float)
    d_opt = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    d = d_opt @ T[:3, :3].T  # base-frame ray directions with unit optical-axis component
    o = T[:3, 3]
    t_best = np.full((height, width), np.inf)
    normal = np.zeros((height, width, 3))
    colour = np.zeros((height, width, 3))

    def take(t, n, rgb):
        better = np.isfinite(t) & (t > 0) & (t < t_best)
        t_best[better] = t[better]
        normal[better] = n[better] if n.ndim == 3 else n
        colour[better] = rgb

    with np.errstate(divide="ignore", invalid="ignore"):
        floor_t = (-0.75 - o[2]) / d[..., 2]
        take(floor_t, np.array([0, 0, 1.0]), (110, 112, 120))
        if table:
            t = -o[2] / d[..., 2]
            p = o + t[..., None] * d
            on = (np.abs(p[..., 0] - 0.45) <= 0.5) & (np.abs(p[..., 1]) <= 0.6)
            take(np.where(on, t, np.inf), np.array([0, 0, 1.0]), TABLE_RGB)
        for prim in prims:
            c = np.array([prim.xy[0], prim.xy[1], 0.0])
            cy, sy = math.cos(prim.yaw), math.sin(prim.yaw)
            R = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
            ol = (o - c) @ R  # ray in the primitive's frame
            dl = d @ R
            if prim.shape == "box":
                half = np.array([prim.size[0] / 2, prim.size[1] / 2, prim.size[2] / 2])
                centre = np.array([0, 0, half[2]])
                t1 = (centre - half - ol) / dl
                t2 = (centre + half - ol) / dl
                tmin = np.minimum(t1, t2)
                tnear = tmin.max(axis=-1)
                tfar = np.maximum(t1, t2).min(axis=-1)
                hit = tnear <= tfar
                axis = tmin.argmax(axis=-1)
                nl = np.zeros_like(dl)
                np.put_along_axis(nl, axis[..., None], -np.sign(np.take_along_axis(dl, axis[..., None], -1)), -1)
                take(np.where(hit, tnear, np.inf), nl @ R.T, prim.rgb)
            elif prim.shape == "sphere":
                r = prim.size[0]
                oc = ol - np.array([0, 0, r])
                a = (dl * dl).sum(-1)
                b = (oc * dl).sum(-1)
                disc = b * b - a * ((oc * oc).sum() - r * r)
                t = (-b - np.sqrt(disc)) / a
                p = ol + t[..., None] * dl - np.array([0, 0, r])
                take(np.where(disc >= 0, t, np.inf), (p / r) @ R.T, prim.rgb)
            elif prim.shape == "cylinder":
                r, hgt = prim.size
                a = dl[..., 0] ** 2 + dl[..., 1] ** 2
                b = ol[0] * dl[..., 0] + ol[1] * dl[..., 1]
                disc = b * b - a * (ol[0] ** 2 + ol[1] ** 2 - r * r)
                t = (-b - np.sqrt(disc)) / a
                p = ol + t[..., None] * dl
                side = (disc >= 0) & (p[..., 2] >= 0) & (p[..., 2] <= hgt)
                n_side = np.stack([p[..., 0] / r, p[..., 1] / r, np.zeros_like(t)], -1)
                take(np.where(side, t, np.inf), n_side @ R.T, prim.rgb)
                tc = (hgt - ol[2]) / dl[..., 2]
                pc = ol + tc[..., None] * dl
                cap = pc[..., 0] ** 2 + pc[..., 1] ** 2 <= r * r
                take(np.where(cap, tc, np.inf), np.array([0, 0, 1.0]), prim.rgb)
    light = np.array([0.3, 0.2, 0.93])
    light /= np.linalg.norm(light)
    shade = 0.55 + 0.45 * np.clip(normal @ light, 0, 1)
    rgb = np.clip(colour * shade[..., None], 0, 255).astype(np.uint8)
    depth = np.where(np.isfinite(t_best), t_best, np.nan)  # t is z-depth: the optical component of d is 1
    if noise:
        rng = np.random.default_rng(seed)
        depth = depth + rng.standard_normal(depth.shape) * 1.425e-3 * depth**2
    return RGBDFrame(0.0, "shoulder", width, height, intr.fx, intr.fy, intr.cx, intr.cy, [float(x) for x in T.ravel()], rgb, depth.astype(np.float32))


def nearest(segments, xy):
    return min(segments, key=lambda s: np.hypot(*(s.centroid[:2] - np.asarray(xy))))


THREE = [
    Prim("box", (0.40, -0.15), (0.04, 0.04, 0.04), RED, 0.3),
    Prim("cylinder", (0.55, 0.10), (0.025, 0.05), BLUE),
    Prim("sphere", (0.30, 0.15), (0.025,), GREEN),
]


def test_three_separated_objects():
    result = segment_frame(render(THREE))
    assert result.status == OK, result
    assert len(result.segments) == 3, result.segments
    assert abs(result.plane[3]) < 2 * MM and result.plane[2] > 0.999
    # a ball's far lower side is hidden from one oblique view, so its footprint comes out short
    for prim, width, top, tol in ((THREE[0], 0.04, 0.04, 4), (THREE[1], 0.05, 0.05, 4), (THREE[2], 0.05, 0.05, 8)):
        seg = nearest(result.segments, prim.xy)
        assert np.hypot(*(seg.centroid[:2] - prim.xy)) < 3 * MM, (prim, seg)
        assert abs(seg.top_z - top) < 3 * MM, (prim, seg)
        assert abs(seg.centroid[2] - top / 2) < 2 * MM
        assert abs(seg.extent[0] - width) < tol * MM and abs(seg.extent[1] - width) < tol * MM, (prim, seg.extent)
    box = nearest(result.segments, THREE[0].xy)
    assert abs(((box.yaw - 0.3) + math.pi / 4) % (math.pi / 2) - math.pi / 4) < math.radians(5)
    assert len(box.pixels) > 100 and box.crop.shape[:2] == (box.bbox[2] - box.bbox[0], box.bbox[3] - box.bbox[1])


def test_elongated_box_yaw_and_extent():
    brick = Prim("box", (0.45, 0.0), (0.06, 0.025, 0.025), YELLOW, 0.6)  # the longest toy brick
    (seg,) = segment_frame(render([brick])).segments
    assert abs(seg.extent[0] - 0.06) < 6 * MM and abs(seg.extent[1] - 0.025) < 6 * MM
    assert abs(((seg.yaw - 0.6) + math.pi / 2) % math.pi - math.pi / 2) < math.radians(4)


def test_touching_toys_of_one_colour_are_split_when_longer_than_any_toy():
    twins = [Prim("box", (0.45, -0.0205), (0.04, 0.04, 0.04), RED), Prim("box", (0.45, 0.0205), (0.04, 0.04, 0.04), RED)]
    frame = render(twins)
    result = segment_frame(frame)
    assert len(result.segments) == 2, result.segments
    for prim in twins:
        seg = nearest(result.segments, prim.xy)
        assert np.hypot(*(seg.centroid[:2] - prim.xy)) < 8 * MM, (prim, seg)
    # the size prior is the segmenter's: without it, one 8 cm segment
    whole = Segmenter(max_toy_length_m=math.inf).segment(frame)
    assert len(whole.segments) == 1 and abs(whole.segments[0].extent[0] - 0.081) < 6 * MM, whole.segments


def test_touching_objects_of_different_colours_are_split():
    pair = [Prim("box", (0.45, -0.02), (0.04, 0.04, 0.04), RED), Prim("box", (0.45, 0.02), (0.04, 0.04, 0.04), BLUE)]
    result = segment_frame(render(pair))
    assert len(result.segments) == 2, result.segments
    for prim in pair:
        seg = nearest(result.segments, prim.xy)
        assert np.hypot(*(seg.centroid[:2] - prim.xy)) < 5 * MM, (prim, seg)


def test_one_shaded_object_is_not_split():
    result = segment_frame(render([Prim("box", (0.5, 0.0), (0.05, 0.05, 0.05), RED, 0.7)]))
    assert len(result.segments) == 1, result.segments


def test_empty_table():
    result = segment_frame(render([]))
    assert result.status == OK and result.segments == [] and result.bin is None, result


def test_no_table():
    frame = render([], table=False)
    wall = dataclasses.replace(frame, depth=np.full_like(frame.depth, 4.0))
    assert segment_frame(wall).status == NO_TABLE
    rng = np.random.default_rng(1)
    noise = dataclasses.replace(frame, depth=rng.uniform(0.3, 5.0, frame.depth.shape).astype(np.float32))
    result = segment_frame(noise)
    assert result.status == NO_TABLE and result.reason
    blind = dataclasses.replace(frame, depth=np.full_like(frame.depth, np.nan))
    assert segment_frame(blind).status == NO_TABLE
    assert segment_frame(dataclasses.replace(frame, depth=None)).status == NO_TABLE


def test_tall_things_are_excluded():
    arm = Prim("box", (0.2, -0.2), (0.08, 0.08, 0.4), (230, 230, 230))
    result = segment_frame(render([arm, THREE[0]]))
    assert len(result.segments) == 1 and result.excluded


def test_bin_is_reported_not_segmented():
    walls = [Prim("box", (0.60, -0.25 + dy), (0.20, 0.01, 0.05), (90, 90, 90)) for dy in (-0.075, 0.075)]
    walls += [Prim("box", (0.60 + dx, -0.25), (0.01, 0.16, 0.05), (90, 90, 90)) for dx in (-0.095, 0.095)]
    result = segment_frame(render(walls + [Prim("box", (0.60, -0.25), (0.04, 0.04, 0.04), RED)] + THREE[1:]))
    assert result.bin is not None, result
    assert np.hypot(*(result.bin.centre[:2] - (0.60, -0.25))) < 8 * MM, result.bin
    assert abs(result.bin.rim_z - 0.05) < 5 * MM
    assert len(result.segments) == 3
    inside = nearest(result.segments, (0.60, -0.25))
    assert inside.in_bin and sum(s.in_bin for s in result.segments) == 1


def test_colour_features_separate_red_and_blue():
    result = segment_frame(render(THREE))
    red = colour_features(result_frame := render(THREE), nearest(result.segments, THREE[0].xy))
    blue = colour_features(result_frame, nearest(result.segments, THREE[1].xy))
    assert red["a"] > 20 and red["b"] > 10
    assert blue["b"] < -20 and blue["a"] < red["a"]


def test_shape_features_ball_versus_cube():
    frame = render([Prim("box", (0.40, -0.1), (0.05, 0.05, 0.05), RED), Prim("sphere", (0.45, 0.12), (0.025,), RED)])
    result = segment_frame(frame)
    cube = shape_features(nearest(result.segments, (0.40, -0.1)))
    ball = shape_features(nearest(result.segments, (0.45, 0.12)))
    assert cube["top_spread"] < 0.5 * ball["top_spread"], (cube, ball)
    assert cube["near_top_fraction"] > ball["near_top_fraction"]
    vector = feature_vector(frame, result.segments[0])
    assert vector.shape == (len(FEATURE_NAMES),) and np.isfinite(vector).all()


def test_deterministic():
    frame = render(THREE, seed=3)
    a, b = segment_frame(frame), segment_frame(frame)
    assert [tuple(s.centroid) for s in a.segments] == [tuple(s.centroid) for s in b.segments]


@pytest.mark.slow
def test_segments_a_simulated_frame():
    from groundling.plugins.actuators.simarm.scene import ObjectSpec
    from groundling.plugins.actuators.simarm.session import SimSession

    specs = [
        ObjectSpec("t_box", "box", [0.04, 0.04, 0.04], [0.8, 0.1, 0.1, 1.0], position=[0.40, -0.15, 0.02]),
        ObjectSpec("t_cyl", "cylinder", [0.025, 0.05], [0.1, 0.2, 0.8, 1.0], position=[0.55, 0.10, 0.025]),
        ObjectSpec("t_ball", "sphere", [0.025], [0.1, 0.6, 0.2, 1.0], position=[0.35, 0.15, 0.025]),
        ObjectSpec(
            "t_brick", "box", [0.06, 0.03, 0.03], [0.9, 0.8, 0.1, 1.0], position=[0.60, -0.05, 0.015], orientation=[0.0, 0.0, math.sin(0.3), math.cos(0.3)]
        ),
    ]
    with SimSession(seed=2) as sim:
        sim.arm.tuck(timeout=90)  # best effort on a loaded machine: an arm left in view is excluded as too tall
        sim.world.spawn(*specs)
        import time

        time.sleep(0.5)
        frame = sim.arm.request_frame("shoulder", timeout=30)
        truth = {o["id"]: o for o in sim.world.list()}
    result = segment_frame(frame)
    assert result.ok, result
    found = []
    for spec in specs:
        xy = np.array(truth[spec.id]["position"][:2]) if "position" in truth[spec.id] else np.array(spec.position[:2])
        near = [s for s in result.segments if np.hypot(*(s.centroid[:2] - xy)) < 5 * MM]
        assert len(near) == 1, (spec.id, xy, result.segments)
        found.append(near[0].index)
    assert len(set(found)) == len(specs) == len(result.segments), result.segments


# -- the plugin's behaviours and beliefs ------------------------------------------------------------------------------


def test_measuring_a_segments_own_pixels_gives_the_same_segment():
    from groundling.plugins.perception.tabletop.segmentation import measure_pixels

    frame = render(THREE, seed=1)
    result = segment_frame(frame)
    again = measure_pixels(frame, result.plane, [s.pixels for s in result.segments])
    for s, m in zip(result.segments, again):
        assert m is not None
        assert np.array_equal(s.points, m.points) and np.array_equal(s.centroid, m.centroid) and (s.yaw, s.extent) == (m.yaw, m.extent)


def test_the_objects_belief_carries_geometry_pixels_and_attributes_and_round_trips():
    from groundling.beliefs import ObjectsBelief
    from groundling.plugins.perception.tabletop.api import LAB_TOP
    from groundling.plugins.perception.tabletop.behaviours import load_attribute_model, segment_objects, with_attributes

    frame = render(THREE, seed=2)
    belief, reason = segment_objects(frame)
    assert belief is not None, reason
    segments = segment_frame(frame).segments
    assert len(belief.objects) == len(segments) == 3
    for o, s in zip(belief.objects, segments):
        assert np.allclose(o.position, s.centroid) and o.top_z == pytest.approx(s.top_z) and len(o.pixels) == len(s.pixels)
    believed = with_attributes(frame, belief, load_attribute_model())
    for o in believed.objects:
        assert set(o.attributes) == {"color", "shape"} and sum(o.attributes["color"].values()) == pytest.approx(1.0)
        assert o.descriptors[LAB_TOP].shape == (3,)
    back = ObjectsBelief.from_dict(believed.to_dict())
    assert back.to_dict() == believed.to_dict() and back.objects[0].pixels.dtype.kind == "i"


class _Arm:
    def __init__(self, frame):
        self.frame = frame

    def request_frame(self, camera, **kwargs):
        return self.frame


class _Runtime:
    def __init__(self, **shared):
        self.objects = dict(shared)

    def shared(self, key, factory):
        if key not in self.objects:
            self.objects[key] = factory()
        return self.objects[key]


def _tick_to_end(behaviour, limit_s: float = 30.0):
    import time

    from py_trees.common import Status

    behaviour.tick_once()
    until = time.monotonic() + limit_s
    while behaviour.status == Status.RUNNING and time.monotonic() < until:
        time.sleep(0.01)
        behaviour.tick_once()
    return behaviour.status


def test_segment_then_attributes_write_the_belief_on_the_tick_through_their_clients():
    import py_trees
    from py_trees.common import Status

    from groundling.beliefs import ObjectsBelief
    from groundling.plugins.perception.tabletop.behaviours import Attributes, SegmentTable

    py_trees.blackboard.Blackboard.clear()
    frame = render(THREE, seed=4)
    runtime = _Runtime(**{"arm.client": _Arm(frame)})
    segment, attributes = SegmentTable("segment"), Attributes("attributes")
    assert set(segment.bb.write) == {"/beliefs/objects", "/frames/shoulder"}
    assert {"/beliefs/objects", "/frames/shoulder"} <= set(attributes.bb.read) and set(attributes.bb.write) == {"/beliefs/objects"}
    for b in (segment, attributes):
        b.setup(runtime=runtime)
    assert _tick_to_end(segment) == Status.SUCCESS
    belief = py_trees.blackboard.Blackboard.get("/beliefs/objects")
    assert isinstance(belief, ObjectsBelief) and len(belief.objects) == 3 and not belief.objects[0].attributes
    assert _tick_to_end(attributes) == Status.SUCCESS
    believed = py_trees.blackboard.Blackboard.get("/beliefs/objects")
    assert [o.id for o in believed.objects] == [o.id for o in belief.objects] and all(o.attributes for o in believed.objects)
    runtime.objects["tabletop.worker"].close()
    py_trees.blackboard.Blackboard.clear()
