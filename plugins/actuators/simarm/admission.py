"""What a command must pass before the arm driver acts on it: decoding, field checks, freshness, and refusals.

The driver listens on the network, so any peer that reaches it can send it
bytes. Everything the physics loop is handed has first been decoded here,
checked field by field (types, ranges, finiteness, array shapes, the number
of joints) and checked for freshness; anything else becomes a
:class:`Refusal`: one line naming the key and the field, published by the
driver as an ``event/arm`` of kind ``"refused"``. The checks here repeat the
codec's own (with its limits, from :mod:`groundling.bus.commands`) on purpose:
what the driver uses it checks itself, whatever a codec of another build let
through, and it adds what only the driver knows (seven joints, its cameras).

Freshness. A learner stamps its commands with ``time.time()`` of its own
machine, whose clock may be offset from the arm's by any amount. For every
stamped command the driver records the apparent one-way delay ``d = receipt
time.time() - stamp``; its minimum over the last ``clock_samples`` commands
estimates the clock offset plus the smallest network delay (as NTP's clock
filter does: queueing only ever adds delay, so the least delayed sample is
the truest). A command whose delay exceeds that minimum by more than
``max_staleness_s`` (0.25 s, five 50 ms stream periods, by default) is
refused as ``"stale"``: it waited somewhere (a buffered backlog after a
network partition, a replay of old traffic) and the world it was meant for
has moved on. One whose delay is *below* the minimum by more than that is
refused as ``"future"`` (its clock jumped ahead, or the stamp is forged); its
sample is still recorded, so a sender whose clock really stepped is followed
again from its next command (so is a sender whose very first commands were
all delayed: the first prompt one looks early, is refused, and corrects the
estimate). A command whose stamp is not newer than the last
accepted one of its kind is refused as ``"replayed"``, so no command is ever
applied twice.

The samples window is a count, not a time span, so it survives a long
silence: after a partition the pre-partition samples still stand, and the
backlog delivered on reconnect is refused as stale. The price: a sender whose
clock steps *back* by more than the staleness is refused until its own
refused commands have filled the window (``clock_samples`` commands, 5 s of a
20 Hz stream), and then as replayed until its clock passes the last accepted
stamp. Freshness is not authentication: a peer that may publish ``cmd/**``
can always command or refuse-flood the arm; keeping such peers out is zenoh
access control's job (docs/security.md). What is bounded here is the cost:
refusal events are rate-limited (:class:`EventBudget`), the rest counted.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import numbers
import threading
import time
import typing

import numpy as np

from groundling.bus.codec import MessageError
from groundling.bus.commands import (
    CAMERA_HEIGHT,
    CAMERA_WIDTH,
    GRIPPER_ACTIONS,
    MAX_CAMERA_HZ,
    MAX_GRIPPER_FORCE,
    MAX_GRIPPER_WIDTH,
    MAX_NAME,
    MAX_TRAJECTORY_S,
    MAX_WAYPOINTS,
    CameraRequest,
    GripperCommand,
    JointTargets,
    Trajectory,
)


class BadField(ValueError):
    """A decoded command with a field the driver will not use; ``kind`` groups refusals for counting."""

    def __init__(self, field: str, reason: str, kind: str = "invalid") -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason
        self.kind = kind


@dataclasses.dataclass(frozen=True)
class Refusal:
    """Why one command was not applied: the key it came on, the field at fault (or ""), the reason."""

    key: str
    field: str
    reason: str
    kind: str

    @property
    def detail(self) -> str:
        """One line: ``cmd/gripper: GripperCommand.force: expected a number, got str``."""
        return f"{self.key}: {self.field}: {self.reason}" if self.field else f"{self.key}: {self.reason}"

    @property
    def data(self) -> dict[str, str]:
        return {"key": self.key, "field": self.field, "reason": self.reason, "kind": self.kind}

    @classmethod
    def from_error(cls, key: str, exc: Exception, message_type: type | None = None) -> Refusal:
        """A refusal from a codec :class:`MessageError`, a :class:`BadField` or any other exception."""
        if isinstance(exc, BadField):
            return cls(key, exc.field, _one_line(exc.reason), exc.kind)
        if isinstance(exc, MessageError):
            field = str(getattr(exc, "field", None) or "")
            if field and "." not in field and message_type is not None:
                field = f"{message_type.__name__}.{field}"
            reason = _strip_prefix(str(exc), f"{exc.kind}: ")
            if field and reason.startswith(field):  # "T.f: why" -> "why"; "T.f[3]: why" -> "[3]: why"
                reason = _strip_prefix(reason[len(field) :], ": ")
            return cls(key, field, _one_line(reason), exc.kind)
        return cls(key, "", _one_line(f"{type(exc).__name__}: {exc}"), "error")


def _strip_prefix(text: str, prefix: str) -> str:
    return text[len(prefix) :] if prefix and text.startswith(prefix) else text


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


# -- field checks ---------------------------------------------------------------


def _type_name(value: object) -> str:
    return "null" if value is None else type(value).__name__


def real(value: object, field: str, low: float = -math.inf, high: float = math.inf, *, open_low: bool = False) -> float:
    """A finite number (not a bool, not a string) in [low, high] (or (low, high] with ``open_low``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise BadField(field, f"expected a number, got {_type_name(value)}")
    number = float(value)
    if not math.isfinite(number):
        raise BadField(field, f"expected a finite number, got {number!r}")
    if number < low or number > high or (open_low and number == low):
        left = "(" if open_low else "["
        raise BadField(field, f"{number!r} is out of range {left}{low:g}, {high:g}]")
    return number


def integer(value: object, field: str, low: int, high: int) -> int:
    """An int (not a bool, not a float such as 640.5) in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise BadField(field, f"expected an integer, got {_type_name(value)}")
    if not low <= int(value) <= high:
        raise BadField(field, f"{int(value)} is out of range [{low}, {high}]")
    return int(value)


def text(value: object, field: str, limit: int) -> str:
    if not isinstance(value, str):
        raise BadField(field, f"expected a string, got {_type_name(value)}")
    if len(value) > limit:
        raise BadField(field, f"longer than {limit} characters")
    return value


def array(value: object, field: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A numeric array of this shape (None: any length) with only finite values."""
    if not isinstance(value, np.ndarray):
        raise BadField(field, f"expected an array, got {_type_name(value)}")
    if value.dtype.kind not in "fiu":
        raise BadField(field, f"expected numbers, got dtype {value.dtype}")
    if value.ndim != len(shape) or any(want is not None and got != want for got, want in zip(value.shape, shape)):
        expected = "x".join("k" if n is None else str(n) for n in shape)
        raise BadField(field, f"expected shape {expected}, got {'x'.join(map(str, value.shape)) or 'scalar'}", kind="wrong-size")
    if not np.all(np.isfinite(value)):
        raise BadField(field, "holds NaN or infinite values")
    return value


def check_joint_targets(msg: JointTargets, joints: int) -> None:
    real(msg.stamp, "JointTargets.stamp")
    array(msg.position, "JointTargets.position", (joints,))
    real(msg.speed, "JointTargets.speed", 0.0, 1.0, open_low=True)


def check_trajectory(msg: Trajectory, joints: int) -> None:
    real(msg.stamp, "Trajectory.stamp")
    times = array(msg.times, "Trajectory.times", (None,))
    if not 1 <= len(times) <= MAX_WAYPOINTS:
        raise BadField("Trajectory.times", f"expected 1 to {MAX_WAYPOINTS} waypoints, got {len(times)}", kind="wrong-size")
    array(msg.positions, "Trajectory.positions", (len(times), joints))
    if times[0] < 0 or np.any(np.diff(times) <= 0):
        raise BadField("Trajectory.times", "must start at >= 0 and strictly increase")
    if times[-1] > MAX_TRAJECTORY_S:
        raise BadField("Trajectory.times", f"last waypoint at {float(times[-1]):g} s is beyond {MAX_TRAJECTORY_S:g} s")
    text(msg.id, "Trajectory.id", MAX_NAME)


def check_gripper(msg: GripperCommand) -> None:
    real(msg.stamp, "GripperCommand.stamp")
    if not isinstance(msg.action, str) or msg.action not in GRIPPER_ACTIONS:
        raise BadField("GripperCommand.action", f"expected one of {', '.join(GRIPPER_ACTIONS)}, got {_one_line(repr(msg.action), 40)}")
    if msg.width is not None or msg.action == "width":
        real(msg.width, "GripperCommand.width", 0.0, MAX_GRIPPER_WIDTH)
    real(msg.force, "GripperCommand.force", 0.0, MAX_GRIPPER_FORCE)


def check_camera(msg: CameraRequest, cameras: typing.Collection[str]) -> None:
    if not isinstance(msg.camera, str) or msg.camera not in cameras:
        raise BadField("CameraRequest.camera", f"no camera {_one_line(repr(msg.camera), 40)}; cameras: {', '.join(cameras)}", kind="unknown-camera")
    real(msg.rate_hz, "CameraRequest.rate_hz", 0.0, MAX_CAMERA_HZ)
    for name, (low, high) in (("width", CAMERA_WIDTH), ("height", CAMERA_HEIGHT)):
        value = integer(getattr(msg, name), f"CameraRequest.{name}", 0, high)
        if 0 < value < low:
            raise BadField(f"CameraRequest.{name}", f"{value} is out of range [{low}, {high}] (0 keeps the current size)")


# -- freshness ------------------------------------------------------------------


class Freshness:
    """Refuses stale, future-dated and replayed commands (see the module docstring for the rule)."""

    def __init__(self, max_staleness_s: float = 0.25, samples: int = 100) -> None:
        self.max_staleness_s = max_staleness_s
        self._delays: collections.deque[float] = collections.deque(maxlen=samples)
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()

    @property
    def offset(self) -> float | None:
        """The least apparent delay (receipt - stamp) over the window: the sender's offset plus the network's floor."""
        with self._lock:
            return min(self._delays) if self._delays else None

    def check(self, kind: str, stamp: float, received: float) -> tuple[str, str] | None:
        """None to accept (and remember ``stamp`` as the last of ``kind``), else (refusal kind, reason)."""
        delay = received - stamp
        with self._lock:
            floor = min(self._delays) if self._delays else delay
            self._delays.append(delay)
            if delay - floor > self.max_staleness_s:
                return "stale", f"stamp is {delay - floor:.3f} s older than the sender's freshest allows (max {self.max_staleness_s:g} s)"
            if floor - delay > self.max_staleness_s:
                return "future", f"stamp is {floor - delay:.3f} s ahead of the sender's clock as estimated (max {self.max_staleness_s:g} s)"
            last = self._last.get(kind)
            if last is not None and stamp <= last:
                return "replayed", f"stamp {stamp!r} is not newer than the last accepted {last!r}"
            self._last[kind] = stamp
            return None


# -- rate limiting --------------------------------------------------------------


class EventBudget:
    """A token bucket: at most ``rate`` events a second (bursts of ``rate``); the rest are counted, not sent."""

    def __init__(self, rate: float = 10.0, clock: typing.Callable[[], float] = time.monotonic) -> None:
        self.rate = rate
        self.clock = clock
        self._tokens = rate
        self._at = clock()
        self.suppressed = 0  # in all
        self._since_sent = 0  # since the last event that went out
        self._lock = threading.Lock()

    def take(self) -> int | None:
        """None when this event must be suppressed; else how many were suppressed since the last one sent."""
        with self._lock:
            now = self.clock()
            self._tokens = min(self.rate, self._tokens + (now - self._at) * self.rate)
            self._at = now
            if self._tokens < 1.0:
                self.suppressed += 1
                self._since_sent += 1
                return None
            self._tokens -= 1.0
            skipped, self._since_sent = self._since_sent, 0
            return skipped
