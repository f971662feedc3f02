"""The arm driver and the learner's Arm client, as two processes joined only by zenoh."""

from __future__ import annotations

import json
import os
import subprocess
import time
import typing
import uuid

import numpy as np
import pytest
from conftest import REPO, bus_pair, groundling_cmd

from groundling.bus.codec import decode, encode
from groundling.bus.commands import JointTargets
from groundling.bus.session import Bus
from groundling.config import BusConfig, Config
from groundling.plugins.actuators.simarm.driver import STATUS_KEY, ArmStatus
from groundling.plugins.actuators.simarm.scene import ObjectSpec
from groundling.plugins.actuators.simarm.world import WorldClient
from groundling.robot.client import Arm
from groundling.robot.kinematics import PANDA, forward, top_down
from groundling.runtime import Runtime
from groundling.trees.loader import load_tree
from groundling.trees.runner import TreeRunner

pytestmark = pytest.mark.slow


class Rig(typing.NamedTuple):
    arm: Arm
    world: WorldClient
    bus: Bus
    process: subprocess.Popen[str]
    client_config: BusConfig

    def status(self) -> ArmStatus:
        return decode(self.bus.query(STATUS_KEY, timeout=5, wait_for_answer=5)[0][1], ArmStatus)


@pytest.fixture(scope="module")
def rig(tmp_path_factory) -> typing.Iterator[Rig]:
    """`groundling arm` in a subprocess (real time, frames only on request), and a client bus connected to it."""
    folder = tmp_path_factory.mktemp("arm")
    server, client = bus_pair()
    robot = f"arm-{uuid.uuid4().hex[:8]}"
    config = {"robot": robot, "bus": vars(server), "plugins": {"simarm": {"shoulder": {"rate_hz": 0}, "seed": 3, "realtime": True}}}
    (folder / "arm.yaml").write_text(json.dumps(config))
    process = subprocess.Popen(
        groundling_cmd("arm", "--config", str(folder / "arm.yaml")), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=dict(os.environ)
    )
    bus = Bus(client, robot).open()
    arm = Arm(bus)
    try:
        arm.state(timeout=30)
        yield Rig(arm, WorldClient(bus), bus, process, client)
    finally:
        arm.close()
        bus.close()
        process.terminate()
        _out, err = process.communicate(timeout=20)
        assert process.returncode == 0, err


def test_joint_states_stream_at_100_hz_or_more(rig):
    first = rig.status()
    time.sleep(1.0)
    second = rig.status()
    rate = (second.joint_states - first.joint_states) / (second.wall_time - first.wall_time)
    assert rate >= 100
    state = rig.arm.state()
    assert state.names == list(PANDA.joint_names) and state.frame_id == "base"


def test_cartesian_move_arrives_within_5_mm(rig):
    target = np.array([0.45, 0.12, 0.25])
    assert rig.arm.move_pose(target, top_down(0.3), timeout=30)
    measured = forward(PANDA, rig.arm.state(newer_than=time.monotonic()).position)
    assert np.linalg.norm(measured[:3, 3] - target) < 0.005
    assert np.dot(measured[:3, 2], [0, 0, -1]) > 0.999  # pointing straight down


def test_dead_man_holds_position_when_the_stream_stops(rig):
    assert rig.arm.move_joints(PANDA.rest, timeout=30)
    far = PANDA.rest + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    publisher = rig.bus.publisher("cmd/joint_targets")
    for _ in range(3):  # 150 ms of stream at reduced speed, then silence
        publisher.put(encode(JointTargets(time.time(), far, speed=0.2)))
        time.sleep(0.05)
    time.sleep(0.8)
    held = rig.arm.state(newer_than=time.monotonic())
    assert held.mode == "holding"
    time.sleep(0.5)
    later = rig.arm.state(newer_than=time.monotonic())
    assert np.max(np.abs(later.position - held.position)) < 1e-3  # not drifting on toward the old target
    assert abs(later.position[0] - far[0]) > 0.3  # it stopped short of it
    assert any(e.kind == "deadman" for e in rig.arm.events)


def test_malformed_commands_are_counted_and_ignored(rig):
    before = rig.status().dropped
    rig.bus.put("cmd/joint_targets", b"\x00garbage")
    rig.bus.put("cmd/joint_targets", encode(JointTargets(time.time(), np.zeros(3))))  # wrong number of joints
    rig.bus.put("cmd/gripper", encode(JointTargets(time.time(), np.zeros(7))))  # wrong message type
    time.sleep(0.3)
    after = rig.status().dropped
    assert after.get("malformed", 0) == before.get("malformed", 0) + 1
    assert after.get("wrong-size", 0) == before.get("wrong-size", 0) + 1
    assert after.get("wrong-type", 0) == before.get("wrong-type", 0) + 1
    assert rig.arm.move_joints(PANDA.rest, timeout=30)  # still obeys good commands


def test_joint_limits_are_enforced(rig):
    beyond = PANDA.rest.copy()
    beyond[3] = 0.5  # joint 4's upper limit is 0.0
    publisher = rig.bus.publisher("cmd/joint_targets")
    for _ in range(40):
        publisher.put(encode(JointTargets(time.time(), beyond)))
        time.sleep(0.05)
    state = rig.arm.state(newer_than=time.monotonic())
    assert state.position[3] <= PANDA.upper[3] + 0.01
    assert any(e.kind == "limit" for e in rig.arm.events)
    assert rig.arm.move_joints(PANDA.rest, timeout=30)


def test_open_loop_trajectory(rig):
    assert rig.arm.move_joints(PANDA.rest, timeout=30)
    waypoint = PANDA.rest + [0.3, 0.1, 0.0, 0.1, 0.0, -0.1, 0.2]
    rig.arm.send_trajectory([1.0, 2.0], [waypoint, PANDA.rest + [0.5, 0, 0, 0, 0, 0, 0]], "wiggle")
    deadline = time.monotonic() + 30
    while not any(e.kind == "trajectory_done" and e.detail == "wiggle" for e in rig.arm.events):
        assert time.monotonic() < deadline, "no trajectory_done event"
        time.sleep(0.05)
    time.sleep(0.3)
    assert abs(rig.arm.state().position[0] - (PANDA.rest[0] + 0.5)) < 0.01


def test_point_cloud_puts_an_object_where_the_world_put_it(rig):
    rig.world.reset()
    rig.world.spawn(ObjectSpec("block", "box", [0.05, 0.05, 0.05], rgba=[0.1, 0.3, 0.9, 1.0], position=[0.55, -0.12, 0.025]))
    assert rig.arm.tuck(timeout=30)
    frame = rig.arm.request_frame("shoulder")
    assert frame.depth is not None and frame.rgb.shape == (480, 640, 3)
    points = frame.point_cloud()
    near = points[(np.abs(points[:, 0] - 0.55) < 0.05) & (np.abs(points[:, 1] + 0.12) < 0.05)]
    top = near[near[:, 2] > 0.04]
    assert len(top) > 100
    # within the PrimeSense model's error at this range (about 1.5 m: sigma_z ~ 3 mm, depth steps ~ 6 mm)
    assert np.median(top[:, 2]) == pytest.approx(0.05, abs=0.008)
    assert np.median(top[:, 0]) == pytest.approx(0.55, abs=0.01) and np.median(top[:, 1]) == pytest.approx(-0.12, abs=0.01)
    table = points[(np.abs(points[:, 0] - 0.35) < 0.05) & (np.abs(points[:, 1] - 0.2) < 0.05)]
    assert np.median(table[:, 2]) == pytest.approx(0.0, abs=0.008)


def test_palm_camera_sends_rgb_on_request(rig):
    frame = rig.arm.request_frame("palm")
    assert frame.camera == "palm" and frame.depth is None and frame.rgb.shape == (480, 640, 3)


def test_pick_up_a_block(rig):
    rig.world.reset()
    rig.world.spawn(ObjectSpec("cube", "box", [0.04, 0.04, 0.04], position=[0.5, 0.05, 0.02]))
    arm = rig.arm
    assert arm.open_gripper()
    assert arm.approach([0.5, 0.05, 0.02], yaw=0.0, timeout=30)
    assert arm.close_gripper()
    assert arm.state().holding and 0.035 < arm.state().gripper_width < 0.042
    assert arm.retreat(0.15)
    time.sleep(0.3)
    cube = next(o for o in rig.world.list() if o["id"] == "cube")
    assert cube["position"][2] > 0.12  # lifted with the gripper
    assert arm.open_gripper()
    assert not arm.state().holding


def test_arm_behaviours_run_in_a_tree(rig, tmp_path):
    tree_file = tmp_path / "tour.yaml"
    tree_file.write_text("""
name: tour
blackboard:
  /tour/grasp: [0.5, -0.1, 0.12]
root:
  sequence:
    - do: arm.home
    - do: arm.move_to
      with: {position: [0.5, -0.1, 0.3], yaw: 0.5}
    - do: arm.release
    - do: arm.approach
      with: {position_key: /tour/grasp, yaw: 0.5, distance: 0.08}
    - invert:
        do: arm.grip
    - do: arm.retreat
      with: {distance: 0.08}
    - timeout:
        do: arm.move_to
        with: {joints: [1.5, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], speed: 0.05}
      seconds: 0.5
""")
    with Runtime.create(Config(robot=rig.bus.robot, bus=rig.client_config)) as runtime:
        tree = load_tree(tree_file, runtime.behaviours(), runtime.plugins.unavailable())
        result = TreeRunner(tree, runtime, rate_hz=50).run()
    assert result.status == "failure"  # the slow move is cut off by its timeout ...
    statuses = {(n.form, n.name): n.status for n in result.nodes}
    assert statuses[("do", "arm.retreat")] == "success" and statuses[("invert", "invert")] == "success"
    assert statuses[("do", "arm.approach")] == "success"  # down onto the point the blackboard held
    time.sleep(0.8)
    first = rig.arm.state(newer_than=time.monotonic()).position
    time.sleep(0.5)
    second = rig.arm.state(newer_than=time.monotonic()).position
    assert np.max(np.abs(second - first)) < 1e-3  # ... and the arm stopped where it was, not carrying on
    assert abs(second[0] - 1.5) > 0.3
