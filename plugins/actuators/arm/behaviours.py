"""Tree behaviours over the learner's Arm: ``arm.move_to``, ``arm.approach``, ``arm.retreat``,
``arm.grip``, ``arm.release``, ``arm.home``.

Each is a :class:`~groundling.trees.threaded.ThreadedStep`: the inverse
kinematics (a straight line is one solve per centimetre) and the wait for
the arm run on the task's worker thread, never on the tick, and the node
answers RUNNING meanwhile. When the tree stops one early (a timeout, a
cancelled task) the arm is aborted (:class:`~.steps.AbortsArm`): the motion
fails at once and the arm holds where it is; it takes commands again for
the next step. All share one :class:`~groundling.robot.client.Arm` per
runtime (:func:`arm_of`).

Blackboard: ``arm.move_to`` and ``arm.approach`` take their target from
``position_key`` instead of ``position`` when given (a base-frame ``[x, y,
z]``, or a belief with a ``position``, such as an
:class:`~groundling.beliefs.ObjectHypothesis`); the key is read on the tick
the node starts, through the node's blackboard client, so ``groundling tree
show`` lists it. The other behaviours read and write no key.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import py_trees
from py_trees.common import Access

from groundling.plugins.actuators.arm.link import LinkMonitor
from groundling.plugins.actuators.arm.steps import AbortsArm
from groundling.robot.client import SHARED_KEY, Arm, ArmTimeout, Motion, shared_arm
from groundling.robot.kinematics import IKError, top_down
from groundling.robot.transforms import matrix_to_quaternion
from groundling.trees.threaded import ThreadedStep

__all__ = ["BEHAVIOURS", "LINK_KEY", "SHARED_KEY", "Approach", "ArmStep", "Grip", "Home", "MoveTo", "Release", "Retreat", "arm_of"]

LINK_KEY = "arm.link"


def arm_of(runtime: typing.Any) -> Arm:
    """The runtime's one Arm client, made on first use, with the watch that reports a lost link."""
    if runtime is None:
        raise RuntimeError("arm behaviours need the groundling runtime (run them with groundling run or the daemon)")
    runtime.shared(LINK_KEY, lambda: LinkMonitor(runtime.bus))
    return shared_arm(runtime)


@dataclasses.dataclass
class ArmJob:
    """What one run of an arm step works on: the arm, the target read on the tick, and why it failed."""

    arm: Arm
    target: np.ndarray | None = None
    problem: str = ""


def _position(value: typing.Any, key: str) -> np.ndarray:
    """A base-frame xyz from a blackboard value: ``[x, y, z]`` or anything with a ``position``."""
    try:
        point = np.asarray(getattr(value, "position", value), dtype=float).ravel()
    except (TypeError, ValueError):
        point = np.zeros(0)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{key} holds no position [x, y, z] (got {value!r:.80})")
    return point


class ArmStep(AbortsArm, ThreadedStep):
    """Plan and move on the worker; the step succeeds when the motion does. Subclasses give :meth:`move`.

    ``move(job)`` starts motions and waits for them (blocking, on the worker),
    returning whether they succeeded; a motion's failure reason becomes the
    node's feedback message.
    """

    needs = "the groundling runtime (run arm behaviours with groundling run or the daemon)"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=name)
        self.arm: Arm | None = None
        self.job: ArmJob | None = None

    def setup(self, **kwargs: typing.Any) -> None:
        super().setup(**kwargs)
        self.arm = arm_of(self.runtime)

    def target(self) -> np.ndarray | None:
        """What the step reads from the blackboard, on the tick it starts (None: nothing)."""
        return None

    def subject(self) -> ArmJob:
        assert self.job is not None, "the step was not initialised"
        return self.job

    def initialise(self) -> None:
        assert self.arm is not None, "setup() was not called"
        self.job = ArmJob(self.arm)
        try:
            self.job.target = self.target()
        except (KeyError, ValueError) as exc:
            self.job.problem = str(exc)
        super().initialise()

    def work(self, subject: ArmJob) -> bool:
        if subject.problem:
            return False
        try:
            return self.move(subject)
        except (IKError, ValueError, ArmTimeout) as exc:
            subject.problem = str(exc)
            return False

    def move(self, job: ArmJob) -> bool:
        raise NotImplementedError

    @staticmethod
    def _wait(job: ArmJob, motion: Motion) -> bool:
        ok = motion.wait()
        if not ok:
            job.problem = motion.reason or motion.status()
        return ok


class _TargetStep(ArmStep):
    """A step whose target position is a parameter or a blackboard key (``position_key``)."""

    def __init__(self, name: str, position: list | None, position_key: str | None) -> None:
        super().__init__(name)
        self.position = position
        self.position_key = position_key
        if position_key is not None:
            self.bb.register_key(key=position_key, access=Access.READ)

    def target(self) -> np.ndarray | None:
        if self.position_key is not None:
            return _position(self.bb.get(self.position_key), self.position_key)
        return None if self.position is None else np.asarray(self.position, dtype=float)


class MoveTo(_TargetStep):
    """Move to ``joints`` (rad), or put the gripper at ``position`` (m, base frame; or the one at ``position_key``), top-down at ``yaw``."""

    def __init__(
        self,
        name: str,
        joints: list | None = None,
        position: list | None = None,
        yaw: float = 0.0,
        speed: float = 0.5,
        timeout: float = 20.0,
        position_key: str | None = None,
    ) -> None:
        if sum(x is not None for x in (joints, position, position_key)) != 1:
            raise ValueError("give exactly one of joints: [7 angles], position: [x, y, z] or position_key: /blackboard/key")
        super().__init__(name, position, position_key)
        self.joints, self.yaw, self.speed, self.timeout = joints, yaw, speed, timeout

    def move(self, job: ArmJob) -> bool:
        if self.joints is not None:
            return self._wait(job, job.arm.start_joint_move(self.joints, speed=self.speed, timeout=self.timeout))
        return self._wait(job, job.arm.start_pose_move(job.target, top_down(self.yaw), speed=self.speed, timeout=self.timeout))


class Home(ArmStep):
    """Back to the arm's rest (ready) pose."""

    def __init__(self, name: str, speed: float = 0.5, timeout: float = 20.0) -> None:
        super().__init__(name)
        self.speed, self.timeout = speed, timeout

    def move(self, job: ArmJob) -> bool:
        return self._wait(job, job.arm.start_joint_move(job.arm.model.rest, speed=self.speed, timeout=self.timeout))


class Approach(_TargetStep):
    """Straight down onto ``position`` (or the one at ``position_key``) from ``distance`` above it."""

    def __init__(
        self, name: str, position: list | None = None, yaw: float = 0.0, distance: float = 0.10, timeout: float = 20.0, position_key: str | None = None
    ) -> None:
        if (position is None) == (position_key is None):
            raise ValueError("give exactly one of position: [x, y, z] or position_key: /blackboard/key")
        super().__init__(name, position, position_key)
        self.yaw, self.distance, self.timeout = yaw, distance, timeout

    def move(self, job: ArmJob) -> bool:
        assert job.target is not None
        orientation = top_down(self.yaw)
        above = job.target + [0.0, 0.0, self.distance]
        if not self._wait(job, job.arm.start_pose_move(above, orientation, timeout=self.timeout)):
            return False
        return self._wait(job, job.arm.start_linear(job.target, orientation, timeout=self.timeout))


class Retreat(ArmStep):
    """Back away along the gripper's axis."""

    def __init__(self, name: str, distance: float = 0.10, timeout: float = 20.0) -> None:
        super().__init__(name)
        self.distance, self.timeout = distance, timeout

    def move(self, job: ArmJob) -> bool:
        pose = job.arm.pose()
        return self._wait(job, job.arm.start_linear(pose[:3, 3] - pose[:3, 2] * self.distance, matrix_to_quaternion(pose[:3, :3]), timeout=self.timeout))


class Grip(ArmStep):
    """Close the gripper; fails when it closes on nothing."""

    def __init__(self, name: str, force: float = 40.0, timeout: float = 5.0) -> None:
        super().__init__(name)
        self.force, self.timeout = force, timeout

    def move(self, job: ArmJob) -> bool:
        return self._wait(job, job.arm.start_gripper("close", force=self.force, timeout=self.timeout))


class Release(ArmStep):
    """Open the gripper (fully, or to ``width`` metres)."""

    def __init__(self, name: str, width: float | None = None, timeout: float = 5.0) -> None:
        super().__init__(name)
        self.width, self.timeout = width, timeout

    def move(self, job: ArmJob) -> bool:
        if self.width is None:
            return self._wait(job, job.arm.start_gripper("open", timeout=self.timeout))
        return self._wait(job, job.arm.start_gripper("width", self.width, timeout=self.timeout))


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "move_to": MoveTo,
    "home": Home,
    "approach": Approach,
    "retreat": Retreat,
    "grip": Grip,
    "release": Release,
}
