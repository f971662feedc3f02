"""The navigator plugin: ``groundling rcl run`` and the behaviours ``navigator.parse`` and ``navigator.follow``.

``navigator.parse`` asks whichever parser plugin answers ``rcl`` for the
instruction's best reading. Parsing (and, on first use, loading or training
the parser's model) takes from milliseconds to a minute, so it runs on the
task's worker thread (:class:`~groundling.trees.threaded.ThreadedStep`); the
tick reads the instruction when the step starts and writes the program when
the work is done, and nothing else touches the blackboard.

``navigator.follow`` runs an RCL program as a live subtree of the task's tree:
when it starts it reads the program, map, start node and heading from the
blackboard, compiles the program for a robot on that map, and ticks it, so the
program's own nodes show in ``groundling run --show``. The robot gets only its
local view; the path it took goes back on the blackboard.

Both declare the keys they read and write on py_trees blackboard clients, so
``groundling tree show`` lists them per node.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import typing
from pathlib import Path

import py_trees
from py_trees.common import Access, Status

from groundling import hookimpl
from groundling.trees.threaded import ThreadedStep


def _load_world(map_name: str) -> typing.Any:
    from groundling.plugins.actuators.navigator.maps import load_map
    from groundling.resources import find_data

    path = find_data(map_name, "maps")
    if path is None:
        raise ValueError(f"{map_name}: no such map file or shipped map")
    if str(path).endswith(".xml"):  # a SAIL corpus maze: landmarks and free turns
        from groundling.plugins.actuators.navigator.sail.maps import read_sail_map

        return read_sail_map(path).map
    return load_map(path)


@dataclasses.dataclass
class Parsing:
    """One parse in flight: the instruction read on the tick, the program the worker found, or why not."""

    text: str | None
    program: str = ""
    problem: str = ""


class Parse(ThreadedStep):
    """Parse the instruction at ``text_key`` into RCL at ``program_key``, through whichever parser plugin is installed.

    The parse runs on the task's worker; the instruction is read when the step
    starts and the program written when it is done, both on the tick.
    """

    def __init__(self, name: str, text_key: str = "/task/instruction", program_key: str = "/task/program") -> None:
        super().__init__(name)
        self.text_key, self.program_key = text_key, program_key
        self.bb = self.attach_blackboard_client(name=self.name)
        self.bb.register_key(key=text_key, access=Access.READ)
        self.bb.register_key(key=program_key, access=Access.WRITE)
        self.parsing = Parsing(None)

    def initialise(self) -> None:
        self.parsing = Parsing(str(self.bb.get(self.text_key)) if self.bb.exists(self.text_key) else None)
        super().initialise()

    def subject(self) -> Parsing:
        return self.parsing

    def work(self, subject: Parsing) -> bool:
        if subject.text is None:
            subject.problem = f"no instruction at {self.text_key}"
            return False
        readings = self.runtime.parse(subject.text, "rcl", 1)
        if not readings:
            subject.problem = "no parser plugin for RCL is installed, or it found no reading"
            return False
        subject.program = readings[0].program
        return True

    def publish(self, subject: Parsing) -> None:
        self.bb.set(self.program_key, subject.program, overwrite=True)
        self.feedback_message = subject.program


class Follow(py_trees.composites.Composite):
    """Run the RCL program at ``program_key`` on a robot placed on the map at ``map_key``."""

    def __init__(
        self,
        name: str,
        program_key: str = "/task/program",
        map_key: str = "/task/map",
        start_key: str = "/task/start",
        heading_key: str = "/task/heading",
        path_key: str = "/task/path",
        step_limit: int = 200,
    ) -> None:
        super().__init__(name, children=None)
        self.keys = (program_key, map_key, start_key, heading_key)
        self.path_key = path_key
        self.step_limit = step_limit
        self.program: typing.Any = None
        self.bb = self.attach_blackboard_client(name=self.name)
        for key in self.keys:
            self.bb.register_key(key=key, access=Access.READ)
        self.bb.register_key(key=path_key, access=Access.WRITE)

    def _build(self) -> str:
        """Compile the program into this node's child; returns a reason on failure."""
        from groundling.plugins.actuators.navigator.compiler import compile_program
        from groundling.plugins.actuators.navigator.robot import Robot
        from groundling.plugins.parsers.rcl.language import read_program

        missing = [k for k in self.keys if not self.bb.exists(k)]
        if missing:
            return f"nothing on the blackboard at {', '.join(missing)}"
        program_text, map_name, start, heading = (self.bb.get(k) for k in self.keys)
        try:
            robot = Robot(_load_world(str(map_name)), str(start), str(heading))
            self.program = compile_program(read_program(str(program_text)), robot, self.step_limit)
        except ValueError as exc:
            return str(exc)
        self.remove_all_children()
        self.add_child(self.program)
        return ""

    def tick(self) -> typing.Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            problem = self._build()
            if problem:
                self.feedback_message = problem
                self.stop(Status.FAILURE)
                yield self
                return
        child = self.children[0]
        yield from child.tick()
        if child.status == Status.RUNNING:
            self.status = Status.RUNNING
        else:
            outcome = self.program.outcome()
            self.bb.set(self.path_key, outcome.path, overwrite=True)
            self.feedback_message = outcome.reason or f"arrived at {outcome.path[-1]} facing {outcome.heading}"
            self.stop(child.status)
        yield self


def _rcl_run(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.actuators.navigator.compiler import run_compiled
    from groundling.plugins.actuators.navigator.interpreter import execute
    from groundling.plugins.actuators.navigator.robot import Robot
    from groundling.plugins.parsers.rcl.language import read_program

    try:
        world = _load_world(args.map)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    if args.file:
        try:
            text, where = Path(args.file).read_text(encoding="utf-8"), args.file
        except OSError as exc:
            raise BadInput(f"{args.file}: cannot read: {exc.strerror}") from None
    else:
        text, where = args.program, "--program"
    try:
        program = read_program(text)
    except ValueError as exc:
        raise BadInput(f"{where}: {exc}") from None
    try:
        robot = Robot(world, args.start, args.heading)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    if args.step_limit < 1:
        raise BadInput("--step-limit must be at least 1")
    run = execute if args.engine == "direct" else run_compiled
    outcome = run(program, robot, args.step_limit)
    if args.show:
        from groundling.plugins.actuators.navigator.drawing import draw

        draw(world, outcome.path, Path(args.show), f"{world.name}: {outcome.status}")
        print(f"wrote {args.show}", file=sys.stderr)
    if args.json:
        print_json(outcome.as_dict())
    else:
        print(f"{outcome.status}: {' -> '.join(outcome.path)} facing {outcome.heading}" + (f" ({outcome.reason})" if outcome.reason else ""))
    return 0 if outcome.status == "success" else 1


@hookimpl
def groundling_add_commands(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("rcl", help="Robot Control Language programs on the navigator")
    sub = p.add_subparsers(dest="rcl_command", metavar="COMMAND", required=True)
    run = sub.add_parser("run", help="run an RCL program on a map")
    run.add_argument("--map", required=True, help="map file, or the name of a shipped map (data/maps)")
    run.add_argument("--start", required=True, help="start node id")
    run.add_argument("--heading", required=True, help="start heading: N, E, S or W")
    source = run.add_mutually_exclusive_group(required=True)
    source.add_argument("--program", help="the program text")
    source.add_argument("--file", help="a file holding the program")
    run.add_argument("--step-limit", type=int, default=200, help="fail after this many moves and turns (default 200)")
    run.add_argument("--engine", choices=("tree", "direct"), default="tree", help="run as a behaviour tree (default) or directly")
    run.add_argument("--show", metavar="PNG", help="draw the map with the path taken")
    run.add_argument("--json", action="store_true")
    run.set_defaults(func=_rcl_run)


@hookimpl
def groundling_behaviours() -> dict[str, type[py_trees.behaviour.Behaviour]]:
    return {"parse": Parse, "follow": Follow}
