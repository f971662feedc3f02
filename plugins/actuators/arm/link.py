"""The learner's watch on its link to the arm: an outage is reported on the bus, not just suffered.

A driver streams joint states at >= 100 Hz, so their silence is the surest sign
that the link (or the driver) is gone: the driver's dead-man holds the arm
within half a second of losing the command stream, but the learner must know
too, so a task can say why it stalled and so people watching ``event/**`` see
the outage as it happens. :class:`LinkMonitor` watches the arrival of joint
states on the learner's side and publishes a :class:`LinkEvent` on
``event/learner/link`` when they stop for ``lost_after_s`` ("lost") and when
they come back ("restored", with how long the silence lasted). Before the
first joint state nothing is reported: a learner started before its arm is not
an outage.

The module holds :class:`LinkEvent`, :data:`LINK_EVENT_KEY` and :class:`LinkMonitor`.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
import typing

from groundling.bus.codec import encode, message

log = logging.getLogger("groundling.arm.link")

LINK_EVENT_KEY = "event/learner/link"
STATE_KEY = "sensor/joint_state"
LINK_STATES = ("lost", "restored")


@message("link_event", schema=1)
@dataclasses.dataclass
class LinkEvent:
    """The learner lost (or got back) the arm's joint-state stream; ``silence_s`` is how long it was quiet."""

    stamp: float
    state: str
    silence_s: float
    detail: str = ""

    def __post_init__(self) -> None:
        if self.state not in LINK_STATES:
            raise ValueError(f"state must be one of {', '.join(LINK_STATES)}, not {self.state!r}")


class LinkMonitor:
    """Watches ``sensor/joint_state`` arrivals; publishes lost / restored. Close it with the runtime."""

    def __init__(self, bus: typing.Any, lost_after_s: float = 0.25, check_period_s: float = 0.02) -> None:
        if lost_after_s <= 0 or check_period_s <= 0:
            raise ValueError("lost_after_s and check_period_s must be > 0")
        self.bus = bus
        self.lost_after_s = lost_after_s
        self.check_period_s = check_period_s
        self.lost = False
        self.outages = 0
        self._last_at: float | None = None
        self._lock = threading.Lock()
        self._closed = threading.Event()
        # raw bytes: arrival is what counts here, and the Arm client already decodes each state
        bus.subscribe(STATE_KEY, self._on_state)
        self._thread = threading.Thread(target=self._watch, name="groundling-arm-link", daemon=True)
        self._thread.start()

    def _on_state(self, _key: str, _payload: bytes) -> None:
        now = time.monotonic()
        with self._lock:
            previous, self._last_at = self._last_at, now
            was_lost, self.lost = self.lost, False
        silence = now - previous if was_lost and previous is not None else 0.0
        if was_lost:
            self._report("restored", silence, f"joint states back after {silence:.2f} s")

    def _watch(self) -> None:
        while not self._closed.wait(self.check_period_s):
            now = time.monotonic()
            with self._lock:
                if self._last_at is None or self.lost or now - self._last_at <= self.lost_after_s:
                    continue
                self.lost = True
                self.outages += 1
                silence = now - self._last_at
            self._report("lost", silence, f"no joint state for {silence:.2f} s: link to the arm lost")

    def _report(self, state: str, silence: float, detail: str) -> None:
        (log.warning if state == "lost" else log.info)("%s", detail)
        try:
            self.bus.put(LINK_EVENT_KEY, encode(LinkEvent(time.time(), state, round(silence, 4), detail)))
        except Exception as exc:  # a closed session must not kill the watcher
            log.debug("could not publish the link event: %s", exc)

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)
