"""``groundling daemon`` and its clients, ``groundling task submit`` and ``groundling task cancel``.

``task submit`` sends a tree by name (one of the daemon's shipped or configured
trees) or, for a file given on the command line, the file's text inline: the
daemon never opens a path a client names. ``--deadline S`` is the daemon-side
limit of the run (the task ends ``cancelled`` when it passes); ``--timeout S``
is how long this client follows the task with ``--wait`` (the task runs on).
``task submit`` exits 0 when the task succeeded (or was queued, without
``--wait``), 1 when it failed or was cancelled, 2 when it was refused;
``task cancel`` exits 0 when the task is cancelled (or being interrupted), 1
when it had already ended otherwise, 2 for an id the daemon does not know.
"""

from __future__ import annotations

import argparse
import typing
from pathlib import Path

from groundling.bus.messages import MAX_TREE_TEXT, TaskEvent, TaskRequest
from groundling.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, BadInput, note, parse_assignments, print_json
from groundling.daemon import Daemon
from groundling.runtime import Runtime
from groundling.shutdown import stop_on_signals
from groundling.taskclient import NoDaemon, cancel, submit
from groundling.trees.errors import TreeError
from groundling.trees.source import TooLarge, read_text


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("daemon", parents=[common], help="run the agent: take tasks over zenoh until SIGTERM")
    p.set_defaults(func=daemon)

    p = subparsers.add_parser("task", parents=[common], help="talk to a running daemon")
    sub = p.add_subparsers(dest="task_command", metavar="COMMAND", required=True)
    s = sub.add_parser("submit", parents=[common], help="submit a tree to the daemon")
    s.add_argument(
        "tree", help=f"a tree name (from the daemon's trees folders) or a tree file, sent inline (at most {MAX_TREE_TEXT // 1024} KiB, no subtree includes)"
    )
    s.add_argument(
        "--set", dest="assignments", metavar="KEY=VALUE", action="append", default=[], help="blackboard value for the task (repeatable; VALUE is read as YAML)"
    )
    s.add_argument(
        "--id",
        dest="task_id",
        default=None,
        metavar="ID",
        help="the task's id (1-64 letters, digits, '-', '_'; default random): sending one id again runs it once",
    )
    s.add_argument("--deadline", type=float, default=None, metavar="S", help="the daemon cancels the task if it runs longer than S seconds")
    s.add_argument("--wait", action="store_true", help="follow the task and exit with its outcome")
    s.add_argument(
        "--timeout", type=float, default=None, metavar="S", help="with --wait, stop following after S seconds (the task itself runs on; see --deadline)"
    )
    s.add_argument("--connect-timeout", type=float, default=5.0, metavar="S", help="how long to look for the daemon (default 5)")
    s.add_argument("--json", action="store_true", help="print the last event as JSON")
    s.set_defaults(func=task_submit)

    c = sub.add_parser("cancel", parents=[common], help="cancel a queued or running task by id")
    c.add_argument("task_id", metavar="ID", help="the task's id (task submit prints it)")
    c.add_argument("--reason", default="", help="why, for the task's cancelled event")
    c.add_argument("--wait", action="store_true", help="follow the task until it has ended")
    c.add_argument("--timeout", type=float, default=30.0, metavar="S", help="with --wait, give up after S seconds (default 30)")
    c.add_argument("--connect-timeout", type=float, default=5.0, metavar="S", help="how long to look for the daemon (default 5)")
    c.add_argument("--json", action="store_true", help="print the last event as JSON")
    c.set_defaults(func=task_cancel)


def daemon(args: argparse.Namespace, runtime: Runtime) -> int:
    with stop_on_signals() as stop:
        try:
            Daemon(runtime, stop).serve()
        except ConnectionError as exc:
            raise BadInput(str(exc)) from None
    return EXIT_OK


def _show(event: TaskEvent) -> None:
    note(f"task {event.id}: {event.state}" + (f": {event.reason}" if event.reason else ""))


def read_tree_file(path: Path) -> str:
    """A tree file's text for sending inline: the bounded reader of tree files at the inline limit; one-line BadInput otherwise."""
    try:
        return read_text(path, max_bytes=MAX_TREE_TEXT, what="tree")
    except TooLarge as exc:
        raise BadInput(f"{exc.file}: {exc.message}: larger than an inline tree may be; put it in the daemon's tree folders and submit it by name") from None
    except TreeError as exc:
        raise BadInput(f"{exc.file}: {exc.message}" if exc.line == 0 else str(exc)) from None


def _request(args: argparse.Namespace) -> TaskRequest:
    """The request ``task submit`` sends: a file's text inline, else the name."""
    given = Path(args.tree).expanduser()
    fields: dict[str, typing.Any] = {"blackboard": parse_assignments(args.assignments), "timeout_s": args.deadline}
    if args.task_id is not None:
        fields["id"] = args.task_id
    if given.is_file():
        fields["tree_text"] = read_tree_file(given)
    elif any(sep in args.tree for sep in ("/", "\\")):
        raise BadInput(f"{args.tree}: no such file")
    else:
        fields["tree"] = args.tree
    try:
        return TaskRequest(**fields)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def _exit(event: TaskEvent, as_json: bool) -> int:
    if as_json:
        print_json({"id": event.id, "tree": event.tree, "state": event.state, "reason": event.reason, "nodes": event.nodes})
    if event.state == "failed":
        return EXIT_BAD_INPUT if event.bad_input else EXIT_FAILED
    if event.state == "cancelled":
        return EXIT_FAILED
    return EXIT_OK


def task_submit(args: argparse.Namespace, runtime: Runtime) -> int:
    request = _request(args)
    note(f"task {request.id}: submitting {request.label}")
    try:
        event = submit(runtime.bus, request, wait=args.wait, connect_timeout=args.connect_timeout, timeout=args.timeout, on_event=_show)
    except (NoDaemon, TimeoutError) as exc:
        note(f"groundling: {exc}")
        return EXIT_FAILED
    return _exit(event, args.json)


def task_cancel(args: argparse.Namespace, runtime: Runtime) -> int:
    try:
        event = cancel(runtime.bus, args.task_id, args.reason, wait=args.wait, connect_timeout=args.connect_timeout, timeout=args.timeout, on_event=_show)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    except (NoDaemon, TimeoutError) as exc:
        note(f"groundling: {exc}")
        return EXIT_FAILED
    if args.json:
        print_json({"id": event.id, "tree": event.tree, "state": event.state, "reason": event.reason, "nodes": event.nodes})
    if event.state == "failed" and event.bad_input:
        return EXIT_BAD_INPUT
    if event.final and event.state != "cancelled":
        note(f"groundling: task {event.id} had already ended ({event.state})")
        return EXIT_FAILED
    return EXIT_OK
