"""``groundling tree show`` lists the blackboard keys each node reads and writes, from its py_trees clients.

Also: the core nodes (say, check ... exists: false), the tree file's initial values
and the console's ask declare their keys through clients, so what is shown is
what py_trees itself enforces.
"""

from __future__ import annotations

import json

import py_trees
import pytest
from conftest import REPO, run_cli
from py_trees.common import Access, Status

from groundling.cli.trees import INITIAL_VALUES, key_users, tree_description, tree_text
from groundling.plugins.dialogue.console import Ask
from groundling.trees.loader import KeyAccess, key_access, load_tree
from groundling.trees.nodes import CheckAbsent, Say, placeholder_keys, render
from groundling.trees.runner import TreeRunner


class Tally(py_trees.behaviour.Behaviour):
    """Reads ``source``, writes ``target`` and owns ``log`` exclusively, as a plugin behaviour would declare them."""

    def __init__(self, name: str, source: str, target: str, log: str = "/tally/log") -> None:
        super().__init__(name)
        self.source, self.target, self.log = source, target, log
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=source, access=Access.READ)
        self.bb.register_key(key=target, access=Access.WRITE)
        self.bb.register_key(key=log, access=Access.EXCLUSIVE_WRITE)

    def update(self) -> Status:
        self.bb.set(self.target, self.bb.get(self.source) + 1)
        self.bb.set(self.log, f"counted to {self.bb.get(self.target)}")
        return Status.SUCCESS


TALLY_TREE = """\
name: tally
blackboard:
  /tally/start: 41
root:
  sequence:
    - do: test.tally
      with: {source: /tally/start, target: /tally/count}
      name: count
    - check: /tally/count
      equals: 42
    - check: /tally/missing
      exists: false
    - say: "Counted to {/tally/count}; {/tally/log}."
"""


@pytest.fixture
def tally(write):
    return load_tree(write("tally.yaml", TALLY_TREE), {"test.tally": Tally})


def test_key_access_reads_the_behaviours_clients(tally):
    by_name = {node.name: key_access(node) for _, node in tally.nodes()}
    assert by_name["count"] == KeyAccess(reads=("/tally/start",), writes=("/tally/count",), exclusive=("/tally/log",))
    assert by_name["check /tally/count == 42"] == KeyAccess(reads=("/tally/count",))
    assert by_name["check /tally/missing absent"] == KeyAccess(reads=("/tally/missing",))
    assert by_name['say "Counted to {/tally/count}; {/tally/log}."'] == KeyAccess(reads=("/tally/count", "/tally/log"))
    assert not by_name["sequence"]  # a composite touches no key


def test_tree_text_lists_each_nodes_keys_under_it_and_who_touches_each_key(tally):
    text = tree_text(tally)
    lines = text.splitlines()
    count = next(i for i, line in enumerate(lines) if line.endswith(" count"))
    assert lines[count + 1].strip() == "reads: /tally/start"
    assert lines[count + 2].strip() == "writes: /tally/count"
    assert lines[count + 3].strip() == "writes (exclusive): /tally/log"
    assert "  /tally/start: 41" in lines
    users = key_users(tally)
    assert users["/tally/start"] == {"readers": ["count"], "writers": [INITIAL_VALUES]}
    assert users["/tally/count"] == {"readers": ["check /tally/count == 42", 'say "Counted to {/tally/count}; {/tally/log}."'], "writers": ["count"]}
    assert users["/tally/log"]["writers"] == ["count"]
    assert list(users) == sorted(users)


def test_tree_description_is_json_with_nodes_in_order(tally):
    described = json.loads(json.dumps(tree_description(tally)))
    assert described["name"] == "tally" and described["blackboard"] == {"/tally/start": 41}
    forms = [(n["depth"], n["form"]) for n in described["nodes"]]
    assert forms == [(0, "sequence"), (1, "do"), (1, "check"), (1, "check"), (1, "say")]
    count = described["nodes"][1]
    assert (count["reads"], count["writes"], count["exclusive"]) == (["/tally/start"], ["/tally/count"], ["/tally/log"])
    assert count["source"].endswith("tally.yaml:6")


def test_the_declared_keys_are_the_ones_the_run_uses(tally, runtime, journal):
    result = TreeRunner(tally, runtime, rate_hz=0).run()
    assert result.status == "success", result.reason
    assert journal.said == ["Counted to 42; counted to 42."]
    metadata = py_trees.blackboard.Blackboard.metadata
    clients = py_trees.blackboard.Blackboard.clients  # unique id -> client name
    initial = [uid for uid, name in clients.items() if name == "tally initial values"]
    assert len(initial) == 1 and metadata["/tally/start"].write == set(initial)
    tally.release()
    assert "tally initial values" not in py_trees.blackboard.Blackboard.clients.values()


def test_an_undeclared_key_cannot_be_read():
    say = Say("say", "{/a/b} and {/a/c.real}")
    assert key_access(say).reads == ("/a/b", "/a/c")
    py_trees.blackboard.Blackboard.set("/a/c", 3)
    assert render("{/a/b} and {/a/c.real}", say.bb) == "{/a/b} and 3"
    with pytest.raises(AttributeError):
        render("{/not/declared}", say.bb)


def test_placeholder_keys_once_each_in_order():
    assert placeholder_keys("{/x/y} {/a} {/x/y.z} {not/a/key} {/b }") == ["/x/y", "/a"]


def test_check_absent_reads_through_its_client():
    check = CheckAbsent("absent", "/task/done")
    assert key_access(check) == KeyAccess(reads=("/task/done",))
    check.tick_once()
    assert check.status == Status.SUCCESS
    py_trees.blackboard.Blackboard.set("/task/done", False)  # set but false is still present
    check.tick_once()
    assert check.status == Status.FAILURE


def test_console_ask_declares_its_prompt_keys_and_its_answer_key():
    ask = Ask("ask", prompt="Is {/task/object} the one, {/task/name}?", key="task/answer")
    assert key_access(ask) == KeyAccess(reads=("/task/name", "/task/object"), writes=("/task/answer",))


def test_an_exclusive_key_in_the_initial_values_is_refused_in_one_line(write, runtime):
    tree = load_tree(
        write("t.yaml", "name: t\nblackboard:\n  /tally/log: none\nroot:\n  do: test.tally\n  with: {source: /s, target: /t}\n"), {"test.tally": Tally}
    )
    result = TreeRunner(tree, runtime, rate_hz=0).run()
    assert result.status == "error" and result.reason.startswith("blackboard key '/tally/log' cannot be set before the run")
    assert "\n" not in result.reason


@pytest.mark.slow
def test_tree_show_on_a_shipped_tree_lists_keys_as_text_and_json():
    shown = run_cli("tree", "show", "demo")
    assert shown.returncode == 0, shown.stderr
    lines = shown.stdout.splitlines()
    hello = next(i for i, line in enumerate(lines) if 'say "Hello, I am {/demo/robot}' in line)
    assert lines[hello + 1].strip() == "reads: /demo/robot"
    assert any(line.strip() == "writes: /demo/calibrated" for line in lines)  # from the included subtree
    described = json.loads(run_cli("tree", "show", str(REPO / "trees" / "demo.yaml"), "--json").stdout.splitlines()[-1])
    assert described["keys"]["/demo/calibrated"]["writers"] == ["set /demo/calibrated"]
    assert described["keys"]["/demo/robot"]["writers"] == [INITIAL_VALUES]
    assert [n["name"] for n in described["nodes"]] == [node.name for _, node in load_tree(REPO / "trees" / "demo.yaml").nodes()]
