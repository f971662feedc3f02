"""The command line as a user meets it: exit codes, JSON on the last line, one-line errors, clean stops."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest
from conftest import REPO, groundling_cmd, install_fake_plugin, run_cli

SLOW_PLUGIN = """
import os
import py_trees
from groundling import hookimpl

class Hold(py_trees.behaviour.Behaviour):
    '''Holds a pose until stopped; records its lifecycle in files.'''
    def __init__(self, name, marker):
        super().__init__(name)
        self.marker = marker

    def initialise(self):
        open(self.marker + ".started", "w").close()

    def update(self):
        return py_trees.common.Status.RUNNING

    def terminate(self, new_status):
        with open(self.marker + ".terminated", "w") as f:
            f.write(str(new_status))

@hookimpl
def groundling_behaviours():
    return {"hold": Hold}
"""


def _json(result: subprocess.CompletedProcess[str]) -> dict:
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_run_success_prints_status_and_node_statuses(write):
    tree = write("ok.yaml", "name: ok\nroot:\n  sequence:\n    - set: /a\n      value: 1\n    - check: /a\n      equals: 1\n")
    result = run_cli("run", str(tree), "--json")
    assert result.returncode == 0, result.stderr
    report = _json(result)
    assert report["status"] == "success" and report["tree"] == "ok"
    assert [n["status"] for n in report["nodes"]] == ["success", "success", "success"]


def test_run_failure_exits_1_with_a_reason(write):
    tree = write("no.yaml", "name: nope\nroot:\n  check: /colour\n  equals: blue\n")
    result = run_cli("run", str(tree), "--json")
    assert result.returncode == 1
    assert _json(result)["status"] == "failure"
    assert "nope: failure: 'check /colour == \"blue\"' failed" in result.stderr


def test_set_values_are_read_as_yaml(write):
    tree = write("n.yaml", "name: n\nroot:\n  sequence:\n    - check: /task/n\n      equals: 3\n    - check: /task/text\n      equals: put it in the bin\n")
    ok = run_cli("run", str(tree), "--set", "task/n=3", "--set", "/task/text=put it in the bin")
    assert ok.returncode == 0, ok.stderr
    assert run_cli("run", str(tree), "--set", "task/n=three", "--set", "/task/text=x").returncode == 1


@pytest.mark.parametrize(
    "args, reason",
    [
        (("run", "nowhere.yaml"), "groundling: error: nowhere.yaml: no such tree file or shipped tree"),
        (("run", "demo", "--set", "novalue"), "groundling: error: --set expects KEY=VALUE, got 'novalue'"),
        (("run", "demo", "--rate", "-1"), "groundling: error: --rate must be >= 0, got -1"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, reason):
    result = run_cli(*args)
    assert result.returncode == 2
    assert result.stderr.strip() == reason


def test_invalid_tree_exits_2_with_file_and_line(write, tmp_path):
    tree = write("bad.yaml", "name: bad\nroot:\n  sequence:\n    - do: nobody.nothing\n")
    for command in ("run", "validate"):
        result = run_cli(command, "bad.yaml", cwd=tmp_path)
        assert result.returncode == 2
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("groundling: error: bad.yaml:4: unknown behaviour 'nobody.nothing'")
    assert tree.exists()


def test_validate_and_tree_show(write, tmp_path):
    tree = write("t.yaml", "name: tidy\nroot:\n  selector:\n    - check: /done\n      exists: true\n    - say: tidying\n")
    valid = run_cli("validate", str(tree), "--json")
    assert valid.returncode == 0 and _json(valid) | {"file": None} == {"valid": True, "name": "tidy", "nodes": 3, "file": None}
    dot = tmp_path / "t.dot"
    shown = run_cli("tree", "show", str(tree), "--dot", str(dot))
    assert shown.returncode == 0, shown.stderr
    assert "check /done exists" in shown.stdout and 'say "tidying"' in shown.stdout
    assert dot.read_text().lstrip().startswith("digraph")


def test_shipped_trees_are_found_by_name():
    result = run_cli("validate", "demo")
    assert result.returncode == 0, result.stderr
    assert "'demo'" in result.stdout


def test_bad_config_is_bad_input(write):
    config = write("c.yaml", "robot: gambit\nbus:\n  mode: peer\n  lisen: []\n")
    result = run_cli("plugins", "--config", str(config))
    assert result.returncode == 2
    assert (
        result.stderr.strip()
        == f"groundling: error: {config}: bus: unknown setting 'lisen'; expected one of: acl, auth, connect, insecure, listen, mode, multicast_interface, multicast_scouting, tls, zenoh"
    )


def test_console_ask_reads_the_answer_from_standard_input(write):
    tree = write(
        "ask.yaml",
        """
        name: ask
        root:
          sequence:
            - do: console.ask
              with: {prompt: "Which colour?", key: /task/colour}
            - say: "You said {/task/colour}."
    """,
    )
    result = run_cli("run", str(tree), input="blue\n")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ["robot asks: Which colour?", "robot: You said blue."]
    closed = run_cli("run", str(tree), input="")
    assert closed.returncode == 1 and "no answer: standard input is closed" in closed.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_run_and_terminates_running_behaviours(tmp_path, write, sig):
    site = tmp_path / "site"
    install_fake_plugin(site, "hold-plugin", "groundling.actuators", "holder", "holder_plugin", SLOW_PLUGIN)
    marker = tmp_path / "hold"
    tree = write("hold.yaml", f"name: hold\nroot:\n  parallel:\n    - do: holder.hold\n      with: {{marker: {str(marker)!r}}}\n    - wait: 60\n")
    env = {"PYTHONPATH": str(site)}
    import os

    proc = subprocess.Popen(
        groundling_cmd("run", str(tree), "--json"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, **env}, cwd=REPO
    )
    try:
        deadline = time.monotonic() + 90  # the start-up (importing every plugin) is slow on a loaded machine; ends as soon as started
        while not (tmp_path / "hold.started").exists():
            assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read() if proc.poll() is not None else "not started"
            time.sleep(0.05)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:  # a failed wait must not leave the run (and its 60 s wait) behind
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    report = json.loads(out.strip().splitlines()[-1])
    assert report["status"] == "interrupted"
    assert (tmp_path / "hold.terminated").read_text() == "Status.INVALID"


def test_show_draws_the_live_tree_on_standard_error(write):
    tree = write("s.yaml", "name: s\nroot:\n  sequence:\n    - wait: 0.05\n    - say: done\n")
    result = run_cli("run", str(tree), "--show")
    assert result.returncode == 0
    assert "--- tick 1 ---" in result.stderr and "wait 0.05s" in result.stderr
    assert result.stdout.strip() == "robot: done"  # the drawing never pollutes standard output


def test_an_empty_set_key_is_bad_input():
    result = run_cli("run", "demo", "--set", "/=x")
    assert result.returncode == 2 and "--set expects KEY=VALUE" in result.stderr


def test_a_file_a_command_cannot_write_is_one_line_exit_2(tmp_path):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    done = run_cli("tree", "show", "demo", "--dot", str(taken))
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"groundling: error: {taken}"), done.stderr
    assert (taken / "notes.txt").read_text() == "mine"
