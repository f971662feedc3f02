"""The learner's Arm ends a gripper motion as soon as the driver refuses its command, with the driver's reason."""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np

from conftest import bus_pair
from groundling.bus.codec import encode
from groundling.bus.commands import ArmEvent
from groundling.bus.sensors import JointState
from groundling.bus.session import Bus
from groundling.robot.client import Arm
from groundling.robot.kinematics import PANDA


def test_a_refused_gripper_command_fails_its_motion_at_once():
    server, client = bus_pair()
    robot = f"refuse-{uuid.uuid4().hex[:8]}"
    stop = threading.Event()
    with Bus(server, robot) as driver, Bus(client, robot) as learner:
        def refuse(_key: str, _payload: bytes) -> None:  # a driver that refuses every gripper command
            detail = "cmd/gripper: GripperCommand.stamp: 2.0 s late (stale)"
            driver.put("event/arm", encode(ArmEvent(0.0, "refused", detail, {"key": "cmd/gripper", "field": "GripperCommand.stamp",
                                                                                "reason": "stale", "kind": "stale"})))

        def states() -> None:
            zeros = np.zeros(7)
            while not stop.wait(0.01):
                driver.put("sensor/joint_state", encode(JointState(time.time(), [f"j{i}" for i in range(7)], PANDA.rest.copy(),
                                                                   zeros, zeros, 0.08, False)))

        driver.subscribe("cmd/gripper", refuse)
        streamer = threading.Thread(target=states, daemon=True)
        streamer.start()
        arm = Arm(learner)
        try:
            arm.state(timeout=10)
            motion = arm.start_gripper("close", timeout=30)
            assert motion.wait(20) is False
        finally:
            stop.set()
            arm.close()
            streamer.join(2)
    assert motion.status() == "failed"  # ended by the refusal: its own 30 s timeout is still far off
    assert motion.reason == "the arm refused the command: cmd/gripper: GripperCommand.stamp: 2.0 s late (stale)"
