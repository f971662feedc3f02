"""The simulated arm driver survives any command: refusals name the field, the loop and the renderer recover.

Bad commands go out as raw bytes on a client bus, as a peer on the network
would send them; the driver runs in this process (pybullet DIRECT) so the
tests can read its counters and kill its renderer.
"""

from __future__ import annotations

import os
import signal
import time
import typing

import numpy as np
import pytest
from driver_rig import DriverRig

from groundling.bus.codec import decode, encode
from groundling.bus.commands import CameraRequest, GripperCommand, JointTargets, Trajectory
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.plugins.actuators.simarm.admission import EventBudget, Freshness, Refusal, check_gripper
from groundling.plugins.actuators.simarm.controller import ControllerLimits, JointController, Mode
from groundling.plugins.actuators.simarm.driver import STATUS_KEY, ArmStatus
from groundling.plugins.actuators.simarm.render_protocol import RenderRequest, RenderResult
from groundling.plugins.actuators.simarm.renderer import Renderer, RendererDied, RenderError
from groundling.plugins.actuators.simarm.session import SimSession
from groundling.plugins.actuators.simarm.settings import ArmSettings, CameraSettings
from groundling.robot.kinematics import PANDA


def _with(msg: object, **fields: object) -> bytes:
    """``msg`` encoded with some fields replaced after construction, as a hostile sender would frame it."""
    for name, value in fields.items():
        setattr(msg, name, value)
    return encode(msg)


def _targets(**fields: object) -> bytes:
    return _with(JointTargets(time.time(), PANDA.rest.copy(), 0.5), **fields)


def _gripper(action: str = "close", **fields: object) -> bytes:
    return _with(GripperCommand(time.time(), action), **fields)


BAD_INPUTS = {
    "speed as a string": ("cmd/joint_targets", lambda: _targets(speed="0.5"), "JointTargets.speed"),
    "three joints": ("cmd/joint_targets", lambda: _targets(position=np.zeros(3)), "JointTargets.position"),
    "force as a string": ("cmd/gripper", lambda: _gripper(force="x"), "GripperCommand.force"),
    "force null": ("cmd/gripper", lambda: _gripper(force=None), "GripperCommand.force"),
    "force a list": ("cmd/gripper", lambda: _gripper(force=[1, 2]), "GripperCommand.force"),
    "open with width a string": ("cmd/gripper", lambda: _gripper("open", width="x"), "GripperCommand.width"),
    "trajectory times with NaN": (
        "cmd/trajectory",
        lambda: _with(Trajectory(time.time(), np.array([0.5, 1.0]), np.vstack([PANDA.rest, PANDA.rest]), "nan"), times=np.array([0.5, np.nan])),
        "Trajectory.times",
    ),
    "camera width 640.5": ("cmd/camera", lambda: _with(CameraRequest("shoulder"), width=640.5), "CameraRequest.width"),
}


@pytest.fixture(scope="class")
def rig():
    """One driver, run unpaced, for the whole class (torn down before the real-time tests start theirs)."""
    settings = ArmSettings(realtime=False, shoulder=CameraSettings(160, 120, 0.0), palm=CameraSettings(160, 120, 0.0))
    with DriverRig(settings) as rig:
        yield rig
        assert rig.alive, f"the driver stopped: {rig.failure!r}"


def _refusal(rig: DriverRig, key: str, after: int, timeout: float = 10.0):
    return rig.event(lambda e: e.kind == "refused" and e.data.get("key") == key, timeout, f"refusal on {key}", since=after)


class TestBadCommands:
    """Bad input of every kind, on one driver: each refused naming its field; the driver goes on."""

    @pytest.mark.parametrize("case", list(BAD_INPUTS))
    def test_a_bad_command_is_refused_naming_its_field_and_the_arm_goes_on(self, rig, case):
        key, make, field = BAD_INPUTS[case]
        mode_before = rig.more_states(1)[-1].mode
        seen = len(rig.snapshot()[0])
        rig.send(key, make())
        event = _refusal(rig, key, seen)
        assert event.data["field"] == field, event.detail
        assert event.detail.startswith(f"{key}: {field}: ") and "\n" not in event.detail
        print(f"{case}: {event.detail}")
        after = rig.more_states(20)  # still publishing joint states ...
        assert rig.alive and rig.status().errors == {}  # ... and nothing got past admission into the loop
        if key == "cmd/joint_targets":
            assert after[-1].mode == mode_before  # a refused target never reached the controller

    def test_garbage_bytes_are_refused_as_malformed(self, rig):
        seen = len(rig.snapshot()[0])
        rig.send("cmd/gripper", b"\x00garbage")
        event = _refusal(rig, "cmd/gripper", seen)
        assert event.data["kind"] == "malformed" and event.data["field"] == ""
        assert rig.more_states(10) and rig.alive

    def test_a_stale_command_is_refused(self, rig):
        for _ in range(5):  # a fresh stream first: the sender's clock offset is learnt from it
            rig.send("cmd/joint_targets", encode(JointTargets(time.time(), PANDA.rest.copy(), 0.5)))
            time.sleep(0.02)
        seen = len(rig.snapshot()[0])
        rig.send("cmd/joint_targets", encode(JointTargets(time.time() - 2.0, PANDA.rest.copy(), 0.5)))
        event = _refusal(rig, "cmd/joint_targets", seen)
        assert event.data["kind"] == "stale" and event.data["field"] == "JointTargets.stamp", event.detail
        assert rig.more_states(10) and rig.alive

    def test_a_replayed_command_is_refused_and_applied_once(self, rig):
        payload = encode(GripperCommand(time.time(), "width", 0.05))
        refused_before = rig.status().refused.get("replayed", 0)
        seen = len(rig.snapshot()[0])
        rig.send("cmd/gripper", payload)
        rig.send("cmd/gripper", payload)
        event = _refusal(rig, "cmd/gripper", seen)
        assert event.data["kind"] == "replayed", event.detail
        assert rig.status().refused["replayed"] == refused_before + 1  # the first copy was accepted

    def test_a_flood_of_bad_commands_is_counted_not_echoed(self, rig):
        before = rig.status()
        seen = len(rig.snapshot()[0])
        for _ in range(200):
            rig.send("cmd/gripper", _gripper(force="x"))
        rig.wait_for(lambda: sum(rig.status().refused.values()) >= sum(before.refused.values()) + 200, 20, "200 refusals")
        after = rig.status()
        sent = 200 - (after.refusals_suppressed - before.refusals_suppressed)  # the events the driver published

        def refusals() -> list:
            return [e for e in rig.snapshot()[0][seen:] if e.kind == "refused"]

        rig.wait_for(lambda: len(refusals()) >= sent, 10, f"{sent} refusal events")
        events = refusals()
        assert after.refusals_suppressed > before.refusals_suppressed
        assert len(events) < 200 and len(events) + after.refusals_suppressed - before.refusals_suppressed == 200
        assert rig.more_states(10) and rig.alive and after.errors == {}

    def test_good_commands_still_move_the_arm_after_all_that(self, rig):
        target = PANDA.rest + np.array([0.2, 0, 0, 0, 0, 0, 0])
        deadline = time.monotonic() + 20
        while abs(rig.more_states(1)[-1].position[0] - target[0]) > 0.01:
            assert time.monotonic() < deadline, "the arm did not follow good targets"
            rig.send("cmd/joint_targets", encode(JointTargets(time.time(), target, 1.0)))
            time.sleep(0.05)


# -- the pieces on their own clocks ---------------------------------------------------


def test_freshness_learns_the_senders_clock_offset_and_refuses_stale_future_and_replayed():
    fresh = Freshness(max_staleness_s=0.25, samples=10)
    offset = 1000.0  # the sender's clock is 1000 s behind the arm's
    for k in range(5):
        sent = 50.0 + 0.05 * k
        assert fresh.check("JointTargets", sent - offset, sent + 0.002) is None
    assert fresh.offset == pytest.approx(offset + 0.002)
    assert fresh.check("JointTargets", 50.5 - offset, 50.5 + 0.1) is None  # a little late: fine
    assert fresh.check("JointTargets", 50.6 - offset, 50.6 + 0.4)[0] == "stale"  # waited 0.4 s somewhere
    assert fresh.check("JointTargets", 51.0 - offset, 50.6)[0] == "future"  # ahead of the sender's own clock
    assert fresh.check("JointTargets", 50.5 - offset, 51.0 - 0.25)[0] == "stale"  # after the future sample moved the floor
    assert fresh.check("GripperCommand", 50.0 - offset, 50.01)[0] == "stale"


def test_freshness_refuses_a_replay_of_its_kind_only():
    fresh = Freshness(max_staleness_s=0.25, samples=10)
    assert fresh.check("GripperCommand", 10.0, 10.01) is None
    assert fresh.check("GripperCommand", 10.0, 10.02)[0] == "replayed"
    assert fresh.check("JointTargets", 10.0, 10.02) is None  # another kind keeps its own order


def test_event_budget_allows_a_burst_then_its_rate():
    now = [0.0]
    budget = EventBudget(rate=10.0, clock=lambda: now[0])
    sent = [budget.take() for _ in range(30)]
    assert sum(s is not None for s in sent) == 10 and budget.suppressed == 20
    now[0] = 0.5
    allowed = [budget.take() for _ in range(10)]
    assert allowed[0] == 20 and sum(a is not None for a in allowed) == 5


def test_a_refusal_is_one_line_naming_key_and_field():
    msg = GripperCommand(1.0, "close")
    msg.force = "x"
    with pytest.raises(ValueError) as caught:
        check_gripper(msg)
    refusal = Refusal.from_error("cmd/gripper", caught.value)
    assert refusal.detail == "cmd/gripper: GripperCommand.force: expected a number, got str"
    assert refusal.data == {"key": "cmd/gripper", "field": "GripperCommand.force", "reason": "expected a number, got str", "kind": "invalid"}


def test_the_controller_refuses_what_is_not_finite_and_keeps_its_state():
    limits = ControllerLimits(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.5, 0.5]), np.array([2.0, 2.0]))
    c = JointController(limits, np.zeros(2), deadman_s=0.5)
    c.stream_target(np.array([0.5, 0.5]), now=0.0)
    for bad in (
        lambda: c.stream_target(np.array([np.nan, 0.0]), now=0.1),
        lambda: c.stream_target(np.array([0.1, 0.1, 0.1]), now=0.1),
        lambda: c.stream_target(np.array([0.1, 0.1]), now=0.1, speed=float("nan")),
        lambda: c.start_trajectory(np.array([0.5, np.nan]), np.zeros((2, 2)), sim_now=0.0),
        lambda: c.start_trajectory(np.array([1.0, 0.5]), np.zeros((2, 2)), sim_now=0.0),
    ):
        with pytest.raises(ValueError):
            bad()
    assert c.mode is Mode.STREAMING and np.allclose(c.target, [0.5, 0.5]) and c.last_target_at == 0.0
    c.stop_here(np.array([0.2, 0.1]))
    assert c.mode is Mode.HOLDING and np.allclose(c.setpoint, [0.2, 0.1]) and c.deadman_at is None


@pytest.mark.parametrize("setting", [{"max_staleness_s": 0}, {"clock_samples": 0}, {"clock_samples": 1.5}, {"refusals_per_s": -1}])
def test_admission_settings_are_checked(setting):
    with pytest.raises(ValueError):
        ArmSettings.from_mapping(setting)


def _wait(condition: typing.Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        time.sleep(0.01)


def _request(seq: int, specs: list[dict] | None = None) -> RenderRequest:
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, 1.5]
    return RenderRequest(seq, 0.0, "shoulder", 160, 120, 60.0, pose.ravel().tolist(), False, [], {}, seq, specs)


def _reply(renderer: Renderer, timeout: float = 60.0) -> RenderResult | RenderError:
    deadline = time.monotonic() + timeout
    while (reply := renderer.poll()) is None:
        assert time.monotonic() < deadline, "the renderer did not answer"
        time.sleep(0.01)
    return reply


def test_a_request_the_renderer_cannot_serve_gets_an_error_reply_not_a_dead_process():
    renderer = Renderer(seed=1)
    try:
        renderer.request(_request(1, specs=[{"id": "broken"}]))  # well framed, but no object can be built from it
        reply = _reply(renderer)
        assert isinstance(reply, RenderError) and reply.seq == 1 and "\n" not in reply.error, reply
        print(f"renderer's error reply: {reply.error}")
        assert renderer.alive
        renderer.request(_request(2, specs=[]))
        good = _reply(renderer)
        assert isinstance(good, RenderResult) and good.seq == 2 and good.rgb.shape == (120, 160, 3)
    finally:
        renderer.close()


def test_a_hung_renderer_is_declared_dead_after_its_timeout():
    renderer = Renderer(seed=1, render_timeout=1.0)
    try:
        renderer.request(_request(1, specs=[]))
        assert isinstance(_reply(renderer), RenderResult)  # up and answering
        os.kill(renderer.pid, signal.SIGSTOP)
        renderer.request(_request(2))
        deadline = time.monotonic() + 30
        with pytest.raises(RendererDied, match="did not answer"):
            while renderer.poll() is None:
                assert time.monotonic() < deadline, "a stopped renderer was never declared dead"
                time.sleep(0.05)
        renderer.discard()
        assert not renderer.alive
    finally:
        if renderer.alive:
            os.kill(renderer.pid, signal.SIGKILL)
        renderer.close()


@pytest.mark.slow
def test_a_killed_renderer_is_restarted_and_joint_states_never_stop():
    """`groundling arm` in its own process, shoulder camera streaming; its renderer killed mid-stream."""
    stamps: list[float] = []
    frames: list[int] = []
    with SimSession(settings={"realtime": True, "shoulder": {"width": 160, "height": 120, "rate_hz": 10.0}}) as sim:
        sim.bus.subscribe_messages("sensor/joint_state", JointState, lambda _k, s: stamps.append(s.stamp))
        sim.bus.subscribe_messages("sensor/camera/shoulder/rgbd", RGBDFrame, lambda _k, f: frames.append(f.seq))

        def status() -> ArmStatus:
            return decode(sim.bus.query(STATUS_KEY, timeout=5, wait_for_answer=5)[0][1], ArmStatus)

        _wait(lambda: len(frames) >= 3, 60, "3 frames before the kill")
        before = len(stamps)
        time.sleep(2.0)  # the stream's own jitter on this machine, over as long a window as the one after the kill
        killed, frames_before = len(stamps), len(frames)
        pid = status().renderer_pid
        os.kill(pid, signal.SIGKILL)
        _wait(lambda: any(e.kind == "renderer_restarted" for e in sim.arm.events), 30, "renderer_restarted event")
        _wait(lambda: len(frames) >= frames_before + 3, 60, "3 frames after the restart")
        time.sleep(max(0.0, 2.0 - (len(stamps) - killed) / 200))
        after = status()
        restarted = next(e for e in sim.arm.events if e.kind == "renderer_restarted")
        period = 1.0 / 200.0  # joint_state_hz
        jitter = float(np.max(np.diff(stamps[before : killed + 1])))
        gap = float(np.max(np.diff(stamps[killed:])))
        print(
            f"renderer killed: the loop spent {restarted.data['down_s'] * 1000:.1f} ms replacing it "
            f"(starting the process {restarted.data['start_s'] * 1000:.1f} ms); frames again "
            f"{after.renderer_recovery_s:.2f} s after; largest joint-state gap {gap * 1000:.1f} ms after the kill over "
            f"{len(stamps) - killed} states, {jitter * 1000:.1f} ms in the 2 s before it"
        )
        assert after.renderer_pid not in (0, pid) and after.renderer_restarts == 1 and restarted.data["restarts"] == 1
        assert restarted.data["down_s"] <= 10 * period  # the driver's own figure: the loop was never held up
        assert gap <= max(10 * period, 2 * jitter)  # the stream: no worse than the machine's own jitter
        assert after.errors == {} and sim.process.poll() is None


def test_a_command_that_raises_in_the_loop_is_refused_and_the_arm_holds(monkeypatch):
    """Faults injected into the controller: the command is dropped and refused, the error counted, the stream goes on."""
    settings = ArmSettings(realtime=False, shoulder=CameraSettings(160, 120, 0.0))
    with DriverRig(settings) as rig:
        controller = rig.driver.controller

        def broken(*_args: object, **_kwargs: object) -> None:
            raise RuntimeError("injected fault")

        monkeypatch.setattr(controller, "stream_target", broken)
        seen = len(rig.snapshot()[0])
        rig.send("cmd/joint_targets", encode(JointTargets(time.time(), PANDA.rest + 0.1, 0.5)))
        event = _refusal(rig, "cmd/joint_targets", seen)
        assert event.data["kind"] == "error" and "injected fault" in event.detail
        held = [s for s in rig.more_states(40) if s.stamp > event.stamp]  # published after the refusal (one clock, one thread)
        assert len(held) >= 10 and all(s.mode == "holding" for s in held) and rig.status().errors == {"command": 1}
        monkeypatch.undo()

        monkeypatch.setattr(controller, "step", broken)  # every control step now fails
        streamed = rig.more_states(50)  # the joint-state stream goes on ...
        status = rig.status()
        assert status.errors["control"] > 10 and streamed[-1].stamp > streamed[0].stamp and rig.alive  # ... and the clock
        monkeypatch.undo()

        target = PANDA.rest + np.array([0.1, 0, 0, 0, 0, 0, 0])
        deadline = time.monotonic() + 20
        while abs(rig.more_states(1)[-1].position[0] - target[0]) > 0.01:  # and good commands work again
            assert time.monotonic() < deadline, "the arm did not follow good targets after the faults"
            rig.send("cmd/joint_targets", encode(JointTargets(time.time(), target, 1.0)))
            time.sleep(0.05)


@pytest.mark.slow
def test_a_frame_asked_of_a_dead_renderer_is_retried_on_a_new_one():
    settings = ArmSettings(realtime=True, shoulder=CameraSettings(160, 120, 0.0), palm=CameraSettings(160, 120, 0.0))
    with DriverRig(settings) as rig:
        rig.send("cmd/camera", encode(CameraRequest("palm")))
        rig.wait_for(lambda: len(rig.snapshot()[2]) >= 1, 60, "a first palm frame")
        renderer = rig.driver.renderer
        os.kill(renderer.pid, signal.SIGKILL)
        rig.wait_for(lambda: not renderer.alive, 10, "the renderer's death")
        seen = len(rig.snapshot()[0])
        rig.send("cmd/camera", encode(CameraRequest("palm")))  # the renderer is found dead only when this is sent to it
        rig.event(lambda e: e.kind == "renderer_restarted", 30, "renderer_restarted event", since=seen)
        rig.wait_for(lambda: len(rig.snapshot()[2]) >= 2, 60, "the palm frame asked of the dead renderer")
        status = rig.status()
        print(f"one-shot frame after a renderer death: recovered in {status.renderer_recovery_s:.2f} s")
        assert rig.snapshot()[2][-1].camera == "palm" and status.renderer_restarts == 1 and status.errors == {}


@pytest.mark.slow
def test_every_bad_input_of_the_issue_leaves_the_arm_process_running():
    """The issue's inputs against `groundling arm` itself (its own process): each refused, the process alive, states on."""
    states: list[float] = []
    with SimSession(settings={"realtime": True}) as sim:
        sim.bus.subscribe_messages("sensor/joint_state", JointState, lambda _k, s: states.append(s.stamp))
        for key, make, _field in BAD_INPUTS.values():
            sim.bus.put(key, make())
            time.sleep(0.15)  # within the refusal events' budget
        _wait(lambda: len([e for e in sim.arm.events if e.kind == "refused"]) >= len(BAD_INPUTS), 10, "every refusal")
        fields = {(e.data["key"], e.data["field"]) for e in sim.arm.events if e.kind == "refused"}
        assert fields == {(key, field) for key, _make, field in BAD_INPUTS.values()}
        before = len(states)
        _wait(lambda: len(states) >= before + 50, 10, "50 more joint states")
        assert sim.process.poll() is None
        status = decode(sim.bus.query(STATUS_KEY, timeout=5, wait_for_answer=5)[0][1], ArmStatus)
        assert status.errors == {} and sum(status.refused.values()) == len(BAD_INPUTS)
