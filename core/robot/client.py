"""The learner's Arm: the one object applications command an arm through, over the bus.

It is what the original platform's ``Arm`` object was: joint moves and
Cartesian moves (through this side's own inverse kinematics), approach and
retreat along the gripper's axis, the gripper, waiting until a motion arrives
or times out, and the latest camera frames as numpy arrays. It knows the arm
only from what the driver publishes — joint states, frames, events — exactly
as it would a real arm; it never touches the simulator.

Motions are non-blocking :class:`Motion` objects so behaviour trees can poll
them from ``update``; the blocking methods (``move_joints``, ``move_pose``,
``close_gripper`` ...) start a motion and wait for it. Closed-loop motions
stream joint targets every ``stream_period`` seconds from a background
thread; the driver smooths the stream and holds position if it stops.

:meth:`Arm.abort` is the learner's stop for a task that is cancelled: every
motion in progress fails at once (a blocking move returns False), the stream
sends the measured position once so the driver holds where the arm is, and
until :meth:`Arm.resume` new motions fail at once and trajectories and camera
requests raise :class:`ArmAborted`, so work that ignores the cancel still
unwinds in moments without moving the arm. Reading joint states and frames
already received still works.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
import typing

import numpy as np
import numpy.typing as npt

from groundling.bus.codec import MessageError, decode, encode
from groundling.bus.commands import ArmEvent, CameraRequest, GripperCommand, JointTargets, Trajectory
from groundling.bus.descriptions import GRIPPER_KEY, GripperInfo
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus
from groundling.robot.kinematics import PANDA, ArmModel, IKError, forward, inverse, top_down
from groundling.robot.transforms import matrix_to_quaternion

Status = typing.Literal["running", "succeeded", "failed"]

# Folded back over its base: the Panda out of the shoulder camera's view of the table.
TUCKED = np.array([-2.6, 0.0, 0.0, -3.0, 0.0, 1.5, 0.785])


class Refusals(typing.NamedTuple):
    """The driver's refusals of one command key: how many, and the detail and kind (``stale``, ``future`` ...) of the last."""

    total: int = 0
    detail: str = ""
    kind: str = ""


class ArmTimeout(TimeoutError):
    """The arm did not report (or arrive) in time."""


class ArmAborted(RuntimeError):
    """The arm was aborted (its task cancelled) and takes no commands until resumed."""


class Motion:
    """One thing the arm is doing; poll :meth:`status` or :meth:`wait` for it."""

    def __init__(self, description: str, timeout: float) -> None:
        self.description = description
        self.deadline = time.monotonic() + timeout
        self.timeout = timeout
        self.reason = ""
        self._status: Status = "running"
        self._done = threading.Event()

    def status(self) -> Status:
        return self._status

    def finish(self, status: Status, reason: str = "") -> None:
        if self._status == "running":
            self._status, self.reason = status, reason
            self._done.set()

    def cancel(self, reason: str = "cancelled") -> None:
        self.finish("failed", reason)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the motion ends; True if it succeeded."""
        self._done.wait(timeout if timeout is not None else max(0.0, self.deadline - time.monotonic()) + 1.0)
        return self._status == "succeeded"

    def __repr__(self) -> str:
        return f"<Motion {self.description}: {self._status}{' (' + self.reason + ')' if self.reason else ''}>"


class _JointMotion(Motion):
    """Streams waypoints in turn, each until the arm is near it, the last until it has arrived."""

    def __init__(self, waypoints: np.ndarray, speed: float, tolerance: float, timeout: float, description: str) -> None:
        super().__init__(description, timeout)
        self.waypoints = waypoints
        self.index = 0
        self.speed = speed
        self.tolerance = tolerance

    def target(self) -> np.ndarray:
        return self.waypoints[self.index]

    def update(self, state: JointState) -> None:
        error = np.max(np.abs(state.position - self.target()))
        last = self.index == len(self.waypoints) - 1
        if not last and error < max(self.tolerance * 20, 0.02):
            self.index += 1
        elif last and error < self.tolerance and np.max(np.abs(state.velocity)) < 0.05:
            self.finish("succeeded")
        elif time.monotonic() > self.deadline:
            self.finish("failed", f"did not reach the target within {self.timeout:g}s (off by {error:.4f} rad)")


class _GripperMotion(Motion):
    """Done when the jaws have stopped moving for a moment."""

    def __init__(self, action: str, timeout: float) -> None:
        super().__init__(f"gripper {action}", timeout)
        self.action = action
        self.started = time.monotonic()
        self.still_since: float | None = None
        self.last_width: float | None = None

    def update(self, state: JointState) -> None:
        now = time.monotonic()
        moving = self.last_width is None or abs(state.gripper_width - self.last_width) > 2e-4
        self.last_width = state.gripper_width
        if moving or now - self.started < 0.1:
            self.still_since = None
        elif self.still_since is None:
            self.still_since = now
        elif now - self.still_since > 0.15:
            if self.action == "close" and not state.holding:
                self.finish("failed", f"closed on nothing (width {state.gripper_width * 1000:.1f} mm)")
            else:
                self.finish("succeeded")
        if now > self.deadline:
            self.finish("failed", f"the gripper did not settle within {self.timeout:g}s")


class Arm:
    """An arm on the bus. Use as a context manager or call :meth:`close`."""

    def __init__(self, bus: Bus, model: ArmModel = PANDA, *, stream_period: float = 0.05) -> None:
        self.bus = bus
        self.model = model
        self.stream_period = stream_period
        self._lock = threading.Condition()
        self._state: JointState | None = None
        self._state_at = 0.0
        self._frames: dict[str, RGBDFrame] = {}
        self.events: collections.deque[ArmEvent] = collections.deque(maxlen=200)
        self._motion: Motion | None = None
        self._gripper_motion: _GripperMotion | None = None
        self._closed = threading.Event()
        self._aborted = ""  # the reason while aborted
        self._send_lock = threading.Lock()  # orders the stream's targets against an abort's hold
        self._refusals: dict[str, Refusals] = {}  # per command key
        self._done: collections.deque[str] = collections.deque(maxlen=64)  # ids of the trajectories the driver finished
        self._gripper_info: GripperInfo | None = None
        bus.subscribe_messages("sensor/joint_state", JointState, self._on_state)
        bus.subscribe_messages("sensor/camera/*/rgbd", RGBDFrame, self._on_frame)
        bus.subscribe_messages("event/arm", ArmEvent, self._on_event)
        self._targets = bus.publisher("cmd/joint_targets")
        self._streamer = threading.Thread(target=self._stream, name="groundling-arm-stream", daemon=True)
        self._streamer.start()

    # -- incoming ----------------------------------------------------------------

    def _on_state(self, _key: str, state: JointState) -> None:
        with self._lock:
            self._state, self._state_at = state, time.monotonic()
            motion, gripper = self._motion, self._gripper_motion
            self._lock.notify_all()
        if isinstance(motion, _JointMotion) and motion.status() == "running":
            motion.update(state)
        if gripper is not None and gripper.status() == "running":
            gripper.update(state)

    def _on_event(self, _key: str, event: ArmEvent) -> None:
        """Keep the driver's events; a refused gripper command ends its motion now, not at its timeout."""
        self.events.append(event)
        if event.kind == "trajectory_done":
            with self._lock:
                self._done.append(event.detail)
            return
        if event.kind != "refused":
            return
        key = str(event.data.get("key", ""))
        with self._lock:
            total = self._refusals.get(key, Refusals()).total
            self._refusals[key] = Refusals(total + 1, event.detail, str(event.data.get("kind", "")))
        if key != "cmd/gripper":
            return
        with self._lock:
            gripper = self._gripper_motion
        if gripper is not None and gripper.status() == "running":
            gripper.finish("failed", f"the arm refused the command: {event.detail}")

    def _on_frame(self, _key: str, frame: RGBDFrame) -> None:
        with self._lock:
            self._frames[frame.camera] = frame
            self._lock.notify_all()

    # -- state -------------------------------------------------------------------

    def state(self, timeout: float = 10.0, newer_than: float | None = None) -> JointState:
        """The latest joint state (waiting for the first, or for one received after ``newer_than``)."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._state is None or (newer_than is not None and self._state_at <= newer_than):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise ArmTimeout(f"no joint state on {self.bus.key('sensor/joint_state')} within {timeout:g}s (is 'groundling arm' running?)")
                self._lock.wait(remaining)
            return self._state

    def refused(self, key: str) -> Refusals:
        """How many commands on ``key`` (``cmd/trajectory``, say) the driver has refused, and why it refused the last.

        A caller waiting for an open-loop trajectory compares the count before
        and after sending: a refused one never moves the arm, so there is
        nothing to wait for (and one refused as ``stale``, delivered late on a
        loaded machine, may be sent again with a fresh stamp).
        """
        with self._lock:
            return self._refusals.get(key, Refusals())

    def trajectory_done(self, trajectory_id: str) -> bool:
        """Whether the driver has reported the trajectory sent with ``trajectory_id`` done (its ``trajectory_done`` event).

        The driver starts a trajectory on its own clock when it receives it,
        so a caller that waits for one needs to know it ran, not only that
        enough robot time has passed (on a loaded machine, or with a
        simulation running faster than real time, the message can arrive
        late). Give each trajectory its own id.
        """
        with self._lock:
            return trajectory_id in self._done

    def gripper(self, timeout: float = 5.0) -> GripperInfo:
        """The gripper's stroke, force and geometry, as the arm describes it (asked once, then kept).

        Raises :class:`ArmTimeout` when no arm answers and ``ValueError`` when
        the answer is unreadable. (The grasp point's place on the arm is the
        kinematic model's business: :attr:`model` ``.tool``.)
        """
        if self._gripper_info is not None:
            return self._gripper_info
        replies = self.bus.query(GRIPPER_KEY, timeout=timeout, wait_for_answer=timeout)
        if not replies:
            raise ArmTimeout(f"the arm did not describe its gripper in {timeout:g} s (no answer on {GRIPPER_KEY})")
        try:
            info = decode(replies[0][1], GripperInfo)
        except MessageError as exc:
            raise ValueError(f"the arm's gripper description is unreadable: {exc}") from None
        self._gripper_info = info
        return info

    def joints(self) -> np.ndarray:
        return self.state().position.copy()

    def pose(self) -> np.ndarray:
        """The gripper's grasp frame in the base frame (4x4), from the joint states and our model."""
        return forward(self.model, self.joints())

    # -- closed-loop streaming -------------------------------------------------------

    def _stream(self) -> None:
        while not self._closed.wait(self.stream_period):
            with self._lock:
                motion = self._motion
            if isinstance(motion, _JointMotion) and motion.status() == "running":
                if time.monotonic() > motion.deadline:
                    motion.finish("failed", f"did not reach the target within {motion.timeout:g}s")
                    continue
                with self._send_lock:  # never after an abort's hold: a stale target would move the arm on
                    if motion.status() == "running" and not self._aborted:
                        self._targets.put(encode(JointTargets(time.time(), motion.target(), motion.speed)))

    def _start(self, motion: Motion) -> Motion:
        with self._lock:
            aborted = self._aborted
            if not aborted:
                previous, self._motion = self._motion, motion
        if aborted:
            motion.cancel(f"the arm is stopped: {aborted}")
            return motion
        if previous is not None:
            previous.cancel("superseded by a new motion")
        return motion

    # -- aborting a task --------------------------------------------------------------

    @property
    def aborted(self) -> str:
        """The reason the arm was aborted, or '' when it takes commands."""
        with self._lock:
            return self._aborted

    def abort(self, reason: str = "the task was cancelled") -> None:
        """Stop now: end every motion (it fails at once), hold where the arm is, refuse commands until :meth:`resume`."""
        reason = reason or "aborted"
        with self._lock:
            self._aborted = reason
            motion, self._motion = self._motion, None
            gripper, self._gripper_motion = self._gripper_motion, None
            state = self._state
            self._lock.notify_all()
        for ended in (motion, gripper):
            if ended is not None:
                ended.cancel(f"aborted: {reason}")
        if state is not None:  # the measured position as the target: the driver holds there (its dead-man takes over after)
            with self._send_lock:
                self._targets.put(encode(JointTargets(time.time(), np.array(state.position, dtype=float))))

    def resume(self) -> None:
        """Take commands again after :meth:`abort` (the next task)."""
        with self._lock:
            self._aborted = ""

    def _refuse_if_aborted(self, what: str) -> None:
        reason = self.aborted
        if reason:
            raise ArmAborted(f"{what} refused: the arm is stopped ({reason})")

    # -- motions (non-blocking) ---------------------------------------------------------

    def start_joint_move(self, q: npt.ArrayLike, *, speed: float = 0.5, tolerance: float = 0.002, timeout: float = 20.0) -> Motion:
        """Move to joint positions ``q`` (rad), streaming targets until the arm is there."""
        target = np.asarray(q, dtype=float)
        if target.shape != (self.model.dof,):
            raise ValueError(f"expected {self.model.dof} joint positions, got {target.shape}")
        if not self.model.within_limits(target):
            raise ValueError("joint target outside the joint limits")
        return self._start(_JointMotion(target[None, :], speed, tolerance, timeout, "joint move"))

    def start_pose_move(self, position: npt.ArrayLike, orientation: npt.ArrayLike | None = None, *, speed: float = 0.5, timeout: float = 20.0) -> Motion:
        """Move the grasp frame to ``position`` (m) and ``orientation`` (quaternion x, y, z, w; default straight down)."""
        q = self.solve(position, orientation)
        return self._start(_JointMotion(q[None, :], speed, 0.002, timeout, f"move to {np.round(np.asarray(position, dtype=float), 3).tolist()}"))

    def start_linear(
        self, position: npt.ArrayLike, orientation: npt.ArrayLike | None = None, *, step: float = 0.01, speed: float = 0.3, timeout: float = 20.0
    ) -> Motion:
        """Move the grasp frame along a straight line to the pose (for approach and retreat)."""
        start = self.pose()
        goal = np.asarray(position, dtype=float)
        count = max(2, int(np.ceil(np.linalg.norm(goal - start[:3, 3]) / step)) + 1)
        seed = self.joints()
        waypoints = []
        for point in np.linspace(start[:3, 3], goal, count)[1:]:
            seed = self.solve(point, orientation, seed)
            waypoints.append(seed)
        return self._start(_JointMotion(np.array(waypoints), speed, 0.002, timeout, f"line to {np.round(goal, 3).tolist()}"))

    def solve(self, position: npt.ArrayLike, orientation: npt.ArrayLike | None = None, seed: np.ndarray | None = None) -> np.ndarray:
        """Inverse kinematics from the current joints; raises :class:`IKError` when unreachable."""
        quaternion = top_down(0.0) if orientation is None else np.asarray(orientation, dtype=float)
        return inverse(self.model, np.asarray(position, dtype=float), quaternion, self.joints() if seed is None else seed)

    def start_gripper(self, action: str, width: float | None = None, *, force: float = 40.0, timeout: float = 5.0) -> Motion:
        """Open, close (until it meets something) or go to ``width`` metres."""
        motion = _GripperMotion(action, timeout)
        with self._lock:
            aborted = self._aborted
            if not aborted:
                previous, self._gripper_motion = self._gripper_motion, motion
        if aborted:  # the jaws keep what they hold
            motion.cancel(f"the arm is stopped: {aborted}")
            return motion
        if previous is not None:
            previous.cancel("superseded")
        with self._send_lock:  # an abort between the check above and here wins: the command is not sent
            if self._aborted:
                motion.cancel(f"the arm is stopped: {self._aborted}")
                return motion
            self.bus.put("cmd/gripper", encode(GripperCommand(time.time(), action, width, force)))
        return motion

    def stop(self) -> None:
        """End the current motion where the arm is now."""
        with self._lock:
            motion, self._motion = self._motion, None
        if motion is not None:
            motion.cancel("stopped")
        with contextlib.suppress(ArmTimeout):  # no joint state yet: there is no motion to stop either
            self._targets.put(encode(JointTargets(time.time(), self.joints())))

    # -- blocking conveniences --------------------------------------------------------

    def move_joints(self, q: npt.ArrayLike, **kwargs: typing.Any) -> bool:
        return self.start_joint_move(q, **kwargs).wait()

    def move_pose(self, position: npt.ArrayLike, orientation: npt.ArrayLike | None = None, **kwargs: typing.Any) -> bool:
        return self.start_pose_move(position, orientation, **kwargs).wait()

    def home(self, **kwargs: typing.Any) -> bool:
        return self.move_joints(self.model.rest, **kwargs)

    def tuck(self, **kwargs: typing.Any) -> bool:
        """Fold out of the shoulder camera's view, so the table can be seen whole."""
        return self.move_joints(TUCKED, **kwargs)

    def approach(self, position: npt.ArrayLike, yaw: float = 0.0, distance: float = 0.10, **kwargs: typing.Any) -> bool:
        """Go to ``distance`` above the top-down grasp pose, then straight down to it."""
        orientation = top_down(yaw)
        above = np.asarray(position, dtype=float) + [0.0, 0.0, distance]
        return self.move_pose(above, orientation, **kwargs) and self.start_linear(position, orientation).wait()

    def retreat(self, distance: float = 0.10) -> bool:
        """Back away along the gripper's axis by ``distance`` metres."""
        pose = self.pose()
        return self.start_linear(pose[:3, 3] - pose[:3, 2] * distance, matrix_to_quaternion(pose[:3, :3])).wait()

    def open_gripper(self, **kwargs: typing.Any) -> bool:
        return self.start_gripper("open", **kwargs).wait()

    def close_gripper(self, **kwargs: typing.Any) -> bool:
        """Close; True when the jaws hold something."""
        return self.start_gripper("close", **kwargs).wait()

    def hold(self, position: npt.ArrayLike | None = None, *, speed: float = 1.0) -> None:
        """Send one joint target: hold at ``position`` (default: where the arm is), ``speed`` the driver's speed scale (0, 1].

        Ends the current motion. The driver keeps the speed scale of the last
        target it was sent, and a streamed move leaves it at that move's
        speed, so a caller about to send a timed trajectory holds at speed 1
        first: the trajectory then runs as it was timed. Raises
        :class:`ArmAborted` while aborted (the abort's own hold stands).
        """
        self._refuse_if_aborted("a joint target")
        q = self.joints() if position is None else np.asarray(position, dtype=float)
        if q.shape != (self.model.dof,):
            raise ValueError(f"expected {self.model.dof} joint positions, got {q.shape}")
        with self._lock:
            motion, self._motion = self._motion, None
        if motion is not None:
            motion.cancel("superseded by a hold")
        with self._send_lock:
            if self._aborted:
                raise ArmAborted(f"a joint target refused: the arm is stopped ({self._aborted})")
            self._targets.put(encode(JointTargets(time.time(), q, speed)))

    def send_trajectory(self, times: npt.ArrayLike, positions: npt.ArrayLike, trajectory_id: str = "") -> None:
        """Open loop: the driver runs the timed waypoints on its own clock."""
        self._refuse_if_aborted("a trajectory")
        with self._lock:
            motion, self._motion = self._motion, None
        if motion is not None:
            motion.cancel("superseded by a trajectory")
        self.bus.put("cmd/trajectory", encode(Trajectory(time.time(), np.asarray(times, float), np.asarray(positions, float), trajectory_id)))

    # -- cameras -------------------------------------------------------------------

    def frame(self, camera: str = "shoulder", *, not_before: float | None = None, timeout: float = 10.0) -> RGBDFrame:
        """The latest frame of ``camera``, optionally one taken at or after ``not_before`` (robot clock).

        A frame stamped at the same instant as a joint state shows the world in
        that state, so "at or after" is what waiting for a fresh view needs.
        """
        deadline = time.monotonic() + timeout
        with self._lock:
            while camera not in self._frames or (not_before is not None and self._frames[camera].stamp < not_before):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise ArmTimeout(f"no {camera} frame within {timeout:g}s")
                self._lock.wait(remaining)
            return self._frames[camera]

    def request_frame(self, camera: str = "palm", *, width: int = 0, height: int = 0, timeout: float = 10.0) -> RGBDFrame:
        """Ask for one frame now and wait for it (the palm camera sends only on request)."""
        self._refuse_if_aborted(f"a {camera} frame")
        stamp = self.state().stamp
        self.bus.put("cmd/camera", encode(CameraRequest(camera, 0.0, width, height)))
        return self.frame(camera, not_before=stamp, timeout=timeout)

    def close(self) -> None:
        self._closed.set()
        self._streamer.join(1.0)

    def __enter__(self) -> Arm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


SHARED_KEY = "arm.client"


def shared_arm(runtime: typing.Any) -> Arm:
    """The runtime's one Arm client, made on first use.

    Every plugin that reads the cameras or moves the arm goes through this one
    client, so an abort from any behaviour stops every motion in progress and
    the driver sees one learner, not one per plugin.
    """
    return typing.cast(Arm, runtime.shared(SHARED_KEY, lambda: Arm(runtime.bus)))


__all__ = ["SHARED_KEY", "Arm", "ArmAborted", "ArmTimeout", "IKError", "Motion", "Refusals", "shared_arm"]
