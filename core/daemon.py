"""The daemon: a long-running agent that takes tasks over zenoh and runs them one at a time.

Protocol (keys under ``groundling/<robot>/``):

* ``task`` — a :class:`~groundling.bus.messages.TaskRequest`, sent as a query
  (the reply is the task's first event: ``queued``, or ``failed`` with
  ``bad_input`` when the request is refused) or as a put (fire and forget);
* ``event/task/<id>`` — :class:`~groundling.bus.messages.TaskEvent` s: queued,
  running, succeeded, failed (with a reason). A query on this key answers with
  the task's latest event, so a client that missed one can catch up.

A request is checked when it arrives (message decodes, tree is found and loads),
so bad input fails at once with a one-line reason while the daemon keeps
serving. A tree that fails or raises fails its task, never the daemon. SIGTERM
interrupts the running task cleanly and fails the queued ones.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import queue
import threading

import py_trees

from groundling.bus import keys
from groundling.bus.codec import MessageError, decode, encode
from groundling.bus.messages import TaskEvent, TaskRequest
from groundling.resources import available_trees, find_tree
from groundling.runtime import Runtime
from groundling.trees.errors import TreeError
from groundling.trees.loader import LoadedTree, load_tree
from groundling.trees.runner import TreeRunner

log = logging.getLogger("groundling.daemon")

HISTORY = 1000  # latest events kept for status queries


@dataclasses.dataclass
class _Task:
    request: TaskRequest
    tree: LoadedTree


class Daemon:
    """Serves tasks until ``stop`` is set. ``serve()`` blocks; run it on the main thread or a worker."""

    def __init__(self, runtime: Runtime, stop: threading.Event | None = None) -> None:
        self.runtime = runtime
        self.stop = stop or threading.Event()
        self.ready = threading.Event()
        self._queue: queue.Queue[_Task] = queue.Queue()
        self._latest: collections.OrderedDict[str, TaskEvent] = collections.OrderedDict()
        self._lock = threading.Lock()
        self.completed = 0

    # -- events --------------------------------------------------------------

    def _publish(self, event: TaskEvent) -> None:
        with self._lock:
            self._latest[event.id] = event
            self._latest.move_to_end(event.id)
            while len(self._latest) > HISTORY:
                self._latest.popitem(last=False)
        level = logging.WARNING if event.state == "failed" else logging.INFO
        log.log(level, "task %s (%s): %s%s", event.id, event.tree or "?", event.state, f": {event.reason}" if event.reason else "")
        self.runtime.bus.put(f"{keys.TASK_EVENTS}/{event.id}", encode(event))

    # -- accepting -------------------------------------------------------------

    def accept(self, payload: bytes) -> TaskEvent:
        """Check a request and queue it; the returned event says which happened."""
        try:
            request = decode(payload, TaskRequest)
        except MessageError as exc:
            self.runtime.bus.drop(exc.kind, str(exc))
            event = TaskEvent(id="rejected", state="failed", reason=f"malformed task message ({exc})", bad_input=True)
            self._publish(event)
            return event
        with self._lock:
            known = self._latest.get(request.id)
        if known is not None:  # a client repeating its request: answer, do not run it twice
            return known
        path = find_tree(request.tree, self.runtime.config.tree_dirs())
        if path is None:
            known = ", ".join(available_trees(self.runtime.config.tree_dirs())) or "none"
            event = TaskEvent(request.id, "failed", request.tree, f"unknown tree {request.tree!r}; available: {known}", bad_input=True)
            self._publish(event)
            return event
        try:
            tree = load_tree(path, self.runtime.behaviours(), self.runtime.plugins.unavailable())
        except TreeError as exc:
            event = TaskEvent(request.id, "failed", request.tree, str(exc), bad_input=True)
            self._publish(event)
            return event
        self._queue.put(_Task(request, tree))
        event = TaskEvent(request.id, "queued", request.tree, f"position {self._queue.qsize()}")
        self._publish(event)
        return event

    def _on_query(self, key: str, payload: bytes) -> list[tuple[str, bytes]]:
        return [(key, encode(self.accept(payload)))]

    def _on_put(self, key: str, payload: bytes) -> None:
        self.accept(payload)

    def _on_status_query(self, key: str, payload: bytes) -> list[tuple[str, bytes]]:
        task_id = key.rsplit("/", 1)[-1]
        with self._lock:
            event = self._latest.get(task_id)
        return [(key, encode(event))] if event is not None else []

    # -- running ---------------------------------------------------------------

    def serve(self) -> int:
        """Take and run tasks until stopped; returns the number of tasks run."""
        bus = self.runtime.bus
        bus.queryable(keys.TASK, self._on_query)
        bus.subscribe(keys.TASK, self._on_put)
        bus.queryable(f"{keys.TASK_EVENTS}/*", self._on_status_query)
        log.info("daemon for robot %r serving on %s", self.runtime.config.robot, bus.key(keys.TASK))
        self.ready.set()
        try:
            while not self.stop.is_set():
                try:
                    task = self._queue.get(timeout=0.1)
                except queue.Empty:
                    continue
                self._run(task)
        finally:
            self._drain()
            log.info("daemon stopped after %d task(s)", self.completed)
        return self.completed

    def _run(self, task: _Task) -> None:
        request = task.request
        self._publish(TaskEvent(request.id, "running", request.tree))
        py_trees.blackboard.Blackboard.storage.clear()  # each task starts from its own blackboard
        try:
            result = TreeRunner(task.tree, self.runtime, rate_hz=self.runtime.config.tick_rate_hz, stop=self.stop).run(request.blackboard)
        except Exception as exc:  # the runner guards behaviours; this guards the runner
            self._publish(TaskEvent(request.id, "failed", request.tree, f"internal error: {type(exc).__name__}: {exc}"))
            return
        finally:
            self.completed += 1
        nodes = [n.as_dict() for n in result.nodes]
        if result.status == "success":
            self._publish(TaskEvent(request.id, "succeeded", request.tree, nodes=nodes))
        else:
            reason = "interrupted: the daemon is shutting down" if result.status == "interrupted" else result.reason
            self._publish(TaskEvent(request.id, "failed", request.tree, reason, nodes=nodes))

    def _drain(self) -> None:
        while True:
            try:
                task = self._queue.get_nowait()
            except queue.Empty:
                return
            self._publish(TaskEvent(task.request.id, "failed", task.request.tree, "the daemon shut down before the task ran"))


