"""Interrupting a task: cancel by id, the task's deadline and SIGTERM end it ``cancelled`` and stop what it drives.

Fast tests use the in-process probe plugin plus threaded steps whose subject
records cancel/resume, and the learner's Arm client against a stand-in driver
on the bus. The slow ones are the issue's: a real daemon and a real simulated
arm, a pick-and-place task interrupted (a cancel request, SIGTERM) once the arm
is moving; the arm must be holding within 0.5 s plus a margin, read from the
joint states' own stamps.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import threading
import time
import types
import typing
import uuid
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, bus_pair, free_port, groundling_cmd, run_cli

from groundling import hookimpl
from groundling.bus.codec import encode
from groundling.bus.commands import JointTargets
from groundling.bus.messages import TaskEvent, TaskRequest
from groundling.bus.sensors import JointState
from groundling.bus.session import Bus
from groundling.config import Config
from groundling.daemon import Daemon
from groundling.taskclient import cancel, submit
from groundling.trees.loader import load_tree_text
from groundling.trees.runner import TreeRunner
from groundling.trees.threaded import ThreadedStep

# -- threaded steps with a subject that records what was done to it ----------------------


class Subject:
    """What a plugin's task state looks like to ThreadedStep: ``cancel()`` halts its actuator, ``resume()`` readies it."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.halted = threading.Event()
        self.working = threading.Event()
        self.work_ended = threading.Event()
        self.problem = ""

    def cancel(self) -> None:
        self.calls.append("cancel")
        self.halted.set()

    def resume(self) -> None:
        self.calls.append("resume")
        self.halted.clear()


SUBJECT = Subject()


class UntilHalted(ThreadedStep):
    """Works until its actuator is halted, as a move ends when the arm is aborted."""

    worker_key = "test.cancel.worker"

    def subject(self) -> Subject:
        return SUBJECT

    def work(self, subject: Subject) -> bool:
        subject.working.set()
        while not subject.halted.wait(0.01):
            pass
        subject.calls.append("work saw the halt")
        subject.work_ended.set()
        return False


class Stubborn(UntilHalted):
    """Ignores the halt and the cancel event until ``release`` is set: a plugin that does not cooperate."""

    cancel_wait_s = 0.1
    release = threading.Event()

    def work(self, subject: Subject) -> bool:
        subject.working.set()
        self.release.wait(30)
        subject.work_ended.set()
        return True


class Quick(UntilHalted):
    def work(self, subject: Subject) -> bool:
        subject.calls.append("quick work")
        return True


def _steps_module() -> types.ModuleType:
    module = types.ModuleType("steps_plugin")

    @hookimpl
    def groundling_behaviours() -> dict[str, type]:
        return {"until_halted": UntilHalted, "stubborn": Stubborn, "quick": Quick}

    vars(module)["groundling_behaviours"] = groundling_behaviours
    return module


@pytest.fixture
def steps(runtime) -> typing.Iterator[Subject]:
    global SUBJECT
    SUBJECT = Subject()
    Stubborn.release.clear()
    runtime.plugins.register("steps", _steps_module(), kind="actuators")
    yield SUBJECT
    Stubborn.release.set()


class Served(typing.NamedTuple):
    daemon: Daemon
    client: Bus
    stop: threading.Event
    thread: threading.Thread


@pytest.fixture
def served(runtime, steps, tmp_path) -> typing.Iterator[Served]:
    server_bus, client_bus = bus_pair()
    robot = f"cancel-{uuid.uuid4().hex[:8]}"
    runtime.config = Config(robot=robot, bus=server_bus, trees_path=[str(tmp_path)], tick_rate_hz=200)
    stop = threading.Event()
    daemon = Daemon(runtime, stop)
    thread = threading.Thread(target=daemon.serve, daemon=True)
    thread.start()
    assert daemon.ready.wait(10)
    client = Bus(client_bus, robot).open()
    yield Served(daemon, client, stop, thread)
    stop.set()
    thread.join(10)
    client.close()


def wait_for(predicate: typing.Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def state_of(served: Served, task_id: str) -> str:
    event = served.daemon.latest(task_id)
    return event.state if event is not None else ""


# -- the daemon ------------------------------------------------------------------------


def test_a_cancel_request_interrupts_the_running_step_and_halts_its_actuator(served, steps):
    request = TaskRequest(tree_text="name: halt\nroot:\n  do: steps.until_halted\n")
    assert submit(served.client, request).state == "queued"
    assert steps.working.wait(10)
    answer = cancel(served.client, request.id, "the operator said stop")
    assert answer.state in ("running", "cancelled")
    final = cancel(served.client, request.id, wait=True, timeout=20)  # a second cancel changes nothing; follow it
    assert (final.state, final.reason) == ("cancelled", "the operator said stop")
    # readied as its work began; halted, unwound, readied again for the next task
    assert steps.calls == ["resume", "cancel", "work saw the halt", "resume"]
    assert served.thread.is_alive()


def test_a_queued_task_cancelled_by_id_never_starts(served, journal, write):
    write("long.yaml", "name: long\nroot:\n  do: probe.busy\n  with: {label: long}\n")
    write("later.yaml", "name: later\nroot:\n  do: probe.record\n  with: {label: later ran}\n")
    running, later = TaskRequest(tree="long"), TaskRequest(tree="later")
    submit(served.client, running)
    submit(served.client, later)
    assert wait_for(lambda: state_of(served, running.id) == "running")
    answer = cancel(served.client, later.id, "not needed")
    assert (answer.state, answer.reason) == ("cancelled", "cancelled before it started: not needed")
    ended = cancel(served.client, running.id, wait=True, timeout=20)
    assert ended.state == "cancelled" and ended.reason == "cancelled on request"
    assert wait_for(lambda: served.daemon._queue.empty())
    time.sleep(0.2)  # the serve loop has had its chance to (wrongly) start the cancelled one
    assert journal.events == ["long terminated"] and state_of(served, later.id) == "cancelled"


def test_a_task_past_its_deadline_is_cancelled(served, journal, write):
    write("long.yaml", "name: long\nroot:\n  do: probe.busy\n  with: {label: long}\n")
    event = submit(served.client, TaskRequest(tree="long", timeout_s=0.3), wait=True, timeout=20)
    assert (event.state, event.reason) == ("cancelled", "the task's deadline of 0.3s passed")
    assert journal.events == ["long terminated"]
    assert [n["status"] for n in event.nodes] == ["stopped"]


def test_cancelling_an_unknown_or_finished_task(served, write):
    unknown = cancel(served.client, "no-such-task")
    assert unknown.state == "failed" and unknown.bad_input and "no task no-such-task is known" in unknown.reason
    write("ok.yaml", "name: ok\nroot: succeed\n")
    done = submit(served.client, TaskRequest(tree="ok"), wait=True, timeout=20)
    assert cancel(served.client, done.id).state == "succeeded"  # nothing to cancel: its final event
    assert state_of(served, done.id) == "succeeded"
    assert state_of(served, "no-such-task") == ""  # a refusal of a cancel is not remembered as a task


def test_task_cancel_on_the_command_line_refuses_bad_ids_and_says_when_no_daemon_answers():
    bad = run_cli("task", "cancel", "../x", "--connect-timeout", "0.1")
    assert bad.returncode == 2 and "must be 1-64 letters" in bad.stderr
    alone = run_cli("task", "cancel", "abc123", "--connect-timeout", "0.1", "--robot", f"nobody-{uuid.uuid4().hex[:6]}")
    assert alone.returncode == 1 and "no daemon answered" in alone.stderr


# -- ThreadedStep itself -------------------------------------------------------------------


def _runner(runtime, text: str, stop: threading.Event) -> TreeRunner:
    return TreeRunner(load_tree_text(text, runtime.behaviours()), runtime, rate_hz=100, stop=stop)


def test_a_step_that_ignores_the_cancel_is_waited_for_a_bounded_time_and_resumed_before_the_next_work(runtime, steps):
    stop = threading.Event()
    runner = _runner(runtime, "name: s\nroot:\n  do: steps.stubborn\n", stop)

    def stop_once_working() -> None:
        steps.working.wait(10)
        stop.set()

    threading.Thread(target=stop_once_working, daemon=True).start()
    result = runner.run()
    assert result.status == "interrupted"
    assert not steps.work_ended.is_set()  # the run returned while the stubborn work still runs: nothing blocked for ever
    assert steps.calls == ["resume", "cancel"]  # not resumed after the cancel: its work has not ended
    Stubborn.release.set()
    again = _runner(runtime, "name: q\nroot:\n  do: steps.quick\n", threading.Event()).run()
    assert again.status == "success"
    assert steps.calls == ["resume", "cancel", "resume", "quick work"]  # the next work on that worker readied the subject first


def test_a_cancelled_step_queued_behind_other_work_never_runs(runtime, steps):
    from groundling.trees.threaded import Worker

    worker = runtime.shared(UntilHalted.worker_key, lambda: Worker("test"))
    gate = threading.Event()
    worker.submit(gate.wait, 10)  # the worker is busy with something else
    stop = threading.Event()
    runner = _runner(runtime, "name: q\nroot:\n  do: steps.quick\n", stop)
    threading.Timer(0.1, stop.set).start()
    assert runner.run().status == "interrupted"
    gate.set()
    worker.submit(lambda: None).result(10)  # everything queued before it has been taken (or skipped)
    assert "quick work" not in steps.calls and "cancel" not in steps.calls


# -- the Arm client's abort, against a stand-in driver ------------------------------------------


class StandIn:
    """Publishes joint states at 100 Hz (arm at rest at ``q``) and records the targets and gripper commands it gets."""

    def __init__(self, bus: Bus, q: np.ndarray) -> None:
        self.bus, self.q = bus, q
        self.targets: queue.Queue[JointTargets] = queue.Queue()
        self.gripper = 0
        self.camera = 0
        self._stop = threading.Event()
        bus.subscribe_messages("cmd/joint_targets", JointTargets, lambda _k, m: self.targets.put(m))
        bus.subscribe("cmd/gripper", lambda _k, _p: self._count("gripper"))
        bus.subscribe("cmd/camera", lambda _k, _p: self._count("camera"))
        self.thread = threading.Thread(target=self._publish, daemon=True)
        self.thread.start()

    def _count(self, what: str) -> None:
        setattr(self, what, getattr(self, what) + 1)

    def _publish(self) -> None:
        names = [f"joint{k}" for k in range(1, 8)]
        while not self._stop.wait(0.01):
            state = JointState(time.time(), names, self.q, np.zeros(7), np.zeros(7), 0.04, False, "idle")
            self.bus.put("sensor/joint_state", encode(state))

    def drain(self) -> list[JointTargets]:
        out = []
        while True:
            try:
                out.append(self.targets.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        self._stop.set()
        self.thread.join(2)


@pytest.fixture
def arm_and_driver() -> typing.Iterator[tuple[typing.Any, StandIn]]:
    from groundling.robot.client import Arm
    from groundling.robot.kinematics import PANDA

    server, client = bus_pair()
    robot = f"abort-{uuid.uuid4().hex[:8]}"
    with Bus(server, robot) as driver_bus, Bus(client, robot) as arm_bus:
        driver = StandIn(driver_bus, np.array(PANDA.rest, dtype=float))
        arm = Arm(arm_bus)
        arm.state(timeout=10)
        yield arm, driver
        arm.close()
        driver.close()


def test_abort_fails_the_move_at_once_holds_where_the_arm_is_and_refuses_until_resumed(arm_and_driver):
    from groundling.robot.client import ArmAborted

    arm, driver = arm_and_driver
    goal = driver.q + 0.3
    motion = arm.start_joint_move(goal, timeout=30)
    assert wait_for(lambda: len([t for t in list(driver.targets.queue) if np.allclose(t.position, goal)]) >= 3)
    arm.abort("the task was cancelled")
    assert motion.status() == "failed" and "aborted" in motion.reason and not motion.wait(0.0)
    time.sleep(0.3)  # six stream periods: any further target would have come
    sent = driver.drain()
    assert np.allclose(sent[-1].position, driver.q)  # the last word is the measured position: hold there
    time.sleep(0.3)
    assert driver.drain() == []  # and nothing after it
    assert arm.aborted == "the task was cancelled"
    later = arm.start_joint_move(goal)
    assert later.status() == "failed" and "the arm is stopped" in later.reason
    assert not arm.start_gripper("open").wait(0.0)
    with pytest.raises(ArmAborted):
        arm.request_frame("palm", timeout=0.5)
    with pytest.raises(ArmAborted):
        arm.send_trajectory([1.0], [goal])
    time.sleep(0.2)
    assert driver.gripper == 0 and driver.camera == 0 and driver.drain() == []  # nothing reached the driver
    arm.resume()
    again = arm.start_joint_move(goal, timeout=30)
    assert wait_for(lambda: any(np.allclose(t.position, goal) for t in driver.drain()))
    assert again.status() == "running"
    arm.stop()


# -- the test: a real daemon, a real simulated arm, pick-and-place interrupted -------------------


def _scene(path: Path) -> Path:
    from groundling.plugins.actuators.simarm.tabletop_scenes import Scene, SceneObject, save_scene

    save_scene(Scene([SceneObject("o1", "cube", "red", (0.02, 0.05)), SceneObject("o2", "cylinder", "blue", (0.10, -0.05))]), path)
    return path


class Watch:
    """Joint states from the bus, kept with the wall time they arrived."""

    def __init__(self, bus: Bus) -> None:
        self.states: list[tuple[float, JointState]] = []
        self._lock = threading.Lock()
        bus.subscribe_messages("sensor/joint_state", JointState, self._on)

    def _on(self, _key: str, state: JointState) -> None:
        with self._lock:
            self.states.append((time.monotonic(), state))

    def latest(self) -> JointState | None:
        with self._lock:
            return self.states[-1][1] if self.states else None

    def since(self, stamp: float) -> list[tuple[float, JointState]]:
        """(arrival, state) pairs of the states stamped at or after ``stamp``."""
        with self._lock:
            return [(t, s) for t, s in self.states if s.stamp >= stamp]


def speed(state: JointState) -> float:
    return float(np.max(np.abs(state.velocity)))


HELD_RAD_S = 0.02  # every joint slower than this: holding
HOLD_BOUND_S = 0.5 + 0.5  # the 0.5 s plus a margin for a loaded 2-core machine


def hold_time(watch: Watch, signal_stamp: float, settle: float = 0.3) -> tuple[float, float]:
    """When the arm is still, and stays still for ``settle`` seconds: (robot-clock seconds after ``signal_stamp``,
    monotonic arrival time of that joint state here); infinities if it never is."""
    states = watch.since(signal_stamp)
    for k, (arrived, state) in enumerate(states):
        if speed(state) > HELD_RAD_S:
            continue
        window = [s for _, s in states[k:] if s.stamp <= state.stamp + settle]
        if window and window[-1].stamp >= state.stamp + settle * 0.9 and all(speed(s) <= HELD_RAD_S for s in window):
            return state.stamp - signal_stamp, arrived
    return float("inf"), float("inf")


def _forward_lines(stream: typing.IO[str], into: queue.Queue[str]) -> None:
    for line in stream:
        into.put(line)


class PickScene(typing.NamedTuple):
    sim: typing.Any
    daemon: subprocess.Popen[str]
    client: Bus
    watch: Watch
    said: queue.Queue[str]


@pytest.fixture
def pick_scene(tmp_path) -> typing.Iterator[PickScene]:
    """A simulated arm in real time with a two-toy scene, and ``groundling daemon`` (a subprocess) driving it."""
    from groundling.plugins.actuators.simarm import tabletop_scenes
    from groundling.plugins.actuators.simarm.session import SimSession

    scene = tabletop_scenes.load_scene(_scene(tmp_path / "scene.json"))
    with SimSession(seed=0, settings={"realtime": True}) as sim:
        tabletop_scenes.spawn_scene(sim.world, scene)
        daemon_endpoint = f"tcp/127.0.0.1:{free_port()}"
        config = {
            "robot": sim.robot,
            "tick_rate_hz": 30,
            "bus": {"listen": [daemon_endpoint], "connect": list(sim.client_config.connect), "multicast_scouting": False},
        }
        (tmp_path / "daemon.yaml").write_text(json.dumps(config))
        daemon = subprocess.Popen(
            groundling_cmd("daemon", "--config", str(tmp_path / "daemon.yaml")),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            env=dict(os.environ),
        )
        said: queue.Queue[str] = queue.Queue()
        assert daemon.stdout is not None and daemon.stderr is not None
        threading.Thread(target=_forward_lines, args=(daemon.stdout, said), daemon=True).start()
        client_config = type(sim.client_config)(listen=[], connect=[daemon_endpoint], multicast_scouting=False)
        try:
            with Bus(client_config, sim.robot) as client:
                yield PickScene(sim, daemon, client, Watch(sim.bus), said)
        finally:
            if daemon.poll() is None:
                daemon.kill()
                daemon.communicate(timeout=20)


def _start_pick_and_wait_until_moving(scene: PickScene) -> TaskRequest:
    """Submit pick_and_place; return once the robot has chosen the objects and the arm moves toward one."""
    request = TaskRequest(tree="pick_and_place", blackboard={"/task/text": "put the red cube in the bin"})
    first = submit(scene.client, request, connect_timeout=30)
    assert first.state == "queued", first
    deadline = time.monotonic() + 90
    chose = False
    while time.monotonic() < deadline and not chose:
        try:
            line = scene.said.get(timeout=1.0)
        except queue.Empty:
            assert scene.daemon.poll() is None, scene.daemon.stderr.read() if scene.daemon.stderr else ""
            continue
        chose = "I'll put the" in line
    assert chose, "the robot never chose what to pick"
    return request


def _moving(watch: Watch, timeout: float = 30.0) -> JointState:
    """The first joint state to arrive that shows the arm moving (a joint faster than 0.2 rad/s)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = watch.latest()
        if state is not None and speed(state) > 0.2:
            return state
        time.sleep(0.002)
    raise AssertionError("the arm never moved")


def _interrupted(scene: PickScene, request: TaskRequest, interrupt: typing.Callable[[], None]) -> tuple[TaskEvent, float]:
    events: queue.Queue[TaskEvent] = queue.Queue()
    scene.client.subscribe_messages(f"event/task/{request.id}", TaskEvent, lambda _k, e: events.put(e))
    at = _moving(scene.watch)  # interrupted the moment the arm is seen moving
    interrupted_at = time.monotonic()
    interrupt()
    final = None
    deadline = time.monotonic() + 20
    while final is None and time.monotonic() < deadline:
        try:
            event = events.get(timeout=0.5)
        except queue.Empty:
            continue
        final = event if event.final else None
    assert final is not None, "no final event"
    time.sleep(1.0)  # joint states for the settle window
    held, arrived = hold_time(scene.watch, at.stamp)
    modes = sorted({s.mode for _, s in scene.watch.since(at.stamp + held)})
    print(
        f"\narm holding {held:.3f} s (robot clock, from the last joint state before the interrupt) after it, "
        f"{arrived - interrupted_at:.3f} s by this process's clock until that state arrived; "
        f"moving at {speed(at):.2f} rad/s when it came; modes after: {', '.join(modes)}"
    )
    return final, held


@pytest.mark.slow
def test_sigterm_during_pick_and_place_cancels_the_task_and_the_arm_holds(pick_scene):
    request = _start_pick_and_wait_until_moving(pick_scene)
    final, held = _interrupted(pick_scene, request, lambda: pick_scene.daemon.send_signal(signal.SIGTERM))
    assert (final.state, final.reason) == ("cancelled", "interrupted: the daemon is shutting down"), final
    assert held <= HOLD_BOUND_S, f"the arm took {held:.3f} s to hold"
    _, err = pick_scene.daemon.communicate(timeout=30)
    assert pick_scene.daemon.returncode == 0, err
    assert "daemon stopped after 1 task(s)" in err


@pytest.mark.slow
def test_a_cancel_request_during_pick_and_place_cancels_it_and_the_arm_holds(pick_scene):
    request = _start_pick_and_wait_until_moving(pick_scene)
    final, held = _interrupted(pick_scene, request, lambda: cancel(pick_scene.client, request.id, "the person changed their mind"))
    assert (final.state, final.reason) == ("cancelled", "the person changed their mind"), final
    assert held <= HOLD_BOUND_S, f"the arm took {held:.3f} s to hold"
    assert pick_scene.daemon.poll() is None  # the daemon serves on
    pick_scene.daemon.send_signal(signal.SIGTERM)
    _, err = pick_scene.daemon.communicate(timeout=30)
    assert pick_scene.daemon.returncode == 0, err
