"""The daemon over zenoh: task round trips, failures that do not stop it, bad input, clean shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
import typing
import uuid

import pytest
from conftest import REPO, bus_pair, groundling_cmd, run_cli

from groundling.bus import keys
from groundling.bus.codec import decode, encode
from groundling.bus.messages import TaskEvent, TaskRequest
from groundling.bus.session import Bus
from groundling.config import Config
from groundling.daemon import Daemon
from groundling.taskclient import NoDaemon, submit


class Served(typing.NamedTuple):
    daemon: Daemon
    client: Bus
    stop: threading.Event
    thread: threading.Thread


@pytest.fixture
def served(runtime, tmp_path) -> typing.Iterator[Served]:
    """A daemon on a worker thread (probe plugin, trees in tmp_path) and a client bus connected to it."""
    server_bus, client_bus = bus_pair()
    robot = f"test-{uuid.uuid4().hex[:8]}"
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


def _submit(served: Served, tree: str, wait: bool = True, blackboard: dict[str, typing.Any] | None = None) -> TaskEvent:
    return submit(served.client, TaskRequest(tree=tree, blackboard=blackboard or {}), wait=wait, timeout=20)


def test_a_task_round_trip_with_blackboard_values(served, write):
    write("count.yaml", "name: count\nroot:\n  check: /task/n\n  equals: 5\n")
    seen: list[str] = []
    event = submit(served.client, TaskRequest(tree="count", blackboard={"/task/n": 5}), wait=True, timeout=20, on_event=lambda e: seen.append(e.state))
    assert event.state == "succeeded" and event.tree == "count"
    assert seen == ["queued", "running", "succeeded"]
    assert event.nodes[0]["status"] == "success"


def test_failing_and_raising_trees_fail_their_task_not_the_daemon(served, write):
    write("fails.yaml", "name: fails\nroot:\n  check: /task/n\n  equals: 5\n")
    write("raises.yaml", "name: raises\nroot:\n  do: probe.explode\n")
    failed = _submit(served, "fails", blackboard={"/task/n": 4})
    assert failed.state == "failed" and not failed.bad_input and "check /task/n == 5" in failed.reason
    raised = _submit(served, "raises")
    assert raised.state == "failed" and "RuntimeError: gripper on fire" in raised.reason
    assert _submit(served, "fails", blackboard={"/task/n": 5}).state == "succeeded"  # still serving
    assert served.thread.is_alive()


def test_each_task_starts_from_a_clean_blackboard(served, write):
    write("mark.yaml", "name: mark\nroot:\n  sequence:\n    - check: /left/over\n      exists: false\n    - set: /left/over\n      value: 1\n")
    assert _submit(served, "mark").state == "succeeded"
    assert _submit(served, "mark").state == "succeeded"


def test_unknown_and_invalid_trees_are_refused_at_once(served, write):
    unknown = _submit(served, "no-such-tree")
    assert unknown.state == "failed" and unknown.bad_input
    assert unknown.reason.startswith("unknown tree 'no-such-tree'; available: ")
    bad = write("broken.yaml", "name: broken\nroot:\n  retry: succeed\n")
    invalid = _submit(served, "broken")
    assert invalid.bad_input and invalid.reason.startswith("broken.yaml:3: a 'retry' node needs 'times:'")
    assert str(bad.parent) not in invalid.reason  # the daemon's folders are nobody's business


def test_malformed_task_messages_are_refused_and_counted(served, write):
    replies = served.client.query(keys.TASK, b"not a groundling frame", wait_for_answer=5)
    event = decode(replies[0][1], TaskEvent)
    assert event.state == "failed" and event.bad_input and "malformed task message" in event.reason
    wrong_schema = encode(TaskRequest(tree="x")).replace(f'"schema":{TaskRequest.SCHEMA}'.encode(), b'"schema":9')
    assert "schema 9" in decode(served.client.query(keys.TASK, wrong_schema)[0][1], TaskEvent).reason
    heard: list[TaskEvent] = []
    served.client.subscribe_messages(f"{keys.TASK_EVENTS}/rejected", TaskEvent, lambda _k, e: heard.append(e))
    time.sleep(0.2)
    served.client.put(keys.TASK, b"\x00" * 10)  # fire-and-forget puts are checked too
    deadline = time.monotonic() + 5
    while not heard and time.monotonic() < deadline:
        time.sleep(0.05)
    assert heard and heard[0].bad_input
    assert served.daemon.runtime.bus.dropped["malformed"] >= 2
    write("ok.yaml", "name: ok\nroot: succeed\n")
    assert _submit(served, "ok").state == "succeeded"


def test_a_repeated_request_runs_once(served, write, journal):
    write("once.yaml", "name: once\nroot:\n  do: probe.record\n  with: {label: ran}\n")
    request = TaskRequest(tree="once")
    first = submit(served.client, request, wait=True, timeout=20)
    again = submit(served.client, request, wait=True, timeout=20)
    assert first.state == again.state == "succeeded"
    assert journal.events == ["ran"]


def test_shutdown_cancels_the_running_task_and_the_queued(served, write, journal):
    write("long.yaml", "name: long\nroot:\n  do: probe.busy\n  with: {label: long}\n")
    running = _submit(served, "long", wait=False)
    queued = _submit(served, "long", wait=False)
    deadline = time.monotonic() + 5
    while served.daemon._latest[running.id].state != "running" and time.monotonic() < deadline:
        time.sleep(0.02)
    served.stop.set()
    served.thread.join(10)
    assert not served.thread.is_alive()
    ended, never_ran = served.daemon.latest(running.id), served.daemon.latest(queued.id)
    assert (ended.state, ended.reason) == ("cancelled", "interrupted: the daemon is shutting down")
    assert (never_ran.state, never_ran.reason) == ("cancelled", "the daemon shut down before the task ran")
    assert journal.events == ["long terminated"]


def test_no_daemon_is_a_clear_error():
    _, client_config = bus_pair()
    with Bus(client_config, "nobody-home") as bus, pytest.raises(NoDaemon, match="no daemon answered on groundling/nobody-home/task"):
        submit(bus, TaskRequest(tree="demo"), connect_timeout=0.5)


@pytest.mark.slow
def test_daemon_and_task_submit_processes(tmp_path):
    """The README's main job in miniature: two processes joined only by zenoh."""
    server, client = bus_pair()
    robot = f"proc-{uuid.uuid4().hex[:8]}"
    (tmp_path / "server.yaml").write_text(json.dumps({"robot": robot, "tick_rate_hz": 100, "bus": vars(server)}))
    (tmp_path / "client.yaml").write_text(json.dumps({"robot": robot, "bus": vars(client)}))
    daemon = subprocess.Popen(
        groundling_cmd("daemon", "--config", str(tmp_path / "server.yaml")),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=dict(os.environ),
    )
    try:
        ok = run_cli("task", "submit", "demo", "--wait", "--json", "--config", str(tmp_path / "client.yaml"), "--connect-timeout", "15")
        assert ok.returncode == 0, ok.stderr
        assert json.loads(ok.stdout.splitlines()[-1])["state"] == "succeeded"
        assert "succeeded" in ok.stderr
        refused = run_cli("task", "submit", "missing-tree", "--wait", "--config", str(tmp_path / "client.yaml"))
        assert refused.returncode == 2 and "unknown tree 'missing-tree'" in refused.stderr
        failed = run_cli("task", "submit", "demo", "--wait", "--set", "/demo/error=overheated", "--config", str(tmp_path / "client.yaml"))
        assert failed.returncode == 1 and "'no errors' failed" in failed.stderr
    finally:
        daemon.send_signal(signal.SIGTERM)
        out, err = daemon.communicate(timeout=20)
    assert daemon.returncode == 0, err
    assert "robot: Calibrated. Demo complete." in out
    assert "daemon stopped after 2 task(s)" in err
