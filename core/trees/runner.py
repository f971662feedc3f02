"""Ticking a loaded tree until it ends, and stopping it cleanly when asked.

:class:`TreeRunner` is the one tick loop the CLI and the daemon share. It sets
the tree up (passing ``runtime=`` to every behaviour's ``setup``), ticks at a
fixed rate until the root succeeds or fails, records each node's last status,
and, when its stop event is set (Ctrl-C, SIGTERM, daemon shutdown), its cancel
event is set (a task cancelled by id), its deadline passes (``timeout_s``) or a
behaviour raises, stops the root so every running behaviour's ``terminate``
runs (a threaded step halts its actuator there) before the tree is shut down.
"""

from __future__ import annotations

import dataclasses
import io
import threading
import time
import typing
import uuid

import py_trees
from py_trees.common import Status

from groundling.trees.loader import LoadedTree

Outcome = typing.Literal["success", "failure", "interrupted", "cancelled", "timeout", "error"]
INTERRUPTIONS: frozenset[str] = frozenset({"interrupted", "cancelled", "timeout"})  # outcomes where the run was stopped from outside


@dataclasses.dataclass
class NodeStatus:
    """One node's last status after a run: success, failure, running, stopped (was running when
    its parent or the run stopped it) or invalid (never ticked)."""

    name: str
    form: str
    source: str
    depth: int
    status: str

    def as_dict(self) -> dict[str, typing.Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class RunResult:
    """How a run ended. ``status`` is success, failure, interrupted (the stop event), cancelled (the cancel
    event), timeout (the deadline passed) or error (a behaviour raised)."""

    tree: str
    status: Outcome
    ticks: int
    seconds: float
    reason: str = ""
    nodes: list[NodeStatus] = dataclasses.field(default_factory=list)
    interruption: str = ""  # interrupted / cancelled / timeout when the run was stopped from outside, even if stopping then raised

    def as_dict(self) -> dict[str, typing.Any]:
        return {
            "tree": self.tree,
            "status": self.status,
            "ticks": self.ticks,
            "seconds": round(self.seconds, 4),
            "reason": self.reason,
            "nodes": [n.as_dict() for n in self.nodes],
        }


class _LastStatus(py_trees.visitors.VisitorBase):
    """Remembers the status each node had the last time it was ticked."""

    def __init__(self) -> None:
        super().__init__(full=False)
        self.last: dict[uuid.UUID, Status] = {}
        self.visited: dict[uuid.UUID, Status] = {}

    def initialise(self) -> None:
        self.visited = {}

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        self.last[behaviour.id] = behaviour.status
        self.visited[behaviour.id] = behaviour.status


class TreeRunner:
    """Runs one loaded tree to its end.

    ``rate_hz`` of 0 ticks as fast as possible. ``show`` (a text stream) gets
    py_trees' unicode drawing of the tree whenever a tick changes a status.
    ``cancel`` (an event) and ``timeout_s`` (seconds from the start of
    :meth:`run`) interrupt the run like ``stop``, with their own outcome.
    """

    def __init__(
        self,
        tree: LoadedTree,
        runtime: typing.Any = None,
        *,
        rate_hz: float = 30.0,
        stop: threading.Event | None = None,
        show: typing.TextIO | None = None,
        setup_timeout: float = 30.0,
        cancel: threading.Event | None = None,
        timeout_s: float | None = None,
    ) -> None:
        if timeout_s is not None and not timeout_s > 0:
            raise ValueError("timeout_s must be above 0 seconds")
        self.tree = tree
        self.runtime = runtime
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.stop = stop or threading.Event()
        self.show = show
        self.setup_timeout = setup_timeout
        self.cancel = cancel or threading.Event()
        self.timeout_s = timeout_s
        self._recorder = _LastStatus()

    def run(self, blackboard: typing.Mapping[str, typing.Any] | None = None) -> RunResult:
        """Apply the blackboard, set up, tick to the end; never raises for a behaviour's fault."""
        started = time.monotonic()
        try:
            self.tree.apply_blackboard(blackboard)
        except ValueError as exc:
            return self._result("error", 0, started, str(exc))
        bt = py_trees.trees.BehaviourTree(self.tree.root)
        bt.add_visitor(self._recorder)
        status: Outcome = "interrupted"
        reason = "stopped on request"
        ticks = 0
        try:
            # py_trees enforces the setup timeout with a signal, which only the main thread may use
            on_main = threading.current_thread() is threading.main_thread()
            timeout = self.setup_timeout if on_main else py_trees.common.Duration.INFINITE
            bt.setup(timeout=timeout, runtime=self.runtime)
        except Exception as exc:
            self._close(bt)
            return self._result("error", 0, started, f"setup failed: {self._culprit(exc)} raised {type(exc).__name__}: {exc}")
        previous: dict[uuid.UUID, Status] | None = None
        deadline = started + self.timeout_s if self.timeout_s is not None else None
        try:
            while True:
                interruption = self._interruption(deadline)
                if interruption is not None:
                    status, reason = interruption
                    break
                tick_start = time.monotonic()
                ticks += 1
                try:
                    bt.tick()
                except Exception as exc:
                    status, reason = "error", f"{self._culprit(exc)} raised {type(exc).__name__}: {exc}"
                    break
                if self.show is not None and self._recorder.visited != previous:
                    previous = dict(self._recorder.visited)
                    self._draw(bt.count)
                root_status = self.tree.root.status
                if root_status == Status.SUCCESS:
                    status, reason = "success", ""
                    break
                if root_status == Status.FAILURE:
                    status, reason = "failure", self._failure_reason()
                    break
                if self.period:
                    pause = self.period - (time.monotonic() - tick_start)
                    if deadline is not None:
                        pause = min(pause, deadline - time.monotonic())
                    self._pause(pause)
        finally:
            problem = self._close(bt)
        stopped_by = status if status in INTERRUPTIONS else ""
        if problem and status != "error":
            status, reason = "error", problem
        result = self._result(status, ticks, started, reason)
        result.interruption = stopped_by
        return result

    def _pause(self, seconds: float) -> None:
        """Wait until the next tick is due, waking early for the stop event and (within 20 ms) a cancel."""
        end = time.monotonic() + seconds
        while not self.cancel.is_set():
            remaining = end - time.monotonic()
            if remaining <= 0 or self.stop.wait(min(remaining, 0.02)):
                return

    def _interruption(self, deadline: float | None) -> tuple[Outcome, str] | None:
        """Why the run must stop before the next tick, if it must."""
        if self.stop.is_set():
            return "interrupted", "stopped on request"
        if self.cancel.is_set():
            return "cancelled", "cancelled on request"
        if deadline is not None and time.monotonic() >= deadline:
            return "timeout", f"the deadline of {self.timeout_s:g}s passed"
        return None

    def _close(self, bt: py_trees.trees.BehaviourTree) -> str:
        """Stop what still runs (each running behaviour's ``terminate``), then shut the tree down.

        Returns a reason when a behaviour raised while stopping; the rest are still stopped.
        """
        problems: list[str] = []
        if self.tree.root.status == Status.RUNNING:
            try:
                self.tree.root.stop(Status.INVALID)
            except Exception as exc:
                problems.append(f"{self._culprit(exc)} raised {type(exc).__name__} while stopping: {exc}")
                for node in self.tree.root.iterate():  # children first: stop each one still running
                    if node.status == Status.RUNNING:
                        try:
                            node.stop(Status.INVALID)
                        except Exception:
                            node.status = Status.INVALID
        for node in self.tree.root.iterate():
            try:
                node.shutdown()
            except Exception as exc:
                source = self.tree.sources.get(node.id)
                problems.append(f"node {node.name!r}" + (f" ({source})" if source else "") + f" raised {type(exc).__name__} in shutdown: {exc}")
        return "; ".join(problems)

    def _result(self, status: Outcome, ticks: int, started: float, reason: str) -> RunResult:
        return RunResult(self.tree.name, status, ticks, time.monotonic() - started, reason, self.statuses())

    def statuses(self) -> list[NodeStatus]:
        """Each node's last ticked status (``invalid`` if it never ran)."""
        out = []
        for depth, node in self.tree.nodes():
            source = self.tree.sources.get(node.id)
            last = self._recorder.last.get(node.id, Status.INVALID)
            # a node still running at its last tick and invalid now was stopped (parallel, timeout, Ctrl-C)
            label = "stopped" if last == Status.RUNNING and node.status == Status.INVALID else last.value.lower()
            out.append(NodeStatus(node.name, source.form if source else type(node).__name__, str(source or ""), depth, label))
        return out

    def _culprit(self, exc: BaseException) -> str:
        """The innermost behaviour of ours on the traceback: the node that raised."""
        node: py_trees.behaviour.Behaviour = self.tree.root
        known = {n.id for _, n in self.tree.nodes()}
        frame = exc.__traceback__
        while frame is not None:
            owner = frame.tb_frame.f_locals.get("self")
            if isinstance(owner, py_trees.behaviour.Behaviour) and owner.id in known:
                node = owner
            frame = frame.tb_next
        source = self.tree.sources.get(node.id)
        return f"node {node.name!r}" + (f" ({source})" if source else "")

    def _failure_reason(self) -> str:
        """Follow the failure down from the root to the node that caused it, as a one-line reason.

        At each level the last child that failed is the one that made its parent
        fail (a sequence stops there, a selector ran out there); a node with no
        failed child (a leaf, or an ``invert`` over a success) is the cause.
        """
        node = self.tree.root
        while True:
            failed = [c for c in node.children if self._recorder.last.get(c.id) == Status.FAILURE]
            if not failed:
                break
            node = failed[-1]
        source = self.tree.sources.get(node.id)
        feedback = f": {node.feedback_message}" if node.feedback_message else ""
        return f"{node.name!r} failed" + (f" ({source})" if source else "") + feedback

    def _draw(self, tick: int) -> None:
        assert self.show is not None
        text = io.StringIO()
        text.write(f"--- tick {tick} ---\n")
        text.write(py_trees.display.unicode_tree(self.tree.root, show_status=True))
        text.write("\n")
        self.show.write(text.getvalue())
        self.show.flush()
