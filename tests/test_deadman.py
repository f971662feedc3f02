"""The dead-man measured: when the joint-target stream stops, the arm holds within deadman_s of the last receipt.

``groundling arm`` runs in real time in its own process (a SimSession); this
test streams joint targets to it over the bus and stops. The time from the
receipt of the last target to the hold is the driver's own figure
(``since_last_s`` in its ``deadman`` event), checked against ``deadman_s``
plus a few physics steps and printed; the learner's view (its last send to
the arrival of the first ``holding`` joint state) is printed alongside,
under a generous bound.
"""

from __future__ import annotations

import threading
import time
import typing

import numpy as np
import pytest

from groundling.bus.codec import encode
from groundling.bus.commands import JointTargets
from groundling.bus.sensors import JointState
from groundling.plugins.actuators.simarm.session import SimSession
from groundling.plugins.actuators.simarm.settings import ArmSettings
from groundling.robot.kinematics import PANDA

pytestmark = pytest.mark.slow

STEPS_MARGIN = 10  # physics steps of slack on a loaded 2-core machine (10 x 1/240 s ~ 42 ms)


class States:
    """Joint states as they arrive, with their arrival times (time.monotonic)."""

    def __init__(self) -> None:
        self.items: list[tuple[float, JointState]] = []
        self._lock = threading.Lock()

    def add(self, _key: str, state: JointState) -> None:
        with self._lock:
            self.items.append((time.monotonic(), state))

    def snapshot(self) -> list[tuple[float, JointState]]:
        with self._lock:
            return list(self.items)


def _wait(condition: typing.Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        time.sleep(0.01)


def test_the_dead_man_holds_within_deadman_s_of_the_last_target_and_the_arm_comes_to_rest():
    settings = ArmSettings()  # the defaults: deadman_s 0.45, physics 240 Hz
    far = PANDA.rest + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    states = States()
    with SimSession(settings={"realtime": True}) as sim:
        sim.bus.subscribe_messages("sensor/joint_state", JointState, states.add)
        _wait(lambda: len(states.snapshot()) > 10, 30, "joint states")
        publisher = sim.bus.publisher("cmd/joint_targets")
        for _ in range(20):  # one second of a 50 ms stream toward a far target, slowly, then silence
            publisher.put(encode(JointTargets(time.time(), far, 0.2)))
            last_sent = time.monotonic()
            time.sleep(0.05)
        _wait(lambda: any(e.kind == "deadman" for e in sim.arm.events), 5, "deadman event")
        event = next(e for e in sim.arm.events if e.kind == "deadman")
        _wait(lambda: states.snapshot()[-1][0] > last_sent + 1.5, 10, "a second of joint states after the hold")
        arrived = states.snapshot()
        streaming = [s for t, s in arrived if s.mode == "streaming"]
        assert streaming and np.max(np.abs(streaming[-1].velocity)) > 0.1  # it was moving when the stream stopped
        seen_at, holding = next((t, s) for t, s in arrived if s.mode == "holding" and s.stamp > streaming[-1].stamp)
        since = float(event.data["since_last_s"])
        bound = settings.deadman_s + STEPS_MARGIN / settings.physics_hz
        print(
            f"dead-man: held {since * 1000:.1f} ms after the last target's receipt (driver's figure; deadman_s "
            f"{settings.deadman_s * 1000:.0f} ms, bound {bound * 1000:.1f} ms); the learner saw 'holding' "
            f"{(seen_at - last_sent) * 1000:.1f} ms after its last send"
        )
        assert settings.deadman_s < since <= bound
        assert seen_at - last_sent < 1.0  # a generous bound on the learner's view: transport and scheduling included
        # states stamped half a second (sim time) after the hold: under load the simulation runs
        # slower than the wall clock, so wait for them by their stamps rather than by arrival time
        _wait(lambda: states.snapshot()[-1][1].stamp > holding.stamp + 0.6, 20, "half a second of states after the hold")
        rest = [s for _, s in states.snapshot() if s.stamp > holding.stamp + 0.5]
        assert rest and all(s.mode == "holding" for s in rest)
        velocity = max(float(np.max(np.abs(s.velocity))) for s in rest)
        drift = float(np.max(np.abs(rest[-1].position - rest[0].position)))
        print(f"after the hold: largest joint speed {velocity:.4f} rad/s, drift {drift * 1000:.3f} mrad")
        assert velocity < 0.02 and drift < 1e-3
        assert abs(rest[-1].position[0] - far[0]) > 0.3  # it stopped short of the old target
