"""The gripper as the grasp search sees it: boxes around the grasp point, and their gap to what stands near.

A grasp is chosen by how far the hand's model stays from the neighbours'
(:func:`hand_clearance`), so the model is conservative where it matters: it
is the collision geometry the arm describes
(:class:`~groundling.bus.descriptions.GripperInfo`, asked for through
:meth:`~groundling.robot.client.Arm.gripper`): for the Panda hand fingers
21 mm wide and 14-25 mm thick, widening upwards in bands, under a palm
208 x 63 mm; for the narrow gripper fingers 10 x 5 mm under a body 100 x 40 mm.
Nothing here assumes one gripper.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.bus.descriptions import GripperInfo
from groundling.plugins.actuators.chessplay.manipulation.obstacles import Obstacle

__all__ = ["HandModel", "hand_clearance"]


@dataclasses.dataclass(frozen=True)
class HandModel:
    """A parallel gripper around its grasp point, as boxes (metres); see :class:`GripperInfo` for the fields.

    ``u`` is along the closing axis, ``v`` across it, heights from the grasp
    point up. The palm is ``palm_half_length`` x ``palm_half_width`` (along,
    across) from ``palm_above_m`` up; each finger is ``finger_half_width``
    across and, from its inner face outwards, ``finger_thickness`` thick in
    the height bands that start at ``finger_bands`` (the first one at the
    fingertips, below the grasp point). ``stroke_m`` is the widest opening.
    """

    name: str
    stroke_m: float
    palm_half_length: float
    palm_half_width: float
    palm_above_m: float
    finger_half_width: float
    finger_bands: tuple[float, ...]
    finger_thickness: tuple[float, ...]

    @classmethod
    def from_info(cls, info: GripperInfo) -> HandModel:
        """The model of the gripper the arm described."""
        return cls(
            info.name,
            info.stroke_m,
            info.palm_half_length_m,
            info.palm_half_width_m,
            info.palm_above_m,
            info.finger_half_width_m,
            tuple(info.finger_bands_m),
            tuple(info.finger_thickness_m),
        )

    @property
    def fingertip_below_m(self) -> float:
        return -self.finger_bands[0]

    def boxes(self, opening: float) -> np.ndarray:
        """(k, 5) rows ``u0, u1, v0, v1, bottom`` for the fingers opened to ``opening`` and the palm."""
        rows = [(-self.palm_half_length, self.palm_half_length, -self.palm_half_width, self.palm_half_width, self.palm_above_m)]
        for bottom, thick in zip(self.finger_bands, self.finger_thickness):
            for sign in (1.0, -1.0):
                a, b = sign * opening / 2, sign * (opening / 2 + thick)
                rows.append((min(a, b), max(a, b), -self.finger_half_width, self.finger_half_width, bottom))
        return np.array(rows)


def hand_clearance(obstacles: typing.Sequence[Obstacle], centre: np.ndarray, boxes: np.ndarray, angle: float, grasp_z: float, z_margin: float = 0.002) -> float:
    """The least horizontal gap (m) between the hand's boxes and the obstacles that reach up to them.

    ``centre`` is the grasp point's board-frame xy, ``angle`` the closing
    axis's direction in the board frame, ``grasp_z`` the grasp point's
    board-frame height; an obstacle lower than a box's bottom (less
    ``z_margin``) passes under it. Infinite when nothing is in the way.
    """
    c, s = math.cos(angle), math.sin(angle)
    best = math.inf
    boxes = np.asarray(boxes, dtype=float)
    heights = grasp_z + boxes[:, 4] - z_margin  # what reaches up to a box is what stands above its bottom, less the margin
    for o in obstacles:
        reaching = o.top_z > heights
        if not reaching.any():
            continue
        dx, dy = o.xy - centre[:2]
        u, v = dx * c + dy * s, -dx * s + dy * c
        du = np.maximum(np.maximum(boxes[:, 0] - u, u - boxes[:, 1]), 0.0)
        dv = np.maximum(np.maximum(boxes[:, 2] - v, v - boxes[:, 3]), 0.0)
        gaps = np.hypot(du, dv)[reaching] - o.radii_above(heights[reaching])
        best = min(best, float(gaps.min()))
    return best
