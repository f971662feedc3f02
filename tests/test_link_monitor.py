"""The learner reports a lost link to the arm on event/learner/link, and its return."""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np
from conftest import bus_pair

from groundling.bus.codec import decode, encode
from groundling.bus.sensors import JointState
from groundling.bus.session import Bus
from groundling.plugins.actuators.arm.link import LINK_EVENT_KEY, LinkEvent, LinkMonitor


def _state(stamp: float) -> bytes:
    zeros = np.zeros(7)
    return encode(JointState(stamp, [f"j{i}" for i in range(7)], zeros, zeros, zeros, 0.08, False))


def _stream(bus: Bus, seconds: float, period: float = 0.005) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        bus.put("sensor/joint_state", _state(time.time()))
        time.sleep(period)


def test_a_silent_joint_state_stream_is_reported_lost_then_restored():
    server, client = bus_pair()
    robot = f"link-{uuid.uuid4().hex[:8]}"
    events: list[LinkEvent] = []
    got = threading.Condition()

    def on_event(_key: str, payload: bytes) -> None:
        with got:
            events.append(decode(payload, LinkEvent))
            got.notify_all()

    with Bus(server, robot) as arm_side, Bus(client, robot) as learner:
        arm_side.subscribe(LINK_EVENT_KEY, on_event)  # whoever listens on event/** hears it
        monitor = LinkMonitor(learner, lost_after_s=0.2)
        try:
            time.sleep(0.5)  # nothing before the first state: a learner waiting for its arm is no outage
            assert events == [] and not monitor.lost
            _stream(arm_side, 0.5)
            assert events == []
            time.sleep(0.6)  # the arm goes quiet
            with got:
                got.wait_for(lambda: len(events) >= 1, timeout=5)
            assert [e.state for e in events] == ["lost"] and monitor.lost
            assert events[0].silence_s >= 0.2
            _stream(arm_side, 0.3)
            with got:
                got.wait_for(lambda: len(events) >= 2, timeout=5)
        finally:
            monitor.close()
    assert [e.state for e in events] == ["lost", "restored"]
    assert events[1].silence_s >= 0.6  # from the last state before the outage to the first after it
    assert monitor.outages == 1 and not monitor.lost
