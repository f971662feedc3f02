"""RCL compiled to a py_trees subtree: the program runs, and shows, as a behaviour tree.

Every term becomes a node: ``do-sequentially`` and ``and`` a memory
sequence, ``or`` a memory selector, ``not`` an inverter, ``do-n-times`` a
repeat, ``do-until`` a :class:`DoUntil` composite (test first, then body,
until the test holds), queries instant conditions and actions
:class:`Act` behaviours. An :class:`Execution` shared by all nodes lets at
most one move or turn happen per tick, so a running program is visible step by
step, and ends the program when it exceeds its step limit. The semantics are
those of :mod:`.interpreter`; tests check that the two agree.
"""

from __future__ import annotations

import typing

import py_trees
from py_trees.common import Status

from groundling.plugins.actuators.navigator.interpreter import ACTIONS, DEFAULT_STEP_LIMIT, LOCATIONS, QUERIES, Outcome, facing, query
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import Expr


class Execution:
    """What every node of one program shares: the robot, the step budget, this tick's action."""

    def __init__(self, robot: Robot, step_limit: int = DEFAULT_STEP_LIMIT) -> None:
        self.robot = robot
        self.step_limit = step_limit
        self.start_actions = robot.actions
        self.acted = False
        self.failure = ""

    @property
    def steps(self) -> int:
        return self.robot.actions - self.start_actions

    def may_act(self) -> bool:
        """One action per tick, and none once the program has failed."""
        return not self.acted and not self.failure

    def did_act(self) -> None:
        self.acted = True
        if self.steps > self.step_limit:
            self.failure = f"step limit exceeded: more than {self.step_limit} moves and turns"


class Query(py_trees.behaviour.Behaviour):
    """A test term (exists, the node types and shapes, the landmarks) of a location, on the local view."""

    def __init__(self, name: str, expr: Expr, run: Execution) -> None:
        super().__init__(name)
        self.expr, self.run = expr, run

    def update(self) -> Status:
        return Status.SUCCESS if query(self.run.robot.view(), self.expr) else Status.FAILURE


class Act(py_trees.behaviour.Behaviour):
    """An action term; each tick it makes at most one move or turn, or waits for its turn."""

    def __init__(self, name: str, expr: Expr, run: Execution) -> None:
        super().__init__(name)
        self.expr, self.run = expr, run

    def update(self) -> Status:
        run = self.run
        if run.failure:
            return Status.FAILURE
        view = run.robot.view()
        op = self.expr.op
        if op == "move-to":
            where = LOCATIONS[self.expr.args[0].op]
            if where == "current":
                return Status.SUCCESS
            if view.relative(where) is None:
                return Status.FAILURE
            return self._act(lambda: run.robot.move(where), done=True)
        if op == "face":
            side = facing(self.expr.args[0])
            if side is None:
                return Status.SUCCESS
            return self._act(lambda: run.robot.face(side), done=True)
        if op in ("turn-left", "turn-right"):
            side = "left" if op == "turn-left" else "right"
            if view.relative(side) is not None:
                return self._act(lambda: run.robot.face(side), done=True)
            if view.forward is None:
                return Status.FAILURE
            return self._act(lambda: run.robot.move("forward"), done=False)
        if op == "turn-uniq-corner":
            if view.forward is not None:
                return self._act(lambda: run.robot.move("forward"), done=False)
            sides = [s for s in ("left", "right") if view.relative(s) is not None]
            if len(sides) != 1:
                return Status.FAILURE
            return self._act(lambda: run.robot.face(sides[0]), done=True)
        if op == "take-uniq-exit":
            exits = [s for s in ("forward", "left", "right", "back") if view.relative(s) is not None]
            if view.current.type != "room" or len(exits) != 1:
                return Status.FAILURE
            return self._act(lambda: run.robot.move(exits[0]), done=True)
        raise ValueError(f"{op!r} is not an action")

    def _act(self, action: typing.Callable[[], bool], done: bool) -> Status:
        """Take this tick's action when it is ours; an action the robot refuses (a turn to a wall it may not face) fails, taking no step."""
        if not self.run.may_act():
            return Status.FAILURE if self.run.failure else Status.RUNNING
        if not action():
            return Status.FAILURE
        self.run.did_act()
        if self.run.failure:
            return Status.FAILURE
        return Status.SUCCESS if done else Status.RUNNING


class DoUntil(py_trees.composites.Composite):
    """``(do-until T E)``: test T; while it fails, run E to its end; fail if E fails or makes no progress."""

    def __init__(self, name: str, test: py_trees.behaviour.Behaviour, body: py_trees.behaviour.Behaviour, run: Execution) -> None:
        super().__init__(name, [test, body])
        self.run = run
        self._in_body = False
        self._actions_at_body_start = 0

    def tick(self) -> typing.Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self._in_body = False
            self.initialise()
        test, body = self.children
        while True:
            if not self._in_body:
                yield from test.tick()
                if test.status == Status.RUNNING:
                    self.status = Status.RUNNING
                    break
                if test.status == Status.SUCCESS:
                    self.stop(Status.SUCCESS)
                    break
                self._in_body = True
                self._actions_at_body_start = self.run.robot.actions
            yield from body.tick()
            if body.status == Status.RUNNING:
                self.status = Status.RUNNING
                break
            if body.status == Status.FAILURE:
                self.stop(Status.FAILURE)
                break
            if self.run.robot.actions == self._actions_at_body_start:
                self.run.failure = f"the do-until at position {self._start} made no progress: its body neither moved nor turned"
                self.stop(Status.FAILURE)
                break
            self._in_body = False
        yield self

    _start = 0

    def stop(self, new_status: Status = Status.INVALID) -> None:
        for child in self.children:
            if child.status == Status.RUNNING:
                child.stop(Status.INVALID)
        super().stop(new_status)


class Program(py_trees.decorators.Decorator):
    """The root of a compiled program: starts each tick with a fresh action allowance, ends on a step-limit failure."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, run: Execution) -> None:
        super().__init__(name, child)
        self.run = run

    def tick(self) -> typing.Iterator[py_trees.behaviour.Behaviour]:
        self.run.acted = False
        yield from super().tick()

    def update(self) -> Status:
        if self.run.failure:
            self.feedback_message = self.run.failure
            return Status.FAILURE
        return self.decorated.status

    def outcome(self) -> Outcome:
        """The result in the same form as the interpreter's."""
        ok = self.status == Status.SUCCESS
        reason = "" if ok else (self.run.failure or "the program failed")
        robot = self.run.robot
        return Outcome("success" if ok else "failure", list(robot.path), robot.heading, self.run.steps, reason)


def _node(expr: Expr, run: Execution) -> py_trees.behaviour.Behaviour:
    op, args = expr.op, expr.args
    name = str(expr) if len(str(expr)) <= 48 else op
    if op in QUERIES:
        return Query(name, expr, run)
    if op in ACTIONS:
        return Act(name, expr, run)
    if op in ("do-sequentially", "and"):
        return py_trees.composites.Sequence(op, memory=True, children=[_node(a, run) for a in args])
    if op == "or":
        return py_trees.composites.Selector(op, memory=True, children=[_node(a, run) for a in args])
    if op == "not":
        return py_trees.decorators.Inverter("not", _node(args[0], run))
    if op == "verify":
        return py_trees.decorators.PassThrough("verify", _node(args[0], run))
    if op == "do-n-times":
        times = args[0].value or 0
        if times == 0:
            return py_trees.behaviours.Success("do-n-times 0")
        return py_trees.decorators.Repeat(f"do-n-times {times}", _node(args[1], run), num_success=times)
    if op == "do-until":
        node = DoUntil("do-until", _node(args[0], run), _node(args[1], run), run)
        node._start = expr.start
        return node
    raise ValueError(f"position {expr.start}: {op!r} is not an RCL term this compiler knows")


def compile_program(program: Expr, robot: Robot, step_limit: int = DEFAULT_STEP_LIMIT) -> Program:
    """The py_trees subtree that runs ``program`` (already checked) on ``robot``."""
    run = Execution(robot, step_limit)
    return Program("rcl program", _node(program, run), run)


def run_compiled(program: Expr, robot: Robot, step_limit: int = DEFAULT_STEP_LIMIT, max_ticks: int = 1_000_000) -> Outcome:
    """Tick the compiled program until it ends (no sleeping)."""
    root = compile_program(program, robot, step_limit)
    root.setup_with_descendants()
    for _ in range(max_ticks):
        for _ in root.tick():
            pass
        if root.status != Status.RUNNING:
            break
    return root.outcome()
