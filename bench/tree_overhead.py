"""Tick cost of a YAML-loaded tree against the same tree built by hand in py_trees.

What is measured, in one run:

* ``load_seconds``: the median of five ``load_tree`` calls on a generated
  1000-node tree file (YAML parsing, validation and construction together).
* ``yaml_tick_seconds`` / ``hand_tick_seconds``: the median time of one tick of
  ``py_trees.trees.BehaviourTree`` around the loaded root and around the same
  tree written directly with py_trees constructors. The two are timed in
  interleaved batches of ``ticks`` ticks, ``rounds`` times, alternating which
  side goes first, so drift of the machine (frequency scaling, other load)
  lands on both sides alike.
* ``ratio``: yaml median / hand median.

Why the ratio should be about 1.0: the loader turns every built-in form into
py_trees' own class (``Sequence``, ``Selector``, ``Parallel``, ``Retry``,
``Inverter``, ``Timeout``, ``SetBlackboardVariable``,
``CheckBlackboardVariableValue`` ...) with no wrapper or proxy in between, so
after loading the two trees are the same objects of the same classes and ticking
them runs the same code. The script asserts that: both trees have exactly 1000
nodes with the same class at the same depth in pre-order, and one tick of
either visits all 1000 nodes and succeeds. Anything above ~1.0 beyond noise
would mean the loader left something behind on the tick path.

The tree is deterministic (no randomness): a root ``sequence`` with
``memory: false`` over small groups, cycling through three kinds, each built
so that every node is ticked on every tick:

* ``step N`` - sequence (memory false): succeed, check equals a blackboard
  value that is set in the file's ``blackboard:``, set, invert of fail,
  retry of succeed;
* ``fallback N`` - selector: fail, a check that does not hold, invert of
  succeed, then a sequence that succeeds;
* ``together N`` - parallel (policy all): check exists, timeout of succeed,
  a named succeed;

then plain ``succeed`` leaves to make up exactly 1000 nodes.

Run from the repository root as ``python bench/tree_overhead.py``. Progress goes
to stderr; the last line of stdout is one JSON object with ``ratio``,
``load_seconds``, ``nodes``, ``yaml_tick_seconds``, ``hand_tick_seconds``,
``ticks`` (per timed batch), ``rounds`` and ``targets_met`` (ratio <= 1.05 and
load_seconds < 0.5).
"""

from __future__ import annotations

import gc
import json
import operator
import statistics
import sys
import tempfile
import time
import typing
from pathlib import Path

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.behaviours import (
    CheckBlackboardVariableExists,
    CheckBlackboardVariableValue,
    Failure,
    SetBlackboardVariable,
    Success,
)
from py_trees.common import ComparisonExpression, ParallelPolicy, Status
from py_trees.composites import Parallel, Selector, Sequence
from py_trees.decorators import Inverter, Retry, Timeout

from groundling.trees.loader import load_tree

NODES = 1000
ROUNDS = 7
LOADS = 5
BATCH_SECONDS = 0.5  # per side per round
RATIO_TARGET = 1.05
LOAD_TARGET_SECONDS = 0.5
ROOT_NAME = "tree overhead"
MODE_KEY = "/bench/mode"

# The group kinds in the order they cycle, with their node counts (group node included).
GROUP_SIZES: tuple[tuple[str, int], ...] = (("step", 8), ("fallback", 8), ("together", 5))


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def group_key(index: int) -> str:
    return f"/bench/g{index}"


def layout(total: int) -> tuple[list[str], int]:
    """The group kinds under the root, in order, and how many plain succeed leaves pad to ``total``."""
    remaining = total - 1  # the root
    kinds: list[str] = []
    while True:
        kind, size = GROUP_SIZES[len(kinds) % len(GROUP_SIZES)]
        if size > remaining:
            return kinds, remaining
        kinds.append(kind)
        remaining -= size


# -- the YAML side ----------------------------------------------------------


def indent(text: str, spaces: int) -> str:
    pad = " " * spaces
    return "".join(pad + line if line.strip() else line for line in text.splitlines(keepends=True))


def yaml_step(i: int) -> str:
    return f"""\
- sequence:
    - succeed
    - check: {group_key(i)}
      equals: {i}
    - set: /bench/out{i}
      value: {i}
    - invert: fail
    - retry:
        succeed
      times: 3
  memory: false
  name: step {i}
"""


def yaml_fallback(i: int) -> str:
    return f"""\
- selector:
    - fail
    - check: {group_key(i)}
      equals: -1
    - invert:
        succeed
    - sequence:
        - succeed
        - check: {MODE_KEY}
          equals: run
      memory: false
  name: fallback {i}
"""


def yaml_together(i: int) -> str:
    return f"""\
- parallel:
    - check: {group_key(i)}
      exists: true
    - timeout:
        succeed
      seconds: 60
    - succeed:
      name: done {i}
  policy: all
  name: together {i}
"""


YAML_GROUPS: dict[str, typing.Callable[[int], str]] = {"step": yaml_step, "fallback": yaml_fallback, "together": yaml_together}


def tree_yaml(total: int) -> str:
    """The text of the benchmark tree file with ``total`` nodes."""
    kinds, padding = layout(total)
    lines = [
        "name: tree overhead",
        "description: generated by bench/tree_overhead.py",
        "blackboard:",
        f"  {MODE_KEY}: run",
        *(f"  {group_key(i)}: {i}" for i in range(len(kinds))),
        "root:",
        "  sequence:",
    ]
    body = "".join(YAML_GROUPS[kind](i) for i, kind in enumerate(kinds)) + "- succeed\n" * padding
    return "\n".join(lines) + "\n" + indent(body, 4) + "  memory: false\n" + f"  name: {ROOT_NAME}\n"


# -- the same tree by hand --------------------------------------------------


def check_equals(key: str, value: typing.Any, name: str) -> CheckBlackboardVariableValue:
    return CheckBlackboardVariableValue(name, check=ComparisonExpression(variable=key, value=value, operator=operator.eq))


def hand_step(i: int) -> Behaviour:
    key = group_key(i)
    return Sequence(
        f"step {i}",
        memory=False,
        children=[
            Success("succeed"),
            check_equals(key, i, f"check {key} == {i}"),
            SetBlackboardVariable(f"set /bench/out{i}", variable_name=f"/bench/out{i}", variable_value=i, overwrite=True),
            Inverter("invert", child=Failure("fail")),
            Retry("retry x3", child=Success("succeed"), num_failures=3),
        ],
    )


def hand_fallback(i: int) -> Behaviour:
    key = group_key(i)
    return Selector(
        f"fallback {i}",
        memory=False,
        children=[
            Failure("fail"),
            check_equals(key, -1, f"check {key} == -1"),
            Inverter("invert", child=Success("succeed")),
            Sequence("sequence", memory=False, children=[Success("succeed"), check_equals(MODE_KEY, "run", f'check {MODE_KEY} == "run"')]),
        ],
    )


def hand_together(i: int) -> Behaviour:
    key = group_key(i)
    return Parallel(
        f"together {i}",
        policy=ParallelPolicy.SuccessOnAll(),
        children=[
            CheckBlackboardVariableExists(f"check {key} exists", variable_name=key),
            Timeout("timeout 60s", child=Success("succeed"), duration=60.0),
            Success(f"done {i}"),
        ],
    )


HAND_GROUPS: dict[str, typing.Callable[[int], Behaviour]] = {"step": hand_step, "fallback": hand_fallback, "together": hand_together}


def hand_tree(total: int) -> tuple[Behaviour, dict[str, typing.Any]]:
    """The benchmark tree built with py_trees constructors, and its initial blackboard."""
    kinds, padding = layout(total)
    children = [HAND_GROUPS[kind](i) for i, kind in enumerate(kinds)] + [Success("succeed") for _ in range(padding)]
    blackboard: dict[str, typing.Any] = {MODE_KEY: "run", **{group_key(i): i for i in range(len(kinds))}}
    return Sequence(ROOT_NAME, memory=False, children=children), blackboard


# -- checks -----------------------------------------------------------------


def shape(root: Behaviour) -> list[tuple[int, str]]:
    """(depth, class name) of every node, parents before children."""
    out: list[tuple[int, str]] = []
    stack: list[tuple[int, Behaviour]] = [(0, root)]
    while stack:
        depth, node = stack.pop()
        out.append((depth, type(node).__name__))
        stack.extend((depth + 1, child) for child in reversed(node.children))
    return out


class _Count(py_trees.visitors.VisitorBase):
    """Counts the nodes ticked in one tick."""

    def __init__(self) -> None:
        super().__init__(full=False)
        self.count = 0

    def initialise(self) -> None:
        self.count = 0

    def run(self, behaviour: Behaviour) -> None:
        self.count += 1


def ticked_per_tick(bt: py_trees.trees.BehaviourTree) -> int:
    """Tick once with a counting visitor; the root must succeed."""
    counter = _Count()
    bt.add_visitor(counter)
    try:
        bt.tick()
    finally:
        bt.visitors.remove(counter)
    assert bt.root.status == Status.SUCCESS, f"{bt.root.name!r} ended {bt.root.status}, expected SUCCESS"
    return counter.count


# -- timing -----------------------------------------------------------------


def time_load(path: Path, times: int) -> tuple[float, typing.Any]:
    """Median seconds of ``times`` load_tree calls, and the last loaded tree."""
    seconds: list[float] = []
    loaded = None
    for _ in range(times):
        gc.collect()
        start = time.perf_counter()
        loaded = load_tree(path, registry={})
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds), loaded


def time_ticks(bt: py_trees.trees.BehaviourTree, ticks: int) -> float:
    """Seconds for ``ticks`` ticks, with the cyclic collector held off so it lands on neither side."""
    gc.collect()
    gc.disable()
    try:
        start = time.perf_counter()
        for _ in range(ticks):
            bt.tick()
        return time.perf_counter() - start
    finally:
        gc.enable()


def batch_size(bt: py_trees.trees.BehaviourTree) -> int:
    """Ticks per batch so one batch takes about BATCH_SECONDS (also warms the tree up)."""
    probe = 20
    per_tick = time_ticks(bt, probe) / probe
    return max(20, round(BATCH_SECONDS / per_tick))


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="groundling-bench-") as tmp:
        path = Path(tmp) / "tree_overhead.yaml"
        path.write_text(tree_yaml(NODES), encoding="utf-8")
        log(f"loading {path.name} ({len(path.read_text().splitlines())} lines) {LOADS} times")
        load_seconds, loaded = time_load(path, LOADS)
    loaded.apply_blackboard()
    hand_root, hand_blackboard = hand_tree(NODES)
    for key, value in hand_blackboard.items():
        py_trees.blackboard.Blackboard.set(key, value)
    assert hand_blackboard == loaded.blackboard, "the two trees start from different blackboards"

    yaml_shape, hand_shape = shape(loaded.root), shape(hand_root)
    assert len(yaml_shape) == len(hand_shape) == len(loaded.nodes()) == NODES, f"node counts: yaml {len(yaml_shape)}, hand {len(hand_shape)}, expected {NODES}"
    assert yaml_shape == hand_shape, "the loaded tree and the hand-built tree differ in structure"

    trees = {"yaml": py_trees.trees.BehaviourTree(loaded.root), "hand": py_trees.trees.BehaviourTree(hand_root)}
    for side, bt in trees.items():
        bt.setup(timeout=15)
        visited = ticked_per_tick(bt)
        assert visited == NODES, f"{side}: one tick visited {visited} nodes, expected {NODES}"

    ticks = min(batch_size(trees["yaml"]), batch_size(trees["hand"]))
    log(f"{NODES} nodes each; {ROUNDS} rounds of {ticks} ticks per side")
    per_tick: dict[str, list[float]] = {"yaml": [], "hand": []}
    for round_index in range(ROUNDS):
        order = ("yaml", "hand") if round_index % 2 == 0 else ("hand", "yaml")
        for side in order:
            per_tick[side].append(time_ticks(trees[side], ticks) / ticks)
        log(f"round {round_index + 1}/{ROUNDS}: yaml {per_tick['yaml'][-1] * 1e3:.3f} ms/tick, hand {per_tick['hand'][-1] * 1e3:.3f} ms/tick")
    for bt in trees.values():
        bt.shutdown()

    yaml_tick, hand_tick = statistics.median(per_tick["yaml"]), statistics.median(per_tick["hand"])
    ratio = yaml_tick / hand_tick
    result = {
        "ratio": round(ratio, 4),
        "load_seconds": round(load_seconds, 4),
        "nodes": NODES,
        "yaml_tick_seconds": round(yaml_tick, 7),
        "hand_tick_seconds": round(hand_tick, 7),
        "ticks": ticks,
        "rounds": ROUNDS,
        "targets_met": ratio <= RATIO_TARGET and load_seconds < LOAD_TARGET_SECONDS,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
