"""Running planned legs on the arm, through the learner's :class:`~groundling.robot.client.Arm` only, and knowing when they are done.

Legs are sent as one open-loop timed trajectory (:meth:`Arm.send_trajectory`;
the time law is :func:`~.timing.time_legs`), so the timing runs on the
robot's clock whatever the simulation's speed; arrivals are checked on the
joint states, once the driver has reported the trajectory (sent with its own
id) done (:meth:`Arm.trajectory_done`): a message that arrives late starts
late. A trajectory the driver refuses (:meth:`Arm.refused`) ends the wait at
once; one refused as late (``stale``) is sent again, at most ``_SEND_TRIES``
times. Before a trajectory the driver's speed scale is set back to 1
(:meth:`Arm.hold`): a streamed move (a servo's look) leaves it lower, and the
trajectory would run slower than planned. The jaws are told what to do with
:meth:`Arm.start_gripper` and watched on the joint states' clock too. Nothing
here publishes on the bus itself.

Every motion is noted in :attr:`Executor.trace` (robot clock, what), the
latest 200, for logs.
"""

from __future__ import annotations

import itertools
import math
import time
import typing
import uuid

import numpy as np

from groundling.bus.sensors import JointState
from groundling.plugins.actuators.chessplay.manipulation.outcomes import ManipulationFailure, ManipulationOutcome
from groundling.plugins.actuators.chessplay.manipulation.paths import Leg
from groundling.plugins.actuators.chessplay.manipulation.settings import ManipulationSettings
from groundling.plugins.actuators.chessplay.manipulation.timing import time_legs
from groundling.robot.client import ArmTimeout
from groundling.robot.kinematics import forward

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["Executor"]

_TRACE_LENGTH = 200
_TRAJECTORY, _TARGETS = "cmd/trajectory", "cmd/joint_targets"
_SEND_TRIES = 3  # a command refused as late is sent again, with a fresh stamp, this often at most


_DONE_GRACE_S = 2.0  # wall seconds a driver that never reports a trajectory done is waited for past its end


class _Sent(typing.NamedTuple):
    """A trajectory sent: its id, when it should end (robot clock), how long it lasts, and the refusals counted before it."""

    id: str
    end: float
    duration: float
    refused_before: int


class _Refused(ManipulationFailure):
    """The driver refused the trajectory being waited for; ``kind`` is its reason's kind (``stale`` may be sent again)."""

    def __init__(self, detail: str, kind: str) -> None:
        super().__init__("arm", detail)
        self.kind = kind


class Executor:
    """Sends legs and gripper commands through the :class:`Arm` and waits, on the robot clock, until they are done."""

    def __init__(self, arm: Arm, settings: ManipulationSettings) -> None:
        self.arm = arm
        self.settings = settings
        self.trace: list[tuple[float, str]] = []  # (robot clock, what happened): the latest motions, for logs
        self.owns_motion = False  # the last arm command was one of our trajectories (the speed scale is 1)
        self._ids = f"manipulator-{uuid.uuid4().hex[:8]}"  # trajectory ids: ours, and each its own
        self._sent = itertools.count(1)

    def note(self, what: str, stamp: float | None = None) -> None:
        self.trace.append((self.state().stamp if stamp is None else stamp, what))
        del self.trace[:-_TRACE_LENGTH]

    def state(self, after: float | None = None) -> JointState:
        """The latest joint state (one received after ``after``, monotonic clock); no state is a ``timeout``."""
        try:
            return self.arm.state(timeout=10.0, newer_than=after)
        except ArmTimeout as exc:
            raise ManipulationFailure("timeout", str(exc)) from None

    def outcome(self, ok: bool, cause: str, detail: str, t0: float, width: float = math.nan) -> ManipulationOutcome:
        """An outcome whose ``sim_seconds`` run from robot time ``t0`` to the latest joint state."""
        try:
            now = self.arm.state(timeout=2.0).stamp
        except ArmTimeout:
            now = t0
        return ManipulationOutcome(ok, cause, detail, max(0.0, now - t0), width)

    def prime(self) -> None:
        """Make the driver's speed scale 1 (a streamed move leaves it lower), so timed trajectories run as planned.

        The scale also bounds a trajectory's speed, so a hold the driver
        refused would leave the next trajectory lagging behind its timing: a
        hold refused as late is sent again.
        """
        state = self.state()
        if self.owns_motion and state.mode == "idle":
            return
        for attempt in range(_SEND_TRIES):
            before = self.arm.refused(_TARGETS).total
            self.arm.hold(state.position.copy(), speed=1.0)
            if self._hold_taken(before, last=attempt == _SEND_TRIES - 1):
                return
            state = self.state()
        raise AssertionError("unreachable: the last try returns or raises")

    def _hold_taken(self, before: int, last: bool) -> bool:
        """Wait for the driver to stream from the hold; False when it refused it as late and it may be sent again."""
        deadline = time.monotonic() + 2.0
        seen = 0  # states since the driver was first seen streaming (its dead-man may take over after: the scale stays)
        while time.monotonic() < deadline:
            asked = time.monotonic()
            state = self.state(after=asked)
            refusal = self.arm.refused(_TARGETS)
            if refusal.total > before:
                if refusal.kind == "stale" and not last:
                    self.note(f"the hold was refused as late ({refusal.detail}): sending it again", state.stamp)
                    return False
                raise ManipulationFailure("arm", f"the arm refused the hold before a trajectory: {refusal.detail}")
            if seen or state.mode == "streaming":
                seen += 1
            if seen >= 3:  # a few states on, a refusal would have been heard
                return True
        raise ManipulationFailure("timeout", "the arm did not take a joint target within 2 s")

    def run(
        self, legs: list[Leg], q0: np.ndarray, watch: typing.Callable[[JointState], None] | None = None, tolerance_m: float | None = None, settle: bool = True
    ) -> JointState:
        """Send the legs as one timed trajectory and wait (robot clock) until the arm is at the last waypoint.

        ``settle``: at rest there, within ``tolerance_m`` (default
        ``arrive_tolerance_m``); otherwise done once the trajectory's time is
        up and the hand is within ``tolerance_m`` (a stop nothing is done at).
        ``watch`` sees every joint state on the way. A trajectory the driver
        refuses as late (a loaded machine delivered it after ``max_staleness_s``)
        never moved the arm, so it is timed again from where the arm is and
        sent again, at most ``_SEND_TRIES`` times; any other refusal fails at once.
        """
        if not legs:
            return self.state()
        tol = tolerance_m if tolerance_m is not None else self.settings.arrive_tolerance_m
        for attempt in range(_SEND_TRIES):
            self.prime()
            start_state = self.state()
            p0 = forward(self.arm.model, start_state.position)[:3, 3]
            times, qs = time_legs(self.arm.model, self.settings, start_state.position, p0, legs)
            goal_p = forward(self.arm.model, qs[-1])[:3, 3]
            before = self.arm.refused(_TRAJECTORY).total
            trajectory_id = f"{self._ids}-{next(self._sent)}"
            self.arm.send_trajectory(times, qs, trajectory_id)
            self.owns_motion = True
            self.note(f"trajectory of {len(qs)} waypoints, {times[-1]:.2f} s, to {np.round(goal_p, 3).tolist()}", start_state.stamp)
            try:
                return self._arrival(_Sent(trajectory_id, start_state.stamp + float(times[-1]), float(times[-1]), before), goal_p, tol, settle, watch)
            except _Refused as refused:
                if refused.kind != "stale" or attempt == _SEND_TRIES - 1:
                    raise ManipulationFailure("arm", refused.detail) from None
                self.owns_motion = False
                self.note(f"{refused.detail}: sending it again")
        raise AssertionError("unreachable: the last try returns or raises")

    def _check_refused(self, before: int) -> None:
        """A trajectory the driver refused never moves the arm: stop waiting for it."""
        refusal = self.arm.refused(_TRAJECTORY)
        if refusal.total > before:
            raise _Refused(f"the arm refused the trajectory: {refusal.detail}", refusal.kind)

    def _ran(self, sent: _Sent, state: JointState, past_since: float | None) -> bool:
        """Whether the trajectory has been run: the driver said it is done, or it stays silent past the grace."""
        if self.arm.trajectory_done(sent.id):
            return True
        if past_since is None or time.monotonic() - past_since <= _DONE_GRACE_S:
            return False
        self.note(f"no trajectory_done for {sent.id} within {_DONE_GRACE_S:g} s: judged by the clock", state.stamp)
        return True

    def _arrival(self, sent: _Sent, goal_p: np.ndarray, tol: float, settle: bool, watch: typing.Callable[[JointState], None] | None) -> JointState:
        """Wait until the trajectory ``sent`` has brought the grasp point to ``goal_p``.

        Judged once the robot's clock has passed the trajectory's end and the
        driver has said it ran it: the driver starts it when the message
        arrives, and a message that arrives late (a loaded machine, a
        simulation far faster than real time) would otherwise be judged
        before it moved the arm. The settle time runs from then.
        """
        deadline_sim: float | None = None
        past_since: float | None = None  # wall time the robot clock was first seen past the end with no trajectory running
        deadline_wall = time.monotonic() + self.settings.wall_timeout_s + 20 * sent.duration
        while True:
            asked = time.monotonic()
            state = self.state(after=asked)
            if watch is not None:
                watch(state)
            self._check_refused(sent.refused_before)
            if state.stamp >= sent.end and state.mode != "trajectory":
                past_since = past_since if past_since is not None else time.monotonic()
                if deadline_sim is None and self._ran(sent, state, past_since):
                    deadline_sim = max(sent.end, state.stamp) + self.settings.settle_s
            if deadline_sim is not None and state.mode != "trajectory":
                error = float(np.linalg.norm(forward(self.arm.model, state.position)[:3, 3] - goal_p))
                speed = float(np.max(np.abs(state.velocity)))
                if error < tol and (not settle or speed < 0.1):
                    self.note(f"arrived ({error * 1000:.1f} mm)", state.stamp)
                    return state
                if state.stamp > deadline_sim:
                    if error < tol:
                        # There, but a joint still creeps (a held piece touching the board can keep the hold
                        # chattering): the hand is where it must be, which is what the next step needs.
                        self.note(f"arrived ({error * 1000:.1f} mm), a joint still moving at {speed:.2f} rad/s", state.stamp)
                        return state
                    raise ManipulationFailure(
                        "arm", f"the arm stopped {error * 1000:.1f} mm from {np.round(goal_p, 3).tolist()} (tolerance {tol * 1000:.1f} mm)"
                    )
            if time.monotonic() > deadline_wall:
                raise ManipulationFailure("timeout", f"no arrival within {self.settings.wall_timeout_s:g} s of wall time")

    def open_to(self, width: float) -> None:
        """Start opening the jaws to ``width`` without waiting (they open on the way to a piece)."""
        self.arm.start_gripper("width", width, force=40.0)

    def gripper(self, action: str, width: float | None = None, *, until_width: float | None = None) -> JointState:
        """Close, or go to ``width``, and wait on the robot clock until the jaws have done it.

        Closing ends when the driver reports a hold, or the jaws stand still
        nearly shut (nothing between them). Going to a width ends there, at
        ``until_width`` when opening past it, or when the jaws stop moving.
        """
        force = self.settings.grip_force_n if action == "close" else 40.0
        start = self.state()
        self.arm.start_gripper(action, width, force=force)
        self.note(f"gripper {action} {'' if width is None else f'{width * 1000:.0f} mm'}", start.stamp)
        history: list[tuple[float, float]] = []
        moved = False  # the command has reached the jaws (they left where they were)
        while True:
            state = self.state(after=time.monotonic())
            elapsed = state.stamp - start.stamp
            history.append((state.stamp, state.gripper_width))
            moved = moved or abs(state.gripper_width - start.gripper_width) > 5e-4 or elapsed > 0.25
            recent = [w for t, w in history if t >= state.stamp - 0.03]
            steady = moved and len(recent) >= 3 and elapsed > 0.04 and max(recent) - min(recent) < 4e-4
            if self._gripper_done(action, state, width, until_width, moved, steady, elapsed):
                return state

    def _gripper_done(self, action: str, state: JointState, width: float | None, until_width: float | None, moved: bool, steady: bool, elapsed: float) -> bool:
        if action == "close":
            done = bool(state.holding and moved) or steady  # on a piece (the driver says so, or the jaws stopped short), or shut on nothing
        else:
            past = until_width is not None and state.gripper_width >= until_width
            there = width is not None and abs(state.gripper_width - width) < 0.001 and (moved or elapsed > 0.05)
            done = past or there or steady
        return done or elapsed > self.settings.settle_s
