"""``groundling validate``, ``groundling run`` and ``groundling tree show``."""

from __future__ import annotations

import argparse
import sys
import typing

import py_trees

from groundling import atomic
from groundling.cli.common import EXIT_FAILED, EXIT_OK, BadInput, note, parse_assignments, print_json
from groundling.resources import find_tree
from groundling.runtime import Runtime
from groundling.shutdown import stop_on_signals
from groundling.trees.errors import TreeError
from groundling.trees.loader import KeyAccess, LoadedTree, key_access, load_tree
from groundling.trees.runner import TreeRunner


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("validate", parents=[common], help="check a tree without running it")
    p.add_argument("tree", help="tree file, or the name of a shipped tree")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=validate)

    p = subparsers.add_parser("run", parents=[common], help="run a tree until it succeeds or fails")
    p.add_argument("tree", help="tree file, or the name of a shipped tree")
    p.add_argument(
        "--set",
        dest="assignments",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="set a blackboard value before the run (repeatable; VALUE is read as YAML)",
    )
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="tick rate (default from config, 30; 0 = as fast as possible)")
    p.add_argument("--json", action="store_true", help="print the final status and each node's last status as JSON")
    p.add_argument("--show", action="store_true", help="draw the live tree on standard error")
    p.set_defaults(func=run)

    p = subparsers.add_parser("tree", parents=[common], help="inspect trees")
    sub = p.add_subparsers(dest="tree_command", metavar="COMMAND", required=True)
    show = sub.add_parser("show", parents=[common], help="print the loaded tree and the blackboard keys each node reads and writes")
    show.add_argument("tree")
    show.add_argument("--json", action="store_true", help="print the nodes, their keys and the initial values as JSON")
    show.add_argument("--dot", metavar="FILE", help="also write the tree as Graphviz dot to FILE")
    show.set_defaults(func=show_tree)


def load(name: str, runtime: Runtime) -> LoadedTree:
    """Find and load a tree, turning every problem into one line of bad input."""
    path = find_tree(name, runtime.config.tree_dirs())
    if path is None:
        raise BadInput(f"{name}: no such tree file or shipped tree")
    try:
        return load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
    except TreeError as exc:
        raise BadInput(str(exc)) from None


def validate(args: argparse.Namespace, runtime: Runtime) -> int:
    try:
        tree = load(args.tree, runtime)
    except BadInput as exc:
        if args.json:
            print_json({"valid": False, "error": str(exc)})
        raise
    count = len(tree.nodes())
    if args.json:
        print_json({"valid": True, "name": tree.name, "nodes": count, "file": str(tree.file)})
    else:
        print(f"{args.tree}: ok ({tree.name!r}, {count} nodes)")
    return EXIT_OK


def run(args: argparse.Namespace, runtime: Runtime) -> int:
    tree = load(args.tree, runtime)
    blackboard = parse_assignments(args.assignments)
    rate = runtime.config.tick_rate_hz if args.rate is None else args.rate
    if rate < 0:
        raise BadInput(f"--rate must be >= 0, got {rate:g}")
    with stop_on_signals() as stop:
        result = TreeRunner(tree, runtime, rate_hz=rate, stop=stop, show=sys.stderr if args.show else None).run(blackboard)
    if result.status != "success":
        note(f"groundling: {tree.name}: {result.status}" + (f": {result.reason}" if result.reason else ""))
    if args.json:
        print_json(result.as_dict())
    elif result.status == "success":
        note(f"groundling: {tree.name}: success after {result.ticks} tick(s)")
    return EXIT_OK if result.status == "success" else EXIT_FAILED


INITIAL_VALUES = "(initial values)"
"""Who writes the tree file's ``blackboard:`` values, in ``tree show``'s key table."""


def show_tree(args: argparse.Namespace, runtime: Runtime) -> int:
    tree = load(args.tree, runtime)
    if args.json:
        print_json(tree_description(tree))
    else:
        print(f"{tree.name}  ({tree.file})")
        print(tree_text(tree), end="")
    if args.dot:
        try:
            atomic.write_text(args.dot, py_trees.display.dot_tree(tree.root, with_blackboard_variables=True).to_string())
        except OSError as exc:
            raise BadInput(f"{args.dot}: cannot write: {exc.strerror}") from None
        note(f"wrote {args.dot}")
    return EXIT_OK


def _symbol(node: py_trees.behaviour.Behaviour, symbols: py_trees.display.Symbols) -> str:
    """py_trees' own glyph for a node's kind, as its tree drawings show it."""
    if isinstance(node, py_trees.composites.Parallel):
        return symbols["parallel"]
    if isinstance(node, py_trees.decorators.Decorator):
        return symbols["decorator"]
    if isinstance(node, py_trees.composites.Sequence):
        return symbols["sequence_with_memory" if node.memory else "sequence_without_memory"]
    if isinstance(node, py_trees.composites.Selector):
        return symbols["selector_with_memory" if node.memory else "selector_without_memory"]
    return symbols["behaviour"]


def _access_lines(access: KeyAccess, indent: str) -> list[str]:
    labels = (("reads", access.reads), ("writes", access.writes), ("writes (exclusive)", access.exclusive))
    return [f"{indent}{label}: {', '.join(keys)}" for label, keys in labels if keys]


def key_users(tree: LoadedTree) -> dict[str, dict[str, list[str]]]:
    """Each blackboard key the tree touches (sorted) -> its ``readers`` and ``writers`` (node names, tree order).

    The tree file's initial values count as a writer named :data:`INITIAL_VALUES`.
    """
    keys: dict[str, dict[str, list[str]]] = {}

    def touch(key: str, role: str, who: str) -> None:
        entry = keys.setdefault(key, {"readers": [], "writers": []})
        if who not in entry[role]:
            entry[role].append(who)

    for key in tree.blackboard:
        touch(key, "writers", INITIAL_VALUES)
    for _, node in tree.nodes():
        access = key_access(node)
        for key in access.reads:
            touch(key, "readers", node.name)
        for key in (*access.writes, *access.exclusive):
            touch(key, "writers", node.name)
    return dict(sorted(keys.items()))


def tree_text(tree: LoadedTree) -> str:
    """The tree drawn one node a line (py_trees' glyphs) with each node's keys under it; the initial values; who touches each key."""
    symbols = py_trees.display.unicode_symbols if py_trees.console.has_unicode() else py_trees.display.ascii_symbols
    lines: list[str] = []
    for depth, node in tree.nodes():
        indent = "    " * depth
        lines.append(f"{indent}{_symbol(node, symbols)} {node.name}".replace("\n", " "))
        lines.extend(_access_lines(key_access(node), indent + "      "))
    if tree.blackboard:
        lines.append("blackboard (written before the first tick):")
        lines.extend(f"  {key}: {value!r}" for key, value in tree.blackboard.items())
    users = key_users(tree)
    if users:
        lines.append("keys:")
        for key, entry in users.items():
            lines.append(f"  {key}")
            lines.extend(f"      {role}: {', '.join(names)}" for role, names in (("written by", entry["writers"]), ("read by", entry["readers"])) if names)
    return "\n".join(lines) + "\n"


def tree_description(tree: LoadedTree) -> dict[str, typing.Any]:
    """``tree show --json``: the nodes in pre-order with their keys, the initial values, and who touches each key."""
    nodes: list[dict[str, typing.Any]] = []
    for depth, node in tree.nodes():
        source = tree.sources.get(node.id)
        nodes.append(
            {
                "name": node.name,
                "form": source.form if source else type(node).__name__,
                "source": str(source or ""),
                "depth": depth,
                **key_access(node).as_dict(),
            }
        )
    return {"name": tree.name, "file": str(tree.file), "description": tree.description, "nodes": nodes, "blackboard": tree.blackboard, "keys": key_users(tree)}
