"""Command messages: what the learner asks of the arm.

Two ways to move, as on the original platform: a closed-loop stream of
:class:`JointTargets` (about every 50 ms; the driver smooths the stream and
holds position when it stops) and an open-loop :class:`Trajectory` of timed
waypoints. The gripper and the cameras take their own commands.

These arrive from the network and end up in the physics loop, so every field
declares its type and limits (:mod:`groundling.bus.fields`): the codec checks
them on decode, and construction checks them too (:func:`validate` in
``__post_init__``), so a learner finds out at once, not from the arm's
refusal. Cross-field invariants (one position per waypoint, increasing times,
a width for ``action: width``) follow and name the field they blame.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

from groundling.bus.codec import message
from groundling.bus.fields import FieldError, limits, validate

GRIPPER_ACTIONS = ("open", "close", "width")
GripperAction = typing.Literal["open", "close", "width"]
MAX_JOINTS = 32  # joints in one command: any arm we drive has far fewer
MAX_WAYPOINTS = 10_000  # waypoints in one trajectory (minutes of motion at 50 ms)
MAX_TRAJECTORY_S = 3600.0  # the last waypoint's time
MAX_GRIPPER_WIDTH = 0.2  # metres
MAX_GRIPPER_FORCE = 1000.0  # newtons
CAMERA_WIDTH = (16, 1920)  # the driver's CameraSettings limits; 0 keeps the current size
CAMERA_HEIGHT = (16, 1440)
MAX_CAMERA_HZ = 60.0
MAX_NAME = 64  # a camera, an event kind, a trajectory id
MAX_DETAIL = 1000  # an event's detail text

_FLOAT_ARRAY = ("float64", "float32")
_STAMP = limits(min=0.0)


@message("joint_targets", schema=1)
@dataclasses.dataclass
class JointTargets:
    """Where the joints should go (rad); ``speed`` scales the driver's velocity limits (0, 1]."""

    stamp: float = dataclasses.field(metadata=_STAMP)
    position: np.ndarray = dataclasses.field(metadata=limits(dtypes=_FLOAT_ARRAY, shape=((1, MAX_JOINTS),), finite=True))
    speed: float = dataclasses.field(default=1.0, metadata=limits(min=0.0, max=1.0, min_open=True))

    def __post_init__(self) -> None:
        validate(self)


@message("trajectory", schema=1)
@dataclasses.dataclass
class Trajectory:
    """Timed waypoints: ``positions[k]`` (rad) reached ``times[k]`` seconds after the start."""

    stamp: float = dataclasses.field(metadata=_STAMP)
    times: np.ndarray = dataclasses.field(metadata=limits(dtypes=_FLOAT_ARRAY, shape=((1, MAX_WAYPOINTS),), finite=True))
    positions: np.ndarray = dataclasses.field(metadata=limits(dtypes=_FLOAT_ARRAY, shape=((1, MAX_WAYPOINTS), (1, MAX_JOINTS)), finite=True))
    id: str = dataclasses.field(default="", metadata=limits(max_len=MAX_NAME))

    def __post_init__(self) -> None:
        validate(self)
        if len(self.positions) != len(self.times):
            raise FieldError("positions", f"{len(self.positions)} waypoints for {len(self.times)} times")
        if self.times[0] < 0 or self.times[-1] > MAX_TRAJECTORY_S:
            raise FieldError("times", f"must lie in 0..{MAX_TRAJECTORY_S:g} s")
        if len(self.times) > 1 and not np.all(np.diff(self.times) > 0):
            raise FieldError("times", "must increase from one waypoint to the next")


@message("gripper_command", schema=1)
@dataclasses.dataclass
class GripperCommand:
    """Open, close (until the jaws meet something), or go to ``width`` metres."""

    stamp: float = dataclasses.field(metadata=_STAMP)
    action: GripperAction
    width: float | None = dataclasses.field(default=None, metadata=limits(min=0.0, max=MAX_GRIPPER_WIDTH))
    force: float = dataclasses.field(default=40.0, metadata=limits(min=0.0, max=MAX_GRIPPER_FORCE))

    def __post_init__(self) -> None:
        validate(self)
        if self.action == "width" and self.width is None:
            raise FieldError("width", f"action 'width' needs width in metres between 0 and {MAX_GRIPPER_WIDTH:g}")


@message("camera_request", schema=1)
@dataclasses.dataclass
class CameraRequest:
    """Ask a camera for frames: ``rate_hz`` 0 means one frame now; a size of 0 keeps the current one."""

    camera: str = dataclasses.field(metadata=limits(min_len=1, max_len=MAX_NAME))
    rate_hz: float = dataclasses.field(default=0.0, metadata=limits(min=0.0, max=MAX_CAMERA_HZ))
    width: int = dataclasses.field(default=0, metadata=limits(min=0, max=CAMERA_WIDTH[1]))
    height: int = dataclasses.field(default=0, metadata=limits(min=0, max=CAMERA_HEIGHT[1]))

    def __post_init__(self) -> None:
        validate(self)
        for name, (lo, hi) in (("width", CAMERA_WIDTH), ("height", CAMERA_HEIGHT)):
            size = getattr(self, name)
            if size and not lo <= size <= hi:
                raise FieldError(name, f"{size} is outside {lo}..{hi} (0 keeps the current size)")


@message("arm_event", schema=1)
@dataclasses.dataclass
class ArmEvent:
    """Something the driver wants the learner to know: trajectory_done, deadman, limit, grasp ..."""

    stamp: float
    kind: str = dataclasses.field(metadata=limits(min_len=1, max_len=MAX_NAME))
    detail: str = dataclasses.field(default="", metadata=limits(max_len=MAX_DETAIL))
    data: dict[str, typing.Any] = dataclasses.field(default_factory=dict, metadata=limits(max_len=256))
