"""What a driver says about its hardware, answered on request: the gripper's geometry.

A learner that plans grasps must know how wide the jaws open, how hard they
squeeze and where the fingers and palm are around the grasp point; it asks the
arm (a query on :data:`GRIPPER_KEY`, answered by the driver with a
:class:`GripperInfo`) instead of assuming a Panda hand, so the same learner
works with whichever gripper the arm has (as ROS publishes a robot's
description instead of compiling it into each node).

Geometry is the *collision* geometry, conservative where it matters, in the
gripper's own frame around the grasp point (the point midway between the
fingertip pads, where the jaws close): ``u`` along the closing axis, ``v``
across it, heights from the grasp point up. Each finger is described in
height bands (``finger_bands_m``: the bottom of each band, lowest first; a
band runs up to the next one, the last one up to the palm), each with its
thickness outwards from the finger's inner face, so a finger that widens
upwards is modelled band by band.
"""

from __future__ import annotations

import dataclasses

from groundling.bus.codec import message
from groundling.bus.fields import FieldError, limits, validate

GRIPPER_KEY = "arm/gripper"  # query: the driver answers with one GripperInfo
MAX_BANDS = 16
MAX_NAME = 64

_LENGTH = limits(min=0.0, max=0.5)
_BANDS = limits(min=-0.2, max=0.5, min_len=1, max_len=MAX_BANDS)


@message("gripper_info", schema=1)
@dataclasses.dataclass
class GripperInfo:
    """A parallel gripper's stroke, force and collision geometry around its grasp point (metres, newtons).

    ``stroke_m`` is the widest opening between the finger pads; ``max_force_n``
    the most the jaws squeeze with; ``tool_offset_m`` how far the grasp point is
    from the hand's mounting frame along its z axis (the arm's kinematic model
    must agree). The palm is a box ``2 * palm_half_length_m`` along the closing
    axis by ``2 * palm_half_width_m`` across, from ``palm_above_m`` above the
    grasp point up; each finger is ``2 * finger_half_width_m`` across.
    """

    name: str = dataclasses.field(metadata=limits(min_len=1, max_len=MAX_NAME))
    stroke_m: float = dataclasses.field(metadata=limits(min=0.005, max=0.3))
    max_force_n: float = dataclasses.field(metadata=limits(min=0.1, max=1000.0))
    tool_offset_m: float = dataclasses.field(metadata=_LENGTH)
    palm_half_length_m: float = dataclasses.field(metadata=_LENGTH)
    palm_half_width_m: float = dataclasses.field(metadata=_LENGTH)
    palm_above_m: float = dataclasses.field(metadata=_LENGTH)
    finger_half_width_m: float = dataclasses.field(metadata=limits(min=0.0005, max=0.1))
    finger_bands_m: list[float] = dataclasses.field(metadata=_BANDS)
    finger_thickness_m: list[float] = dataclasses.field(metadata=limits(min=0.0005, max=0.1, min_len=1, max_len=MAX_BANDS))
    frame_id: str = dataclasses.field(default="hand", metadata=limits(max_len=MAX_NAME))

    def __post_init__(self) -> None:
        validate(self)
        bands = list(self.finger_bands_m)
        if len(self.finger_thickness_m) != len(bands):
            raise FieldError("finger_thickness_m", f"must give one thickness per band ({len(bands)})")
        if any(b >= a for a, b in zip(bands[1:], bands)):
            raise FieldError("finger_bands_m", "must rise strictly, lowest band first")
        if bands[-1] >= self.palm_above_m:
            raise FieldError("finger_bands_m", "the last band must start below the palm")
        if bands[0] >= 0.0:
            raise FieldError("finger_bands_m", "the fingertips must reach below the grasp point")

    @property
    def fingertip_below_m(self) -> float:
        """How far the fingertips reach below the grasp point."""
        return -float(self.finger_bands_m[0])
