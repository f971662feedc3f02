"""The dead-man measured: when the joint-target stream stops, the arm holds within deadman_s of the last receipt.

The driver runs in real time in this process; the time from the receipt of
the last target to the hold is the driver's own figure (``since_last_s`` in
its ``deadman`` event), checked against ``deadman_s`` plus a few physics
steps and printed; the learner's view (last send to the first ``holding``
joint state) is printed alongside.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from driver_rig import DriverRig
from groundling.bus.codec import encode
from groundling.bus.commands import JointTargets
from groundling.plugins.actuators.arm.kinematics import PANDA
from groundling.plugins.actuators.simarm.settings import ArmSettings, CameraSettings

pytestmark = pytest.mark.slow

STEPS_MARGIN = 10  # physics steps of slack on a loaded 2-core machine (10 x 1/240 s ~ 42 ms)


def test_the_dead_man_holds_within_deadman_s_of_the_last_target_and_the_arm_comes_to_rest():
    settings = ArmSettings(realtime=True, shoulder=CameraSettings(160, 120, 0.0))
    far = PANDA.rest + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with DriverRig(settings) as rig:
        seen = len(rig.snapshot()[0])
        for _ in range(20):  # one second of a 50 ms stream toward a far target, then silence
            rig.send("cmd/joint_targets", encode(JointTargets(time.time(), far, 0.2)))
            last_sent = time.monotonic()
            time.sleep(0.05)
        moving = rig.more_states(1)[-1]
        assert moving.mode == "streaming" and np.max(np.abs(moving.velocity)) > 0.1  # it was moving when the stream stopped
        event = rig.event(lambda e: e.kind == "deadman", 5, "deadman event", since=seen)
        states = rig.snapshot()[1]
        first = next(k for k, s in enumerate(states) if s.mode == "holding" and s.stamp > moving.stamp)
        holding = states[first]
        rig.wait_for(lambda: rig.snapshot()[1][-1].stamp > holding.stamp + 0.6, 10, "0.6 s of states after the hold")
        since = float(event.data["since_last_s"])
        bound = settings.deadman_s + STEPS_MARGIN / settings.physics_hz
        seen_holding = rig.state_received[first] - last_sent
        print(f"dead-man: held {since * 1000:.1f} ms after the last target's receipt (driver's figure; deadman_s "
              f"{settings.deadman_s * 1000:.0f} ms, bound {bound * 1000:.1f} ms); the learner saw 'holding' "
              f"{seen_holding * 1000:.1f} ms after its last send")
        assert settings.deadman_s < since <= bound
        assert seen_holding < 1.0  # a generous bound on the learner's view: transport and scheduling included
        rest = [s for s in rig.snapshot()[1] if s.stamp > holding.stamp + 0.5]
        assert rest and all(s.mode == "holding" for s in rest)
        velocity = max(float(np.max(np.abs(s.velocity))) for s in rest)
        drift = float(np.max(np.abs(rest[-1].position - rest[0].position)))
        print(f"after the hold: largest joint speed {velocity:.4f} rad/s, drift {drift * 1000:.3f} mrad")
        assert velocity < 0.02 and drift < 1e-3
        assert abs(rest[-1].position[0] - far[0]) > 0.3  # it stopped short of the old target
        assert rig.alive and rig.status().errors == {}
