"""The learner's Arm against a stand-in driver (no simulator): what it sends, and what it refuses.

A refused gripper command ends its motion at once, with the driver's reason, and
refusals are counted per command key;
a hold sends one joint target at the speed scale asked for, and none while the
arm is aborted. The arm behaviours declare the blackboard keys they read.
"""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np
import py_trees
import pytest
from conftest import bus_pair

from groundling.bus.codec import decode, encode
from groundling.bus.commands import ArmEvent, JointTargets
from groundling.bus.sensors import JointState
from groundling.bus.session import Bus
from groundling.plugins.actuators.arm.behaviours import Approach, MoveTo
from groundling.robot.client import Arm, ArmAborted
from groundling.robot.kinematics import PANDA


def test_a_refused_gripper_command_fails_its_motion_at_once():
    server, client = bus_pair()
    robot = f"refuse-{uuid.uuid4().hex[:8]}"
    stop = threading.Event()
    with Bus(server, robot) as driver, Bus(client, robot) as learner:

        def refuse(_key: str, _payload: bytes) -> None:  # a driver that refuses every gripper command
            detail = "cmd/gripper: GripperCommand.stamp: 2.0 s late (stale)"
            driver.put(
                "event/arm",
                encode(ArmEvent(0.0, "refused", detail, {"key": "cmd/gripper", "field": "GripperCommand.stamp", "reason": "stale", "kind": "stale"})),
            )

        def states() -> None:
            zeros = np.zeros(7)
            while not stop.wait(0.01):
                driver.put("sensor/joint_state", encode(JointState(time.time(), [f"j{i}" for i in range(7)], PANDA.rest.copy(), zeros, zeros, 0.08, False)))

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
    assert arm.refused("cmd/gripper") == (1, "cmd/gripper: GripperCommand.stamp: 2.0 s late (stale)", "stale")
    assert arm.refused("cmd/trajectory").total == 0  # counted per key: a waiter on a trajectory is not misled


def _wait_for(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def test_a_hold_sends_one_target_at_the_speed_asked_and_none_while_aborted():
    server, client = bus_pair()
    robot = f"hold-{uuid.uuid4().hex[:8]}"
    stop = threading.Event()
    received: list[JointTargets] = []
    with Bus(server, robot) as driver, Bus(client, robot) as learner:

        def states() -> None:
            zeros = np.zeros(7)
            while not stop.wait(0.01):
                driver.put("sensor/joint_state", encode(JointState(time.time(), [f"j{i}" for i in range(7)], PANDA.rest.copy(), zeros, zeros, 0.08, False)))

        driver.subscribe("cmd/joint_targets", lambda _key, payload: received.append(decode(payload, JointTargets)))
        streamer = threading.Thread(target=states, daemon=True)
        streamer.start()
        arm = Arm(learner)
        try:
            arm.state(timeout=10)
            arm.hold(speed=1.0)  # where the arm is
            assert _wait_for(lambda: len(received) == 1)
            assert received[0].speed == 1.0 and np.allclose(received[0].position, PANDA.rest)
            arm.abort("test")  # the abort's own hold
            assert _wait_for(lambda: len(received) == 2)
            with pytest.raises(ArmAborted):
                arm.hold(PANDA.rest + 0.1)
            arm.resume()
            arm.hold(PANDA.rest + 0.1, speed=0.5)
            assert _wait_for(lambda: len(received) == 3)
        finally:
            stop.set()
            arm.close()
            streamer.join(2)
    assert received[2].speed == 0.5 and np.allclose(received[2].position, PANDA.rest + 0.1)  # nothing sent while aborted
    with pytest.raises(ValueError, match="7 joint positions"):
        arm.hold([0.0, 0.0])


def test_arm_behaviours_declare_the_key_they_read_and_take_a_position_or_a_belief_from_it():
    key = f"/test_arm/target_{uuid.uuid4().hex[:6]}"
    move = MoveTo("move", position_key=key)
    approach = Approach("approach", position_key=key, distance=0.05)
    assert move.bb.read == {key} and approach.bb.read == {key} and not move.bb.write
    assert MoveTo("plain", position=[0.5, 0.0, 0.3]).bb.read == set()
    writer = py_trees.blackboard.Client(name="writer")
    writer.register_key(key=key, access=py_trees.common.Access.WRITE)
    try:
        writer.set(key, [0.5, -0.1, 0.2])
        assert np.allclose(move.target(), [0.5, -0.1, 0.2])

        class Hypothesis:  # what a perception belief holds: an object with a position
            position = np.array([0.4, 0.1, 0.03])

        writer.set(key, Hypothesis())
        assert np.allclose(approach.target(), [0.4, 0.1, 0.03])
        writer.set(key, "the red block")
        with pytest.raises(ValueError, match="no position"):
            move.target()
    finally:
        writer.unset(key)
        for client_of in (move, approach, writer):
            (client_of if isinstance(client_of, py_trees.blackboard.Client) else client_of.bb).unregister()
    with pytest.raises(ValueError, match="exactly one"):
        MoveTo("both", position=[0.5, 0.0, 0.3], position_key=key)
    with pytest.raises(ValueError, match="exactly one"):
        Approach("neither")
