"""Every node form of the YAML tree language, loaded and ticked to its end."""

from __future__ import annotations

import threading
import time

import py_trees
import pytest

from groundling.trees.loader import load_tree
from groundling.trees.runner import TreeRunner


@pytest.fixture
def run(runtime, write):
    """Write a tree, load it with the probe plugin's behaviours, run it; returns the RunResult."""

    def _run(text: str, blackboard: dict | None = None, name: str = "tree.yaml"):
        path = write(name, text)
        tree = load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
        return TreeRunner(tree, runtime, rate_hz=0).run(blackboard)

    return _run


def test_sequence_runs_children_in_order_and_stops_at_a_failure(run, journal):
    ok = run("""
        name: t
        root:
          sequence:
            - do: probe.record
              with: {label: a}
            - do: probe.record
              with: {label: b}
    """)
    assert ok.status == "success" and journal.events == ["a", "b"]
    journal.events.clear()
    bad = run("""
        name: t
        root:
          sequence:
            - do: probe.record
              with: {label: a}
            - fail
            - do: probe.record
              with: {label: never}
    """)
    assert bad.status == "failure" and journal.events == ["a"]
    assert "'fail' failed" in bad.reason and "tree.yaml:6" in bad.reason


def test_sequence_has_memory_by_default(run, journal):
    result = run("""
        name: t
        root:
          sequence:
            - do: probe.record
              with: {label: once}
            - do: probe.busy
              with: {ticks: 3}
    """)
    assert result.status == "success"
    assert journal.events == ["once", "busy done"]  # the first child is not re-ticked while the second runs


def test_selector_takes_the_first_success(run, journal):
    assert (
        run("""
        name: t
        root:
          selector:
            - fail
            - do: probe.record
              with: {label: second}
            - do: probe.record
              with: {label: third}
    """).status
        == "success"
    )
    assert journal.events == ["second"]
    assert run("name: t\nroot:\n  selector: [fail, fail]\n").status == "failure"


def test_parallel_policies(run, journal):
    both = run("""
        name: t
        root:
          parallel:
            - do: probe.busy
              with: {ticks: 2, label: short}
            - do: probe.busy
              with: {ticks: 4, label: long}
          policy: all
    """)
    assert both.status == "success" and journal.events == ["short done", "long done"]
    journal.events.clear()
    one = run("""
        name: t
        root:
          parallel:
            - do: probe.busy
              with: {ticks: 2, label: short}
            - do: probe.busy
              with: {label: endless}
          policy: one
    """)
    assert one.status == "success"
    assert journal.events == ["short done", "endless terminated"]  # the loser is stopped cleanly


def test_retry_gives_a_flaky_child_its_attempts(run):
    text = """
        name: t
        root:
          retry:
            do: probe.flaky
            with: {fail_times: 2}
          times: {times}
    """
    assert run(text.replace("{times}", "3")).status == "success"
    assert run(text.replace("{times}", "2")).status == "failure"


def test_repeat_runs_its_child_n_times(run, journal):
    result = run("""
        name: t
        root:
          repeat:
            do: probe.record
            with: {label: tick}
          times: 3
    """)
    assert result.status == "success" and journal.events == ["tick"] * 3


def test_timeout_fails_a_child_that_runs_too_long(run, journal):
    result = run("""
        name: t
        root:
          timeout:
            do: probe.busy
          seconds: 0.05
    """)
    assert result.status == "failure"
    assert journal.events == ["busy terminated"]


def test_invert_succeed_and_fail(run):
    assert run("name: t\nroot:\n  invert: fail\n").status == "success"
    assert run("name: t\nroot:\n  invert: {succeed: {}}\n").status == "failure"
    assert run("name: t\nroot: succeed\n").status == "success"
    assert run("name: t\nroot: {fail: null}\n").status == "failure"


def test_wait_takes_its_time(run):
    started = time.monotonic()
    assert run("name: t\nroot:\n  wait: 0.1\n").status == "success"
    assert time.monotonic() - started >= 0.1


def test_set_and_check(run):
    result = run("""
        name: t
        root:
          sequence:
            - set: /task/colour
              value: blue
            - check: /task/colour
              equals: blue
            - check: task/colour      # the leading slash is optional
              exists: true
            - check: /task/size
              exists: false
    """)
    assert result.status == "success"
    assert py_trees.blackboard.Blackboard.get("/task/colour") == "blue"
    assert run("name: t\nroot:\n  check: /task/colour\n  equals: red\n").status == "failure"
    assert run("name: t\nroot:\n  check: /task/missing\n  exists: true\n").status == "failure"


def test_blackboard_initial_values_and_overrides(run):
    text = """
        name: t
        blackboard:
          /task/count: 2
        root:
          check: /task/count
          equals: 3
    """
    assert run(text).status == "failure"
    assert run(text, blackboard={"task/count": 3}).status == "success"


def test_say_goes_through_dialogue_plugins_with_placeholders(run, journal):
    result = run("""
        name: t
        blackboard:
          /task/object: the red cube
        root:
          sequence:
            - say: "I will pick up {/task/object}."
            - say: "Unknown {/nothing} stays as written."
    """)
    assert result.status == "success"
    assert journal.said == ["I will pick up the red cube.", "Unknown {/nothing} stays as written."]


def test_subtree_includes_relative_to_the_including_file(run, write, journal):
    write(
        "sub/common/greet.yaml",
        """
        name: greet
        blackboard:
          /task/who: subtree default
          /task/extra: from subtree
        root:
          sequence:
            - do: probe.record
              with: {label: greeted}
            - say: "hello {/task/who} {/task/extra}"
    """,
    )
    result = run(
        """
        name: main
        blackboard:
          /task/who: outer value
        root:
          sequence:
            - subtree: common/greet.yaml
            - subtree: common/greet.yaml
              name: again
    """,
        name="sub/main.yaml",
    )
    assert result.status == "success"
    assert journal.events == ["greeted", "greeted"]
    assert journal.said == ["hello outer value from subtree"] * 2  # the including file's values win
    assert [n.name for n in result.nodes if n.form == "subtree"] == ["greet", "again"]


def test_node_names_and_last_statuses_are_reported(run):
    result = run("""
        name: t
        root:
          selector:
            - fail:
              name: first try
            - succeed:
              name: fallback
          name: choose
    """)
    assert [(n.name, n.status, n.depth) for n in result.nodes] == [
        ("choose", "success", 0),
        ("first try", "failure", 1),
        ("fallback", "success", 1),
    ]
    assert result.nodes[1].source.endswith("tree.yaml:4")


def test_a_raising_behaviour_ends_the_run_as_an_error_naming_the_node(run):
    result = run("""
        name: t
        root:
          sequence:
            - succeed
            - do: probe.explode
              name: igniter
    """)
    assert result.status == "error"
    assert "igniter" in result.reason and "RuntimeError: gripper on fire" in result.reason


def test_runs_never_edit_the_files_values(runtime, write):
    path = write(
        "t.yaml",
        """
        name: t
        blackboard:
          /task/items: [1, 2]
        root:
          set: /task/more
          value: [a]
    """,
    )
    tree = load_tree(path, runtime.behaviours())
    TreeRunner(tree, runtime, rate_hz=0).run()
    py_trees.blackboard.Blackboard.get("/task/items").append(3)
    py_trees.blackboard.Blackboard.get("/task/more").append("b")
    TreeRunner(tree, runtime, rate_hz=0).run()
    assert py_trees.blackboard.Blackboard.get("/task/items") == [1, 2]
    assert py_trees.blackboard.Blackboard.get("/task/more") == ["a"]


def test_nodes_stopped_while_running_are_reported_as_stopped(run):
    result = run("""
        name: t
        root:
          parallel:
            - succeed
            - do: probe.busy
          policy: one
    """)
    assert result.status == "success"
    assert [(n.form, n.status) for n in result.nodes] == [("parallel", "success"), ("succeed", "success"), ("do", "stopped")]


def test_a_behaviour_raising_while_stopped_is_reported_and_the_rest_still_stop(runtime, write, journal):
    stop = threading.Event()

    class Stubborn(py_trees.behaviour.Behaviour):
        def update(self):
            stop.set()  # stopped while running, after its first tick however slow the machine
            return py_trees.common.Status.RUNNING

        def terminate(self, new_status):
            if new_status == py_trees.common.Status.INVALID:
                raise OSError("brake stuck")

    registry = {**runtime.behaviours(), "probe.stubborn": Stubborn}
    path = write("t.yaml", "name: t\nroot:\n  parallel:\n    - do: probe.stubborn\n    - do: probe.busy\n")
    runner = TreeRunner(load_tree(path, registry), runtime, rate_hz=100, stop=stop)
    result = runner.run()
    assert result.status == "error" and "OSError while stopping: brake stuck" in result.reason
    assert journal.events == ["busy terminated"]


def test_override_keys_with_dots_are_refused(runtime, write):
    tree = load_tree(write("t.yaml", "name: t\nroot: succeed\n"), runtime.behaviours())
    result = TreeRunner(tree, runtime, rate_hz=0).run({"/task/v1.2": 1})
    assert result.status == "error" and "may not contain '.'" in result.reason
