"""A long-running daemon leaves nothing behind in py_trees' process-wide blackboard registry per task."""

from __future__ import annotations

import py_trees
from test_task_safety import served  # noqa: F401 - the daemon-on-a-thread fixture

from groundling.bus.messages import TaskRequest
from groundling.taskclient import submit
from groundling.trees.loader import load_tree_text
from groundling.trees.runner import TreeRunner

TREE = """\
name: bb
root:
  sequence:
    - set: /task/x
      value: 1
    - check: /task/x
      equals: 1
    - check: /task/y
      exists: false
"""


def test_a_released_tree_takes_its_blackboard_clients_out_of_the_registry(runtime):
    before = len(py_trees.blackboard.Blackboard.clients)
    tree = load_tree_text(TREE, runtime.behaviours(), {})
    assert len(py_trees.blackboard.Blackboard.clients) > before
    assert TreeRunner(tree, runtime, rate_hz=0).run({}).status == "success"
    tree.release()
    tree.release()  # twice is harmless
    assert len(py_trees.blackboard.Blackboard.clients) == before


def test_the_daemon_releases_every_tasks_tree(served):  # noqa: F811
    (served.folder / "bb.yaml").write_text(TREE)
    assert submit(served.client, TaskRequest(tree="bb"), wait=True, connect_timeout=5, timeout=30).state == "succeeded"
    before = len(py_trees.blackboard.Blackboard.clients)
    for _ in range(30):
        event = submit(served.client, TaskRequest(tree="bb"), wait=True, connect_timeout=5, timeout=30)
        assert event.state == "succeeded", event.reason
    assert len(py_trees.blackboard.Blackboard.clients) == before
