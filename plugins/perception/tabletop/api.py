"""The tabletop perception plugin's public types and keys: what its behaviours write, for any plugin to read.

The objects on the table are the generic :class:`groundling.beliefs.ObjectsBelief`
(``tabletop.segment`` writes it, ``tabletop.attributes`` fills in colour and
shape); this module adds what is particular to this plugin:

* :class:`TopViewBelief` -- one object's footprint read from the palm camera
  straight above it (``tabletop.top_view``), which a grasp planner may trust
  over the shoulder's slanted estimate;
* the blackboard keys and descriptor names the behaviours use by default.

Other plugins import this module only (never the segmentation, features or
top-view code), so a third-party segmenter can stand in for ``tabletop.segment``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.beliefs import Belief, register
from groundling.beliefs.keys import OBJECTS, frame_key

__all__ = ["LAB_TOP", "OBJECTS", "PALM_FRAME", "SHOULDER_FRAME", "TARGET", "TOP_VIEW", "TopViewBelief"]

SHOULDER_FRAME = frame_key("shoulder")  # the frame the objects belief was made from (RGBDFrame)
PALM_FRAME = frame_key("palm")  # the palm camera's latest view (RGB), taken above one object
TOP_VIEW = "/beliefs/tabletop/top_view"  # TopViewBelief
TARGET = "/task/target"  # str: the id of the object the palm camera is above
LAB_TOP = "tabletop.lab_top"  # descriptor: Lab colour of an object's top (L weighted half), what a palm view is matched against


@register
@dataclasses.dataclass(frozen=True)
class TopViewBelief(Belief):
    """Object ``object_id``'s footprint seen from straight above, from the palm frame stamped ``stamp``.

    ``found`` False (with ``reason``) when the view did not show it plainly:
    the shoulder's estimate stands. Otherwise ``xy`` is the footprint's centre
    (base frame, m), ``yaw`` its long side's heading, ``extent`` its length and
    width, ``pixels`` how many pixels it covered, and ``camera_xy`` where the
    camera was centred when the frame was taken (a view far from it is worth
    taking again from straight above).
    """

    KIND = "tabletop.top_view"
    VERSION = 1

    object_id: str
    stamp: float
    found: bool
    xy: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    yaw: float = 0.0
    extent: tuple[float, float] = (0.0, 0.0)
    pixels: int = 0
    camera_xy: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    reason: str = ""
