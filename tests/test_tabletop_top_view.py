"""The palm camera's closer look: an object's footprint from an RGB view straight above it."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.tabletop.top_view import footprint_from_above, object_lab

TABLE = (158, 128, 97)
RED = (204, 20, 20)
BLUE = (25, 64, 204)
W, H, F = 320, 240, 230.0
CAMERA_Z = 0.18


def _camera() -> np.ndarray:
    """Straight down from CAMERA_Z over (0.45, 0): image x along base x, image y along base -y."""
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = [0.45, 0.0, CAMERA_Z]
    return T


def _pixel(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    p = (xyz - T[:3, 3]) @ T[:3, :3]
    return np.stack([F * p[:, 0] / p[:, 2] + W / 2, F * p[:, 1] / p[:, 2] + H / 2], axis=1)


def _box_corners(xy, yaw, length, width, z) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
    rot = local @ np.array([[c, s], [-s, c]])
    return np.column_stack([rot + xy, np.full(4, z)])


def _frame(objects) -> RGBDFrame:
    """A palm view of the table with ``objects`` = [(xy, yaw, length, width, top_z, rgb)] drawn as their tops."""
    T = _camera()
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = TABLE
    for xy, yaw, length, width, top, colour in objects:
        poly = _pixel(T, _box_corners(np.asarray(xy), yaw, length, width, top))
        cv2.fillConvexPoly(rgb, np.round(poly * 16).astype(np.int32), colour, lineType=cv2.LINE_AA, shift=4)
    return RGBDFrame(0.0, "palm", W, H, F, F, W / 2, H / 2, T.ravel().tolist(), rgb)


def _red_lab() -> np.ndarray:
    patch = _frame([((0.45, 0.0), 0.0, 0.04, 0.04, 0.03, RED)])
    return object_lab(patch, np.argwhere(np.all(patch.rgb == RED, axis=2)))


def test_reads_centre_heading_and_size_of_a_prism_seen_from_above() -> None:
    frame = _frame([((0.452, -0.006), 0.30, 0.050, 0.0275, 0.03, RED)])
    view = footprint_from_above(frame, (0.447, 0.0), (0.042, 0.030), 0.03, _red_lab())
    assert view is not None
    assert np.allclose(view.xy, [0.452, -0.006], atol=0.001)
    assert abs(math.degrees(view.yaw - 0.30)) < 1.5
    assert view.extent == pytest.approx((0.050, 0.0275), abs=0.002)


def test_a_touching_neighbour_of_another_colour_stays_out() -> None:
    frame = _frame([((0.45, 0.0), 0.0, 0.04, 0.03, 0.03, RED), ((0.45, 0.035), 0.0, 0.04, 0.04, 0.03, BLUE)])
    view = footprint_from_above(frame, (0.45, 0.0), (0.04, 0.03), 0.03, _red_lab())
    assert view is not None
    assert view.extent == pytest.approx((0.04, 0.03), abs=0.002)


def test_gives_up_when_the_object_looks_like_the_table_or_is_not_there() -> None:
    table_coloured = _frame([((0.45, 0.0), 0.0, 0.04, 0.03, 0.03, TABLE)])
    lab = object_lab(table_coloured, np.array([[H // 2, W // 2]]))
    assert footprint_from_above(table_coloured, (0.45, 0.0), (0.04, 0.03), 0.03, lab) is None
    empty = _frame([])
    assert footprint_from_above(empty, (0.45, 0.0), (0.04, 0.03), 0.03, _red_lab()) is None


def test_gives_up_on_a_silhouette_far_larger_than_the_segment() -> None:
    # two red toys touching read as one: too large to be the object the shoulder saw
    frame = _frame([((0.45, 0.0), 0.0, 0.04, 0.04, 0.03, RED), ((0.45, 0.04), 0.0, 0.04, 0.04, 0.03, RED)])
    assert footprint_from_above(frame, (0.45, 0.0), (0.04, 0.04), 0.03, _red_lab()) is None


def test_finds_an_object_nudged_since_the_shoulder_saw_it_and_not_its_twin_further_off() -> None:
    frame = _frame([((0.47, 0.02), 0.2, 0.04, 0.03, 0.03, RED), ((0.39, -0.05), 0.0, 0.04, 0.03, 0.03, RED)])
    view = footprint_from_above(frame, (0.45, 0.0), (0.04, 0.03), 0.03, _red_lab())
    assert view is not None and np.allclose(view.xy, [0.47, 0.02], atol=0.001)
