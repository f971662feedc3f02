"""The Panda hand as the grasp search sees it: boxes around the grasp point, and their gap to what stands near.

A grasp is chosen by how far the hand's model stays from the neighbours'
(:func:`hand_clearance`), so the model is conservative where it matters: the
boxes are the URDF's collision meshes (fingers 21 mm wide and 14-25 mm thick,
widening upwards in bands, a palm 208 x 63 mm), not the visual meshes.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.plugins.actuators.chessplay.manipulation.obstacles import Obstacle

__all__ = ["PANDA_HAND", "HandModel", "hand_clearance"]


@dataclasses.dataclass(frozen=True)
class HandModel:
    """The Panda hand around its grasp point, as boxes, from the URDF's collision meshes (metres).

    ``u`` is along the closing axis, ``v`` across it, heights from the grasp
    point up. The palm is ``palm_half_length`` x ``palm_half_width`` (along,
    across) from ``palm_above_m`` up; each finger is ``finger_half_width``
    across and, from its inner face outwards, ``finger_thickness`` thick in
    the three height bands that start at ``finger_bands`` (its tip is 7.2 mm
    below the grasp point).
    """

    palm_half_length: float = 0.104
    palm_half_width: float = 0.0316
    palm_above_m: float = 0.039
    finger_half_width: float = 0.0105
    finger_bands: tuple[float, ...] = (-0.0072, 0.0005, 0.0082, 0.0159, 0.0236, 0.0313)
    finger_thickness: tuple[float, ...] = (0.0160, 0.0178, 0.0195, 0.0212, 0.0229, 0.0247)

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


PANDA_HAND = HandModel()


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
