"""Every class of loader error: one line, starting FILE:LINE:, saying what was expected."""

from __future__ import annotations

import pytest

from groundling.trees.errors import TreeError
from groundling.trees.loader import load_tree

# (case id, tree text, line of the error, words the message must contain)
CASES = [
    ("invalid-yaml", "name: t\nroot: [unclosed\n", 3, ["invalid YAML"]),
    ("not-a-mapping", "- just\n- a list\n", 1, ["expected a mapping with keys"]),
    ("missing-name", "root: succeed\n", 1, ["expected 'name:'"]),
    ("name-is-a-yaml-bool", "name: no\nroot: succeed\n", 1, ["got bool False (quote it)"]),
    ("empty-node", "name: t\nroot:\n  sequence:\n    - {}\n", 4, ["empty node"]),
    ("unhashable-policy", "name: t\nroot:\n  parallel: [succeed]\n  policy: [all]\n", 4, ["'policy' expects all or one"]),
    ("nan-seconds", "name: t\nroot:\n  timeout: succeed\n  seconds: .nan\n", 4, ["'seconds' expects a number"]),
    ("infinite-wait", "name: t\nroot:\n  wait: .inf\n", 3, ["'wait' expects a number"]),
    ("with-empty-list", "name: t\nroot:\n  do: probe.record\n  with: []\n", 4, ["'with' expects a mapping"]),
    ("unknown-top-key", "name: t\nroots: succeed\n", 2, ["unknown top-level key 'roots'", "did you mean 'root'"]),
    ("missing-root", "name: t\n", 1, ["expected 'root:'"]),
    ("unknown-form", "name: t\nroot:\n  sequense: [succeed]\n", 3, ["unknown node form 'sequense'", "did you mean 'sequence'"]),
    ("behaviour-as-form", "name: t\nroot:\n  probe.record: {}\n", 3, ["did you mean 'do: probe.record'"]),
    ("scalar-node", "name: t\nroot:\n  sequence:\n    - succeed\n    - maybe\n", 5, ["expected a node", "str 'maybe'"]),
    ("two-forms", "name: t\nroot:\n  do: probe.record\n  say: hi\n", 4, ["one node per mapping"]),
    ("unknown-attribute", "name: t\nroot:\n  retry: succeed\n  tims: 3\n", 4, ["unknown key 'tims'", "'retry'", "did you mean 'times'"]),
    ("missing-attribute", "name: t\nroot:\n  retry: succeed\n", 3, ["needs 'times:'"]),
    ("bad-times", "name: t\nroot:\n  repeat: succeed\n  times: three\n", 4, ["'times' expects an integer >= 1", "'three'"]),
    ("zero-times", "name: t\nroot:\n  retry: succeed\n  times: 0\n", 4, ["'times' expects an integer >= 1"]),
    ("bad-seconds", "name: t\nroot:\n  timeout: succeed\n  seconds: -1\n", 4, ["'seconds' expects a number >= 0"]),
    ("bad-wait", "name: t\nroot:\n  wait: soon\n", 3, ["'wait' expects a number"]),
    ("children-not-list", "name: t\nroot:\n  sequence: succeed\n", 3, ["'sequence' expects a list of at least one node"]),
    ("empty-children", "name: t\nroot:\n  selector: []\n", 3, ["expects a list of at least one node; got an empty list"]),
    ("decorator-list", "name: t\nroot:\n  invert: [succeed, fail]\n", 3, ["decorates exactly one node"]),
    ("bad-policy", "name: t\nroot:\n  parallel: [succeed]\n  policy: most\n", 4, ["'policy' expects all or one"]),
    ("bad-memory", "name: t\nroot:\n  sequence: [succeed]\n  memory: yes please\n", 4, ["'memory' expects true or false"]),
    ("unknown-behaviour", "name: t\nroot:\n  do: gripper.squeeze\n", 3, ["unknown behaviour 'gripper.squeeze'", "probe.record"]),
    ("unknown-key-of-plugin", "name: t\nroot:\n  do: probe.recrd\n", 3, ["plugin 'probe' has no behaviour 'recrd'", "did you mean 'probe.record'"]),
    ("do-without-plugin", "name: t\nroot:\n  do: record\n", 3, ["'do' expects <plugin>.<behaviour>"]),
    (
        "unknown-parameter",
        "name: t\nroot:\n  do: probe.record\n  with:\n    label: x\n    colour: red\n",
        6,
        ["probe.record: unknown parameter 'colour'", "expected: label"],
    ),
    ("missing-parameter", "name: t\nroot:\n  do: probe.record\n", 3, ["missing required parameter(s) 'label'"]),
    ("wrong-parameter-type", "name: t\nroot:\n  do: probe.flaky\n  with: {fail_times: two}\n", 4, ["parameter 'fail_times' expects int", "'two'"]),
    ("name-in-with", "name: t\nroot:\n  do: probe.record\n  with: {label: a, name: b}\n", 4, ["'name' belongs on the node"]),
    ("with-not-mapping", "name: t\nroot:\n  do: probe.record\n  with: [label]\n", 4, ["'with' expects a mapping"]),
    ("constructor-raises", "name: t\nroot:\n  do: probe.fragile\n  with: {speed: 3.0}\n", 3, ["constructing the behaviour failed", "speed above 1.0"]),
    ("check-needs-one", "name: t\nroot:\n  check: /task/x\n", 3, ["exactly one of 'equals: VALUE' or 'exists"]),
    ("check-not-both", "name: t\nroot:\n  check: /task/x\n  equals: 1\n  exists: true\n", 3, ["exactly one of"]),
    ("set-needs-value", "name: t\nroot:\n  set: /task/x\n", 3, ["needs 'value:'"]),
    ("succeed-with-value", "name: t\nroot:\n  succeed: 3\n", 3, ["'succeed' takes no value"]),
    ("duplicate-key", "name: t\nroot:\n  do: probe.record\n  do: probe.flaky\n", 4, ["duplicate key 'do' (first on line 3)"]),
    ("dotted-blackboard-key", "name: t\nblackboard:\n  /task/file.name: x\nroot: succeed\n", 3, ["may not contain '.'"]),
    ("empty-say", "name: t\nroot:\n  say: ''\n", 3, ["'say' expects the text to say"]),
    ("blackboard-not-mapping", "name: t\nblackboard: [a]\nroot: succeed\n", 2, ["'blackboard:' to map keys to values"]),
    ("bad-name", "name: t\nroot:\n  succeed: {}\n  name: 7\n", 4, ["'name:' to be a non-empty string"]),
    ("missing-subtree", "name: t\nroot:\n  subtree: nowhere.yaml\n", 3, ["subtree file 'nowhere.yaml' not found"]),
]


@pytest.mark.parametrize(("text", "line", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_loader_errors_name_file_and_line(runtime, write, text, line, words):
    path = write("bad.yaml", text)
    with pytest.raises(TreeError) as caught:
        load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
    message = str(caught.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert "\n" not in message
    for word in words:
        assert word in message, message


def test_missing_file(tmp_path):
    path = tmp_path / "absent.yaml"
    with pytest.raises(TreeError, match=r"absent\.yaml:0: no such tree file"):
        load_tree(path)


def test_include_cycle_is_reported_where_it_closes(write):
    write("a.yaml", "name: a\nroot:\n  subtree: b.yaml\n")
    b = write("b.yaml", "name: b\nroot:\n  sequence:\n    - succeed\n    - subtree: a.yaml\n")
    with pytest.raises(TreeError) as caught:
        load_tree(b.parent / "a.yaml")
    assert str(caught.value).startswith(f"{b}:5: include cycle: a.yaml -> b.yaml -> a.yaml")


def test_a_tree_that_includes_itself(write):
    path = write("self.yaml", "name: s\nroot:\n  subtree: self.yaml\n")
    with pytest.raises(TreeError, match=r"include cycle: self\.yaml -> self\.yaml"):
        load_tree(path)


def test_the_same_subtree_twice_is_not_a_cycle(write):
    write("leaf.yaml", "name: leaf\nroot: succeed\n")
    path = write("twice.yaml", "name: t\nroot:\n  sequence:\n    - subtree: leaf.yaml\n    - subtree: leaf.yaml\n")
    assert len(load_tree(path).nodes()) == 3


def test_errors_in_a_subtree_point_into_the_subtree(write):
    inner = write("inner.yaml", "name: inner\nroot:\n  sequence:\n    - wait: never\n")
    outer = write("outer.yaml", "name: outer\nroot:\n  subtree: inner.yaml\n")
    with pytest.raises(TreeError) as caught:
        load_tree(outer)
    assert str(caught.value).startswith(f"{inner}:4:")


def test_a_disabled_plugin_is_named_with_its_reason(write):
    path = write("t.yaml", "name: t\nroot:\n  do: arm.pick\n")
    with pytest.raises(TreeError, match=r"unknown behaviour 'arm\.pick': plugin 'arm' is disabled$"):
        load_tree(path, {}, {"arm": "disabled"})
    with pytest.raises(TreeError, match=r"plugin 'arm' failed to load \(import failed: ImportError: no driver\)"):
        load_tree(path, {}, {"arm": "failed to load (import failed: ImportError: no driver)"})


def test_yaml_tags_never_construct_objects(write, tmp_path):
    marker = tmp_path / "pwned"
    path = write("evil.yaml", f'name: t\nroot: !!python/object/apply:os.system ["touch {marker}"]\n')
    with pytest.raises(TreeError, match=r"evil\.yaml:2: invalid YAML"):
        load_tree(path)
    assert not marker.exists()


def test_a_tree_can_only_use_registered_behaviours(write):
    # naming a real importable class is no way in: only the registry is consulted
    path = write("t.yaml", "name: t\nroot:\n  do: py_trees.behaviours.Success\n")
    with pytest.raises(TreeError, match="unknown behaviour"):
        load_tree(path, {})
