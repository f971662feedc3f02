"""What a task may name (names and inline trees, never paths), what its events may say, and ids that run once.

The daemon answers any peer on the network, so these are the requests an
attacker would send: paths to secret files, ``..``, huge inline trees, the
same id many times at once. Requests are built as a client would, and also
framed by hand where the client itself would refuse them, since a peer need
not use our client.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
import typing
import uuid
from pathlib import Path

import pytest
from conftest import bus_pair, run_cli

from groundling.bus import keys
from groundling.bus.codec import decode, encode
from groundling.bus.messages import MAX_REASON, MAX_TREE_TEXT, TaskEvent, TaskRequest, tree_name_problem
from groundling.bus.session import Bus
from groundling.config import Config
from groundling.daemon import Daemon
from groundling.resources import find_named_tree
from groundling.taskclient import submit

SECRETS = ["/etc/passwd", "/proc/self/environ", "../../x", "..", "trees/../../etc/passwd", "~root/.ssh/id_rsa", "C:\\Windows\\win.ini", "/etc/hostname"]


class Served(typing.NamedTuple):
    daemon: Daemon
    client: Bus
    stop: threading.Event
    thread: threading.Thread
    folder: Path


@pytest.fixture
def served(runtime, tmp_path) -> typing.Iterator[Served]:
    """A daemon on a worker thread (probe plugin, trees in tmp_path/trees) and a client bus connected to it."""
    server_bus, client_bus = bus_pair()
    robot = f"safe-{uuid.uuid4().hex[:8]}"
    folder = tmp_path / "trees"
    folder.mkdir()
    runtime.config = Config(robot=robot, bus=server_bus, trees_path=[str(folder)], tick_rate_hz=200)
    stop = threading.Event()
    daemon = Daemon(runtime, stop)
    thread = threading.Thread(target=daemon.serve, daemon=True)
    thread.start()
    assert daemon.ready.wait(10)
    client = Bus(client_bus, robot).open()
    yield Served(daemon, client, stop, thread, folder)
    stop.set()
    thread.join(10)
    client.close()


def framed(tree: str = "", tree_text: str = "", task_id: str | None = None) -> bytes:
    """A task_request frame holding exactly these fields, as a peer not using our client could send it."""
    payload = encode(TaskRequest(tree="placeholder", id=task_id or uuid.uuid4().hex[:12]))
    edited = payload.replace(b'"tree":"placeholder"', f'"tree":{json.dumps(tree)}'.encode()).replace(
        b'"tree_text":""', f'"tree_text":{json.dumps(tree_text)}'.encode()
    )
    header = edited[8:]  # no arrays: all of it is the JSON header
    return edited[:4] + len(header).to_bytes(4, "little") + header


def ask(served: Served, payload: bytes) -> TaskEvent:
    replies = served.client.query(keys.TASK, payload, wait_for_answer=5)
    assert replies, "the daemon did not answer"
    return decode(replies[0][1], TaskEvent)


def secret_text() -> list[str]:
    """Pieces of files an attacker would like to read, that no event may ever contain: whole passwd fields, the host name."""
    pieces = []
    with contextlib.suppress(OSError):
        pieces += [":".join(line.split(":")[:3]) for line in Path("/etc/passwd").read_text().splitlines()[:20]]
    with contextlib.suppress(OSError):
        pieces.append(Path("/etc/hostname").read_text().strip())
    return [p for p in pieces if len(p) >= 6]


# -- names, never paths ---------------------------------------------------------------


@pytest.mark.parametrize("name", SECRETS)
def test_a_path_cannot_name_a_tree_even_for_the_client(name):
    assert tree_name_problem(name)
    with pytest.raises(ValueError, match=r"not a path|may hold only"):
        TaskRequest(tree=name)


@pytest.mark.parametrize("name", SECRETS)
def test_the_daemon_refuses_paths_in_one_line_quoting_no_file(served, name):
    event = ask(served, (framed(tree=name)))
    assert event.state == "failed" and event.bad_input
    assert "\n" not in event.reason and len(event.reason) <= MAX_REASON
    assert "not a path" in event.reason or "may hold only" in event.reason
    for word in secret_text():
        assert word not in event.reason
    assert sum(served.daemon.runtime.bus.dropped.values()) >= 1  # refused while decoding, before any file is touched


def test_overlong_and_odd_names_are_refused():
    assert "longer than 64" in tree_name_problem("a" * 65)
    assert tree_name_problem(".hidden") and tree_name_problem("a b") and tree_name_problem("")
    assert not tree_name_problem("pick_and_place") and not tree_name_problem("demo.yaml")


def test_a_named_tree_resolves_only_inside_its_folders(tmp_path):
    folder = tmp_path / "trees"
    folder.mkdir()
    (folder / "mine.yaml").write_text("name: mine\nroot: succeed\n")
    (tmp_path / "outside.yaml").write_text("name: outside\nroot: succeed\n")
    (folder / "escape.yaml").symlink_to(tmp_path / "outside.yaml")
    (folder / "secret").write_text("not a tree")
    assert find_named_tree("mine", [folder]) == (folder / "mine.yaml").resolve()
    assert find_named_tree("mine.yaml", [folder]) == (folder / "mine.yaml").resolve()
    assert find_named_tree("escape", [folder]) is None  # a symlink out of the folder is passed over
    assert find_named_tree("secret", [folder]) is None  # only .yaml files are trees
    assert find_named_tree("demo", [folder]) is not None  # the shipped trees come after the folders
    with pytest.raises(ValueError, match="not a path"):
        find_named_tree("../outside", [folder])


def test_a_tree_in_the_folders_runs_by_name_and_its_errors_name_it_not_the_folder(served):
    (served.folder / "ok.yaml").write_text("name: ok\nroot: succeed\n")
    (served.folder / "bad.yaml").write_text("name: bad\nroot:\n  retry: succeed\n")
    assert submit(served.client, TaskRequest(tree="ok"), wait=True, timeout=20).state == "succeeded"
    bad = submit(served.client, TaskRequest(tree="bad"), wait=True, timeout=20)
    assert bad.bad_input and bad.reason.startswith("bad.yaml:3:") and str(served.folder) not in bad.reason


# -- inline trees --------------------------------------------------------------------


def test_an_inline_tree_runs_with_its_blackboard(served, journal):
    text = "name: inline\nroot:\n  sequence:\n    - check: /task/n\n      equals: 3\n    - do: probe.record\n      with: {label: inline ran}\n"
    event = submit(served.client, TaskRequest(tree_text=text, blackboard={"/task/n": 3}), wait=True, timeout=20)
    assert event.state == "succeeded" and event.tree == "<inline inline>"
    assert journal.events == ["inline ran"]


def test_an_inline_tree_may_not_include_files(served):
    event = submit(served.client, TaskRequest(tree_text="name: x\nroot:\n  subtree: /etc/passwd\n"), wait=True, timeout=20)
    assert event.state == "failed" and event.bad_input and "not allowed in an inline tree" in event.reason


def test_a_file_sent_as_inline_text_is_not_echoed(served):
    text = Path("/etc/passwd").read_text(errors="replace") if Path("/etc/passwd").exists() else "root:x:0:0:root:/root:/bin/sh\n" * 40
    event = ask(served, encode(TaskRequest(tree_text=text[:MAX_TREE_TEXT])))
    assert event.state == "failed" and event.bad_input and len(event.reason) <= MAX_REASON
    assert "/bin/" not in event.reason and "root:x" not in event.reason


def test_an_inline_tree_over_the_limit_is_refused():
    with pytest.raises(ValueError, match="larger than"):
        TaskRequest(tree_text="#" * (MAX_TREE_TEXT + 1))


def test_an_oversized_inline_tree_framed_by_hand_is_refused_by_the_daemon(served):
    event = ask(served, (framed(tree="", tree_text="#" * (MAX_TREE_TEXT + 1))))
    assert event.state == "failed" and event.bad_input and ("larger than" in event.reason or "65536" in event.reason)


def test_every_reason_is_one_clipped_line(served):
    # an unknown tree among many: the list of available names is long, the reason stays bounded
    for k in range(80):
        (served.folder / f"tree_number_{k:03d}_with_a_long_name.yaml").write_text(f"name: t{k}\nroot: succeed\n")
    event = submit(served.client, TaskRequest(tree="missing"), wait=True, timeout=20)
    assert event.bad_input and event.reason.startswith("unknown tree 'missing'")
    assert len(event.reason) <= MAX_REASON and "\n" not in event.reason
    assert len(TaskEvent("x", "failed", reason="line\n" * 1000).reason) <= MAX_REASON


# -- ids run once -----------------------------------------------------------------------


def test_the_same_id_from_many_threads_at_once_runs_once(served, journal):
    (served.folder / "once.yaml").write_text("name: once\nroot:\n  do: probe.record\n  with: {label: ran}\n")
    payload = encode(TaskRequest(tree="once", id="same-id-1"))
    barrier = threading.Barrier(24)
    answers: list[TaskEvent] = []
    lock = threading.Lock()

    def direct() -> None:  # straight into accept, as zenoh's callback threads call it
        barrier.wait()
        event = served.daemon.accept(payload)
        with lock:
            answers.append(event)

    def over_the_bus(kind: int) -> None:
        barrier.wait()
        if kind % 2:
            served.client.put(keys.TASK, payload)
        else:
            event = ask(served, payload)
            with lock:
                answers.append(event)

    threads = [threading.Thread(target=direct) for _ in range(16)] + [threading.Thread(target=over_the_bus, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    deadline = time.monotonic() + 10
    while (served.daemon.latest("same-id-1") is None or not served.daemon.latest("same-id-1").final) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)  # any second run would have started by now
    assert served.daemon.latest("same-id-1").state == "succeeded"
    assert journal.events == ["ran"]
    assert len(answers) == 20 and {a.id for a in answers} == {"same-id-1"}
    assert {a.state for a in answers} <= {"queued", "running", "succeeded"}
    assert served.daemon.completed == 1


def test_a_repeated_id_gets_the_first_ones_latest_event_not_a_new_run(served, journal):
    (served.folder / "once.yaml").write_text("name: once\nroot:\n  do: probe.record\n  with: {label: ran}\n")
    (served.folder / "other.yaml").write_text("name: other\nroot:\n  do: probe.record\n  with: {label: other}\n")
    first = submit(served.client, TaskRequest(tree="once", id="again-1"), wait=True, timeout=20)
    again = submit(served.client, TaskRequest(tree="other", id="again-1"), wait=True, timeout=20)  # same id, other tree
    assert first.state == again.state == "succeeded" and again.tree == "once"
    assert journal.events == ["ran"]


# -- the client -------------------------------------------------------------------------


def test_task_submit_sends_a_file_inline_and_refuses_missing_paths(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("#" * (MAX_TREE_TEXT + 10))
    refused = run_cli("task", "submit", str(big), "--connect-timeout", "0.1")
    assert refused.returncode == 2 and "larger than an inline tree may be" in refused.stderr
    missing = run_cli("task", "submit", "../../x", "--connect-timeout", "0.1")
    assert missing.returncode == 2 and "no such file" in missing.stderr
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"name: x\nroot: \xff\xfe\n")
    assert "not UTF-8" in run_cli("task", "submit", str(binary), "--connect-timeout", "0.1").stderr


@pytest.mark.slow
def test_task_submit_file_runs_inline_on_a_daemon_in_another_folder(tmp_path):
    """The daemon runs in another folder and never opens the client's file: the text travels."""
    import signal
    import subprocess

    from conftest import REPO, groundling_cmd

    server, client = bus_pair()
    robot = f"inline-{uuid.uuid4().hex[:8]}"
    (tmp_path / "server.yaml").write_text(json.dumps({"robot": robot, "tick_rate_hz": 100, "bus": vars(server)}))
    (tmp_path / "client.yaml").write_text(json.dumps({"robot": robot, "bus": vars(client)}))
    elsewhere = tmp_path / "client_side"
    elsewhere.mkdir()
    (elsewhere / "greet.yaml").write_text("name: greet\nroot:\n  check: /task/who\n  equals: Ada\n")
    daemon = subprocess.Popen(
        groundling_cmd("daemon", "--config", str(tmp_path / "server.yaml")),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=dict(os.environ),
    )
    try:
        ok = run_cli(
            "task",
            "submit",
            "greet.yaml",
            "--wait",
            "--json",
            "--set",
            "/task/who=Ada",
            "--config",
            str(tmp_path / "client.yaml"),
            "--connect-timeout",
            "15",
            cwd=elsewhere,
        )
        assert ok.returncode == 0, ok.stderr
        assert json.loads(ok.stdout.splitlines()[-1])["state"] == "succeeded"
    finally:
        daemon.send_signal(signal.SIGTERM)
        _, err = daemon.communicate(timeout=20)
    assert daemon.returncode == 0, err


def test_a_huge_tree_with_long_names_still_ends_with_a_sendable_event(served):
    """3,000 behaviours with 300-character names (a file under the 1 MiB limit): the final event lists a bounded,
    clipped node table, where the whole table would not fit the codec's 1 MiB header."""
    long = "n" * 300
    children = [{"succeed": None, "name": f"{long}{i}"} for i in range(3000)]
    (served.folder / "wide.yaml").write_text(json.dumps({"name": "wide", "root": {"sequence": children}}))
    event = submit(served.client, TaskRequest(tree="wide"), wait=True, connect_timeout=5, timeout=60)
    assert event.state == "succeeded", event.reason
    assert 0 < len(event.nodes) <= 2000
    assert max(len(n["name"]) for n in event.nodes) <= 120
    assert len(encode(event)) < 1 << 20
