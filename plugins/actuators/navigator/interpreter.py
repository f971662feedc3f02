"""RCL run directly, one action at a time: the reference semantics and the fast path.

:func:`execute` walks a checked program over a :class:`~.robot.Robot`, as a
generator that pauses after every move or turn, so one action is one step and
a caller can interleave. The behaviour-tree compiler (:mod:`.compiler`) must
agree with it on every program; tests hold the two together.

Landmark tests (``floor``, ``painting``, ``item``, ``sees`` and the shapes)
read only the view too: the halls leaving the robot's node, the items in
sight down them, and each visible node's shape and item.

Two guards stop programs that would run away: more moves and turns than the
step limit fail the whole program, and a ``do-until`` whose body neither moved
nor turned fails at once (its test could never change).
"""

from __future__ import annotations

import dataclasses
import typing

from groundling.plugins.actuators.navigator.robot import Hall, LocalView, Robot, Seen
from groundling.plugins.parsers.rcl.language import Expr

DEFAULT_STEP_LIMIT = 200
LOCATIONS = {"current-loc": "current", "forward-loc": "forward", "left-loc": "left", "right-loc": "right", "back-loc": "back"}
TYPE_QUERIES = {"room", "hall", "junction", "junction3", "junction4"}
SHAPE_QUERIES = {"dead-end": "dead-end", "corner": "corner", "t-junction": "t", "intersection": "four"}
"""Shape tests to the :attr:`~.robot.Seen.shape` each asks for."""
HALL_QUERIES = {"floor": "floor", "painting": "wall"}
"""Hall tests to the :class:`~.robot.Hall` label each compares."""
QUERIES = frozenset({"exists", "item", "sees", *TYPE_QUERIES, *SHAPE_QUERIES, *HALL_QUERIES})
"""Every test term: evaluated at once on the view, without acting."""
ACTIONS = frozenset({"move-to", "face", "turn-left", "turn-right", "turn-uniq-corner", "take-uniq-exit"})
"""Every action term: each moves or turns, one step at a time."""

Steps = typing.Generator[None, None, bool]


class StepLimitExceeded(Exception):
    """The program took more moves and turns than allowed."""


class NoProgress(Exception):
    """A loop body neither moved nor turned, so the loop could never end."""


@dataclasses.dataclass
class Outcome:
    """How a program ended: ``status`` success or failure, the path and heading, why it failed."""

    status: str
    path: list[str]
    heading: str
    steps: int
    reason: str = ""

    def as_dict(self) -> dict[str, typing.Any]:
        return dataclasses.asdict(self)


def seen(view: LocalView, loc: Expr) -> Seen | None:
    """The node a location term names, as the robot sees it."""
    return view.relative(LOCATIONS[loc.op])


def facing(loc: Expr) -> str | None:
    """The turn ``(face L)`` makes: left, right or back; None for current-loc and forward-loc, which need none."""
    where = LOCATIONS[loc.op]
    return None if where in ("current", "forward") else where


def hall_towards(view: LocalView, loc: Expr) -> Hall | None:
    """The hall leaving the robot's node towards ``loc``; for current-loc the hall ahead, else the one behind.

    A robot standing in a hall is in the one it faces along, or, at its end,
    the one it came down, so "the hall you are in" needs no turning first.
    """
    where = LOCATIONS[loc.op]
    if where != "current":
        return view.hall(where)
    ahead = view.hall("forward")
    return ahead if ahead is not None else view.hall("back")


def in_sight(view: LocalView, loc: Expr) -> tuple[str, ...]:
    """The items visible towards ``loc``, nearest first; for current-loc the one at the node and those down the hall ahead."""
    where = LOCATIONS[loc.op]
    if where != "current":
        return view.down_hall.get(where, ())
    here = (view.current.item,) if view.current.item else ()
    return here + view.down_hall.get("forward", ())


def query(view: LocalView, expr: Expr) -> bool:
    """Evaluate a test term (one of :data:`QUERIES`) on the view."""
    op, args = expr.op, expr.args
    if op in HALL_QUERIES:
        hall = hall_towards(view, args[0])
        return hall is not None and getattr(hall, HALL_QUERIES[op]) == args[1].symbol
    if op == "sees":
        return args[1].symbol in in_sight(view, args[0])
    node = seen(view, args[0])
    if op == "exists" or node is None:
        return node is not None
    if op == "item":
        return node.item == args[1].symbol
    if op in SHAPE_QUERIES:
        return node.shape == SHAPE_QUERIES[op]
    if op == "junction3":
        return node.type == "junction" and node.degree == 3
    if op == "junction4":
        return node.type == "junction" and node.degree == 4
    return node.type == op


class Interpreter:
    """Runs one program on one robot under a step limit."""

    def __init__(self, robot: Robot, step_limit: int = DEFAULT_STEP_LIMIT) -> None:
        self.robot = robot
        self.step_limit = step_limit
        self._start_actions = robot.actions

    @property
    def steps(self) -> int:
        return self.robot.actions - self._start_actions

    def _acted(self) -> None:
        if self.steps > self.step_limit:
            raise StepLimitExceeded(f"more than {self.step_limit} moves and turns")

    def eval(self, expr: Expr) -> Steps:
        """A generator that performs ``expr`` and returns its truth value, yielding after each action."""
        op, args = expr.op, expr.args
        robot = self.robot
        if op in QUERIES:
            return query(robot.view(), expr)
        if op == "move-to":
            where = LOCATIONS[args[0].op]
            if where == "current":
                return True
            if robot.view().relative(where) is None:
                return False
            robot.move(where)
            self._acted()
            yield
            return True
        if op == "face":
            side = facing(args[0])
            if side is None:
                return True
            if not robot.face(side):
                return False
            self._acted()
            yield
            return True
        if op in ("turn-left", "turn-right"):
            side = "left" if op == "turn-left" else "right"
            while True:
                view = robot.view()
                if view.relative(side) is not None:
                    robot.face(side)
                    self._acted()
                    yield
                    return True
                if view.forward is None:
                    return False
                robot.move("forward")
                self._acted()
                yield
        if op == "turn-uniq-corner":
            while robot.view().forward is not None:
                robot.move("forward")
                self._acted()
                yield
            view = robot.view()
            sides = [s for s in ("left", "right") if view.relative(s) is not None]
            if len(sides) != 1:
                return False
            robot.face(sides[0])
            self._acted()
            yield
            return True
        if op == "take-uniq-exit":
            view = robot.view()
            exits = [s for s in ("forward", "left", "right", "back") if view.relative(s) is not None]
            if view.current.type != "room" or len(exits) != 1:
                return False
            robot.move(exits[0])
            self._acted()
            yield
            return True
        if op == "and":
            return (yield from self.eval(args[0])) and (yield from self.eval(args[1]))
        if op == "or":
            return (yield from self.eval(args[0])) or (yield from self.eval(args[1]))
        if op == "not":
            return not (yield from self.eval(args[0]))
        if op == "verify":
            return (yield from self.eval(args[0]))
        if op == "do-sequentially":
            for arg in args:
                if not (yield from self.eval(arg)):
                    return False
            return True
        if op == "do-n-times":
            for _ in range(args[0].value or 0):
                if not (yield from self.eval(args[1])):
                    return False
            return True
        if op == "do-until":
            test, body = args
            while not (yield from self.eval(test)):
                before = self.robot.actions
                if not (yield from self.eval(body)):
                    return False
                if self.robot.actions == before:
                    raise NoProgress(f"the do-until at position {expr.start} made no progress: its body neither moved nor turned")
            return True
        raise ValueError(f"position {expr.start}: {op!r} is not an RCL term this executor knows")

    def run(self, program: Expr) -> Outcome:
        """Run to the end and say how it went."""
        reason = ""
        try:
            steps = self.eval(program)
            while True:
                next(steps)
        except StopIteration as done:
            ok = bool(done.value)
            if not ok:
                reason = "the program failed"
        except StepLimitExceeded as exc:
            ok, reason = False, f"step limit exceeded: {exc}"
        except NoProgress as exc:
            ok, reason = False, str(exc)
        return Outcome("success" if ok else "failure", list(self.robot.path), self.robot.heading, self.steps, reason)


def execute(program: Expr, robot: Robot, step_limit: int = DEFAULT_STEP_LIMIT) -> Outcome:
    """Run ``program`` (already checked) on ``robot``."""
    return Interpreter(robot, step_limit).run(program)
