"""``groundling daemon`` and its client, ``groundling task submit``."""

from __future__ import annotations

import argparse
from pathlib import Path

from groundling.bus.messages import TaskEvent, TaskRequest
from groundling.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, BadInput, note, parse_assignments, print_json
from groundling.daemon import Daemon
from groundling.runtime import Runtime
from groundling.shutdown import stop_on_signals
from groundling.taskclient import NoDaemon, submit


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("daemon", parents=[common], help="run the agent: take tasks over zenoh until SIGTERM")
    p.set_defaults(func=daemon)

    p = subparsers.add_parser("task", parents=[common], help="talk to a running daemon")
    sub = p.add_subparsers(dest="task_command", metavar="COMMAND", required=True)
    s = sub.add_parser("submit", parents=[common], help="submit a tree to the daemon")
    s.add_argument("tree", help="tree name (from the daemon's trees folders) or path")
    s.add_argument("--set", dest="assignments", metavar="KEY=VALUE", action="append", default=[],
                   help="blackboard value for the task (repeatable; VALUE is read as YAML)")
    s.add_argument("--wait", action="store_true", help="follow the task and exit with its outcome")
    s.add_argument("--timeout", type=float, default=None, metavar="S", help="with --wait, give up after S seconds")
    s.add_argument("--connect-timeout", type=float, default=5.0, metavar="S", help="how long to look for the daemon (default 5)")
    s.add_argument("--json", action="store_true", help="print the last event as JSON")
    s.set_defaults(func=task_submit)


def daemon(args: argparse.Namespace, runtime: Runtime) -> int:
    with stop_on_signals() as stop:
        try:
            Daemon(runtime, stop).serve()
        except ConnectionError as exc:
            raise BadInput(str(exc)) from None
    return EXIT_OK


def _show(event: TaskEvent) -> None:
    note(f"task {event.id}: {event.state}" + (f": {event.reason}" if event.reason else ""))


def task_submit(args: argparse.Namespace, runtime: Runtime) -> int:
    tree = args.tree
    if Path(tree).is_file():
        tree = str(Path(tree).resolve())  # the daemon may run in another folder
    try:
        request = TaskRequest(tree=tree, blackboard=parse_assignments(args.assignments))
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    try:
        event = submit(runtime.bus, request, wait=args.wait, connect_timeout=args.connect_timeout,
                       timeout=args.timeout, on_event=_show)
    except NoDaemon as exc:
        note(f"groundling: {exc}")
        return EXIT_FAILED
    except TimeoutError as exc:
        note(f"groundling: {exc}")
        return EXIT_FAILED
    if args.json:
        print_json({"id": event.id, "tree": event.tree, "state": event.state, "reason": event.reason, "nodes": event.nodes})
    if event.state == "failed":
        return EXIT_BAD_INPUT if event.bad_input else EXIT_FAILED
    return EXIT_OK
