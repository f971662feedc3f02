"""The simulated arm driver in this process (a thread, pybullet DIRECT) with a client bus that watches it.

The driver's own tests need to reach inside it (the renderer's pid to kill
it, its status counters) while still talking to it only over zenoh, as a
learner would: commands go out as raw bytes on a client bus, and what comes
back (joint states, frames, ``event/arm``) is recorded here.
"""

from __future__ import annotations

import threading
import time
import typing
import uuid

from conftest import bus_pair

from groundling.bus.commands import ArmEvent
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus
from groundling.plugins.actuators.simarm.driver import ArmStatus, Driver
from groundling.plugins.actuators.simarm.settings import ArmSettings


class DriverRig:
    """Start with ``with DriverRig(settings) as rig:``; ``rig.send(key, payload)`` publishes raw bytes."""

    def __init__(self, settings: ArmSettings) -> None:
        self.settings = settings
        self.robot = f"drv-{uuid.uuid4().hex[:8]}"
        self.events: list[ArmEvent] = []
        self.states: list[JointState] = []
        self.frames: list[RGBDFrame] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.failure: BaseException | None = None

    def __enter__(self) -> DriverRig:
        server, client = bus_pair()
        self.driver_bus = Bus(server, self.robot).open()
        self.bus = Bus(client, self.robot).open()
        self.bus.subscribe_messages("event/arm", ArmEvent, lambda _k, e: self._add(self.events, e))
        self.bus.subscribe_messages("sensor/joint_state", JointState, lambda _k, s: self._add(self.states, s))
        self.bus.subscribe_messages("sensor/camera/*/rgbd", RGBDFrame, lambda _k, f: self._add(self.frames, f))
        self.driver = Driver(self.driver_bus, self.settings)
        self._thread = threading.Thread(target=self._run, name="simarm-driver", daemon=True)
        self._thread.start()
        if not self.driver.ready.wait(60):
            self.__exit__(None, None, None)
            raise RuntimeError("the driver did not start in 60 s")
        self.wait_for(lambda: len(self.states) >= 5, 30, "joint states from the driver")
        return self

    def _run(self) -> None:
        try:
            self.driver.run()
        except BaseException as exc:  # recorded, and asserted on by the tests
            self.failure = exc

    def _add(self, into: list[typing.Any], item: typing.Any) -> None:
        with self._lock:
            into.append(item)

    def __exit__(self, *exc: object) -> None:
        self.driver.stop.set()
        if self._thread is not None:
            self._thread.join(30)
        self.bus.close()
        self.driver_bus.close()

    # -- use -------------------------------------------------------------------

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive() and self.failure is None

    def send(self, key: str, payload: bytes) -> None:
        self.bus.put(key, payload)

    def status(self) -> ArmStatus:
        return self.driver.status()

    def snapshot(self) -> tuple[list[ArmEvent], list[JointState], list[RGBDFrame]]:
        with self._lock:
            return list(self.events), list(self.states), list(self.frames)

    def wait_for(self, condition: typing.Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"no {what} within {timeout:g} s")
            time.sleep(0.01)

    def event(self, predicate: typing.Callable[[ArmEvent], bool], timeout: float = 10.0, what: str = "event", since: int = 0) -> ArmEvent:
        """The first event from the ``since``-th received on (already here or still to come) that satisfies ``predicate``."""
        found: list[ArmEvent] = []

        def seen() -> bool:
            found[:] = [e for e in self.snapshot()[0][since:] if predicate(e)]
            return bool(found)

        self.wait_for(seen, timeout, what)
        return found[0]

    def more_states(self, count: int = 20, timeout: float = 10.0) -> list[JointState]:
        """Wait for ``count`` joint states after now; returns them."""
        start = len(self.snapshot()[1])
        self.wait_for(lambda: len(self.snapshot()[1]) >= start + count, timeout, f"{count} more joint states")
        return self.snapshot()[1][start:]
