"""Tree behaviours over the learner's Arm: ``arm.move_to``, ``arm.approach``, ``arm.retreat``,
``arm.grip``, ``arm.release``, ``arm.home``.

Each starts a non-blocking :class:`~.client.Motion` in ``initialise`` and
polls it in ``update``; when the tree stops one early, ``terminate`` stops the
arm where it is. All share one :class:`~.client.Arm` per runtime.
"""

from __future__ import annotations

import typing

import numpy as np
import py_trees
from py_trees.common import Status

from groundling.robot.client import Arm, ArmTimeout, Motion
from groundling.robot.kinematics import IKError, top_down
from groundling.plugins.actuators.arm.link import LinkMonitor
from groundling.robot.transforms import matrix_to_quaternion

SHARED_KEY = "arm.client"
LINK_KEY = "arm.link"


def arm_of(runtime: typing.Any) -> Arm:
    """The runtime's one Arm client, made on first use, with the watch that reports a lost link."""
    if runtime is None:
        raise RuntimeError("arm behaviours need the groundling runtime (run them with groundling run or the daemon)")
    runtime.shared(LINK_KEY, lambda: LinkMonitor(runtime.bus))
    return runtime.shared(SHARED_KEY, lambda: Arm(runtime.bus))


class _ArmBehaviour(py_trees.behaviour.Behaviour):
    """Start a motion on entry, poll it each tick, stop the arm if interrupted."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.arm: Arm | None = None
        self.motion: Motion | None = None

    def setup(self, **kwargs: typing.Any) -> None:
        self.arm = arm_of(kwargs.get("runtime"))

    def start(self, arm: Arm) -> Motion:
        raise NotImplementedError

    def initialise(self) -> None:
        assert self.arm is not None, "setup() was not called"
        self.motion = None
        try:
            self.motion = self.start(self.arm)
        except (IKError, ValueError, ArmTimeout) as exc:
            self.feedback_message = str(exc)

    def update(self) -> Status:
        if self.motion is None:
            return Status.FAILURE
        status = self.motion.status()
        if status == "running":
            return Status.RUNNING
        self.feedback_message = self.motion.reason or status
        return Status.SUCCESS if status == "succeeded" else Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.motion is not None and self.motion.status() == "running" and self.arm is not None:
            self.arm.stop()


class MoveTo(_ArmBehaviour):
    """Move to ``joints`` (rad), or put the gripper at ``position`` (m, base frame), top-down at ``yaw``."""

    def __init__(self, name: str, joints: list | None = None, position: list | None = None, yaw: float = 0.0,
                 speed: float = 0.5, timeout: float = 20.0) -> None:
        super().__init__(name)
        if (joints is None) == (position is None):
            raise ValueError("give exactly one of joints: [7 angles] or position: [x, y, z]")
        self.joints, self.position, self.yaw, self.speed, self.timeout = joints, position, yaw, speed, timeout

    def start(self, arm: Arm) -> Motion:
        if self.joints is not None:
            return arm.start_joint_move(self.joints, speed=self.speed, timeout=self.timeout)
        return arm.start_pose_move(self.position, top_down(self.yaw), speed=self.speed, timeout=self.timeout)


class Home(_ArmBehaviour):
    """Back to the arm's rest (ready) pose."""

    def __init__(self, name: str, speed: float = 0.5, timeout: float = 20.0) -> None:
        super().__init__(name)
        self.speed, self.timeout = speed, timeout

    def start(self, arm: Arm) -> Motion:
        return arm.start_joint_move(arm.model.rest, speed=self.speed, timeout=self.timeout)


class Approach(_ArmBehaviour):
    """Straight down onto ``position`` from ``distance`` above it (the gripper must be above already)."""

    def __init__(self, name: str, position: list, yaw: float = 0.0, distance: float = 0.10, timeout: float = 20.0) -> None:
        super().__init__(name)
        self.position, self.yaw, self.distance, self.timeout = position, yaw, distance, timeout
        self._phase = 0

    def initialise(self) -> None:
        self._phase = 0
        super().initialise()

    def start(self, arm: Arm) -> Motion:
        above = np.asarray(self.position, dtype=float) + [0.0, 0.0, self.distance]
        return arm.start_pose_move(above, top_down(self.yaw), timeout=self.timeout)

    def update(self) -> Status:
        status = super().update()
        if status == Status.SUCCESS and self._phase == 0 and self.arm is not None:
            self._phase = 1
            try:
                self.motion = self.arm.start_linear(self.position, top_down(self.yaw), timeout=self.timeout)
            except (IKError, ValueError) as exc:
                self.feedback_message = str(exc)
                return Status.FAILURE
            return Status.RUNNING
        return status


class Retreat(_ArmBehaviour):
    """Back away along the gripper's axis."""

    def __init__(self, name: str, distance: float = 0.10, timeout: float = 20.0) -> None:
        super().__init__(name)
        self.distance, self.timeout = distance, timeout

    def start(self, arm: Arm) -> Motion:
        pose = arm.pose()
        return arm.start_linear(pose[:3, 3] - pose[:3, 2] * self.distance, matrix_to_quaternion(pose[:3, :3]), timeout=self.timeout)


class Grip(_ArmBehaviour):
    """Close the gripper; fails when it closes on nothing."""

    def __init__(self, name: str, force: float = 40.0, timeout: float = 5.0) -> None:
        super().__init__(name)
        self.force, self.timeout = force, timeout

    def start(self, arm: Arm) -> Motion:
        return arm.start_gripper("close", force=self.force, timeout=self.timeout)


class Release(_ArmBehaviour):
    """Open the gripper (fully, or to ``width`` metres)."""

    def __init__(self, name: str, width: float | None = None, timeout: float = 5.0) -> None:
        super().__init__(name)
        self.width, self.timeout = width, timeout

    def start(self, arm: Arm) -> Motion:
        if self.width is None:
            return arm.start_gripper("open", timeout=self.timeout)
        return arm.start_gripper("width", self.width, timeout=self.timeout)


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "move_to": MoveTo, "home": Home, "approach": Approach, "retreat": Retreat, "grip": Grip, "release": Release,
}
