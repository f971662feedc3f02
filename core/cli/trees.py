"""``groundling validate``, ``groundling run`` and ``groundling tree show``."""

from __future__ import annotations

import argparse
import sys

import py_trees

from groundling import atomic
from groundling.cli.common import EXIT_FAILED, EXIT_OK, BadInput, note, parse_assignments, print_json
from groundling.resources import find_tree
from groundling.runtime import Runtime
from groundling.shutdown import stop_on_signals
from groundling.trees.errors import TreeError
from groundling.trees.loader import LoadedTree, load_tree
from groundling.trees.runner import TreeRunner


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("validate", parents=[common], help="check a tree without running it")
    p.add_argument("tree", help="tree file, or the name of a shipped tree")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=validate)

    p = subparsers.add_parser("run", parents=[common], help="run a tree until it succeeds or fails")
    p.add_argument("tree", help="tree file, or the name of a shipped tree")
    p.add_argument("--set", dest="assignments", metavar="KEY=VALUE", action="append", default=[],
                   help="set a blackboard value before the run (repeatable; VALUE is read as YAML)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="tick rate (default from config, 30; 0 = as fast as possible)")
    p.add_argument("--json", action="store_true", help="print the final status and each node's last status as JSON")
    p.add_argument("--show", action="store_true", help="draw the live tree on standard error")
    p.set_defaults(func=run)

    p = subparsers.add_parser("tree", parents=[common], help="inspect trees")
    sub = p.add_subparsers(dest="tree_command", metavar="COMMAND", required=True)
    show = sub.add_parser("show", parents=[common], help="print the loaded tree")
    show.add_argument("tree")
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


def show_tree(args: argparse.Namespace, runtime: Runtime) -> int:
    tree = load(args.tree, runtime)
    print(f"{tree.name}  ({tree.file})")
    print(py_trees.display.unicode_tree(tree.root))
    if tree.blackboard:
        print("blackboard:")
        for key, value in tree.blackboard.items():
            print(f"  {key}: {value!r}")
    if args.dot:
        try:
            atomic.write_text(args.dot, py_trees.display.dot_tree(tree.root).to_string())
        except OSError as exc:
            raise BadInput(f"{args.dot}: cannot write: {exc.strerror}") from None
        note(f"wrote {args.dot}")
    return EXIT_OK


