"""Command messages: what the learner asks of the arm.

Two ways to move, as on the original platform: a closed-loop stream of
:class:`JointTargets` (about every 50 ms; the driver smooths the stream and
holds position when it stops) and an open-loop :class:`Trajectory` of timed
waypoints. The gripper and the cameras take their own commands.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.bus.codec import message

GRIPPER_ACTIONS = ("open", "close", "width")


@message("joint_targets", schema=1)
@dataclasses.dataclass
class JointTargets:
    """Where the joints should go (rad); ``speed`` scales the driver's velocity limits (0, 1]."""

    stamp: float
    position: np.ndarray
    speed: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.position, np.ndarray) or self.position.ndim != 1 or not np.all(np.isfinite(self.position)):
            raise ValueError("position must be a 1-D array of finite joint angles")
        if not 0.0 < float(self.speed) <= 1.0:
            raise ValueError(f"speed must be in (0, 1], not {self.speed!r}")


@message("trajectory", schema=1)
@dataclasses.dataclass
class Trajectory:
    """Timed waypoints: ``positions[k]`` (rad) reached ``times[k]`` seconds after the start."""

    stamp: float
    times: np.ndarray
    positions: np.ndarray
    id: str = ""

    def __post_init__(self) -> None:
        if self.times.ndim != 1 or self.positions.ndim != 2 or len(self.times) != len(self.positions) or len(self.times) == 0:
            raise ValueError("a trajectory needs k times and a (k, joints) array of positions, k >= 1")
        if np.any(np.diff(self.times) <= 0) or self.times[0] < 0 or not np.all(np.isfinite(self.positions)):
            raise ValueError("trajectory times must start at >= 0 and increase; positions must be finite")


@message("gripper_command", schema=1)
@dataclasses.dataclass
class GripperCommand:
    """Open, close (until the jaws meet something), or go to ``width`` metres."""

    stamp: float
    action: str
    width: float | None = None
    force: float = 40.0

    def __post_init__(self) -> None:
        if self.action not in GRIPPER_ACTIONS:
            raise ValueError(f"action must be one of {', '.join(GRIPPER_ACTIONS)}, not {self.action!r}")
        if self.action == "width" and (self.width is None or not 0.0 <= self.width <= 0.2):
            raise ValueError("action 'width' needs width in metres between 0 and 0.2")


@message("camera_request", schema=1)
@dataclasses.dataclass
class CameraRequest:
    """Ask a camera for frames: ``rate_hz`` 0 means one frame now; a size of 0 keeps the current one."""

    camera: str
    rate_hz: float = 0.0
    width: int = 0
    height: int = 0

    def __post_init__(self) -> None:
        if self.rate_hz < 0 or self.width < 0 or self.height < 0:
            raise ValueError("rate and size must be >= 0")


@message("arm_event", schema=1)
@dataclasses.dataclass
class ArmEvent:
    """Something the driver wants the learner to know: trajectory_done, deadman, limit, grasp ..."""

    stamp: float
    kind: str
    detail: str = ""
    data: dict = dataclasses.field(default_factory=dict)
