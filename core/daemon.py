"""The daemon: a long-running agent that takes tasks over zenoh and runs them one at a time.

Protocol (keys under ``groundling/<robot>/``):

* ``task`` — a :class:`~groundling.bus.messages.TaskRequest`, sent as a query
  (the reply is the task's first event: ``queued``, or ``failed`` with
  ``bad_input`` when the request is refused) or as a put (fire and forget);
* ``task/cancel`` — a :class:`~groundling.bus.messages.TaskCancel`, as a query
  (the reply is the task's latest event: ``cancelled`` for a queued task, still
  ``running`` for one being interrupted) or as a put;
* ``event/task/<id>`` — :class:`~groundling.bus.messages.TaskEvent` s: queued,
  running, succeeded, failed (with a reason), cancelled (with the reason). A
  query on this key answers with the task's latest event, so a client that
  missed one can catch up.

The daemon answers whoever is on the network, so what a request may make it do
is narrow. A task names a tree (a shipped one or one in the configured tree
folders, by name, never by path) or carries its tree inline, size-limited; no
event ever carries more than a clipped one-line reason, and loading errors name
the tree, not the daemon's folders. Task ids are idempotent: checking an id and
taking it are one step under a lock, so the same id sent twice, at once or
not, runs once and the second sender gets the first's latest event.

A request is checked when it arrives (message decodes, tree is found and loads),
so bad input fails at once with a one-line reason while the daemon keeps
serving. A tree that fails or raises fails its task, never the daemon. A
task's deadline (``timeout_s``), a cancel request and SIGTERM each interrupt
the running task: its running steps are terminated (a threaded step halts its
actuator and is waited for a bounded time) and it ends ``cancelled`` with the
reason; queued tasks cancelled by id, or pending at shutdown, never start.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import queue
import threading
import typing
from pathlib import Path

import py_trees

from groundling.bus import keys
from groundling.bus.codec import MessageError, decode, encode
from groundling.bus.messages import TASK_CANCEL_KEY, TaskCancel, TaskEvent, TaskRequest, clip
from groundling.resources import available_trees, find_named_tree
from groundling.runtime import Runtime
from groundling.trees.errors import TreeError
from groundling.trees.loader import LoadedTree, load_tree, load_tree_text
from groundling.trees.runner import RunResult, TreeRunner

log = logging.getLogger("groundling.daemon")

HISTORY = 1000  # latest events kept for status queries and repeated ids
SHUTDOWN_REASON = "interrupted: the daemon is shutting down"


@dataclasses.dataclass
class _Task:
    request: TaskRequest
    tree: LoadedTree
    label: str
    cancel: threading.Event = dataclasses.field(default_factory=threading.Event)
    cancel_reason: str = ""
    started: bool = False


def _label(request: TaskRequest, tree: LoadedTree | None = None) -> str:
    """What events call the tree: its name, or ``<inline NAME>`` for a tree sent as text."""
    if request.tree:
        return request.tree
    return clip(f"<inline {tree.name}>", 80) if tree is not None else "<inline>"


MAX_EVENT_NODES = 2000  # a task event lists at most this many node statuses ...
MAX_NODE_TEXT = 120  # ... each name and source clipped, so an event stays far below the codec's 1 MiB header


def _event_nodes(result: RunResult) -> list[dict[str, typing.Any]]:
    """The run's node statuses, bounded: a tree of 10,000 behaviours with long names still makes a sendable event."""
    nodes = []
    for node in result.nodes[:MAX_EVENT_NODES]:
        entry = node.as_dict()
        entry["name"], entry["source"] = clip(entry["name"], MAX_NODE_TEXT), clip(entry["source"], MAX_NODE_TEXT)
        nodes.append(entry)
    return nodes


class Daemon:
    """Serves tasks until ``stop`` is set. ``serve()`` blocks; run it on the main thread or a worker."""

    def __init__(self, runtime: Runtime, stop: threading.Event | None = None) -> None:
        self.runtime = runtime
        self.stop = stop or threading.Event()
        self.ready = threading.Event()
        self._queue: queue.Queue[_Task] = queue.Queue()
        self._latest: collections.OrderedDict[str, TaskEvent] = collections.OrderedDict()
        self._active: dict[str, _Task] = {}  # queued or running, by id
        self._lock = threading.Lock()  # guards _latest, _active and each task's started/cancel
        self._admitting = threading.Lock()  # one request checked and taken at a time: ids are idempotent
        self.completed = 0

    # -- events --------------------------------------------------------------

    def _publish(self, event: TaskEvent, *, remember: bool = True) -> None:
        """Send ``event``; remembered (for status queries and repeated ids) unless it answers no task id."""
        if remember:
            with self._lock:
                self._latest[event.id] = event
                self._latest.move_to_end(event.id)
                while len(self._latest) > HISTORY:
                    self._latest.popitem(last=False)
        level = logging.WARNING if event.state == "failed" else logging.INFO
        log.log(level, "task %s (%s): %s%s", event.id, event.tree or "?", event.state, f": {event.reason}" if event.reason else "")
        self.runtime.bus.put(f"{keys.TASK_EVENTS}/{event.id}", encode(event))

    def latest(self, task_id: str) -> TaskEvent | None:
        """The latest event of task ``task_id``, if the daemon still remembers it."""
        with self._lock:
            return self._latest.get(task_id)

    def _refuse(self, request: TaskRequest, reason: str) -> TaskEvent:
        event = TaskEvent(request.id, "failed", _label(request), reason, bad_input=True)
        self._publish(event)
        return event

    # -- accepting -------------------------------------------------------------

    def accept(self, payload: bytes) -> TaskEvent:
        """Check a request and queue it; the returned event says which happened (or what a repeated id is doing)."""
        try:
            request = decode(payload, TaskRequest)
        except MessageError as exc:
            self.runtime.bus.drop(exc.kind, str(exc))
            event = TaskEvent(id="rejected", state="failed", reason=f"malformed task message ({exc})", bad_input=True)
            self._publish(event, remember=False)  # "rejected" is no task: a real task may still take that id
            return event
        with self._admitting:
            known = self._known(request.id)
            if known is not None:  # a client repeating its request: answer, do not run it twice
                return known
            return self._admit(request)

    def _known(self, task_id: str) -> TaskEvent | None:
        """The latest event of a task with this id, if one was ever taken (queued tasks are never forgotten)."""
        with self._lock:
            event = self._latest.get(task_id)
            task = self._active.get(task_id)
        if event is None and task is not None:  # its event fell out of the history while it waited
            event = TaskEvent(task_id, "running" if task.started else "queued", task.label)
        return event

    def _admit(self, request: TaskRequest) -> TaskEvent:
        """Find and load the request's tree and queue it, or refuse it; called with ``_admitting`` held."""
        tree_or_reason = self._load(request)
        if isinstance(tree_or_reason, str):
            return self._refuse(request, tree_or_reason)
        task = _Task(request, tree_or_reason, _label(request, tree_or_reason))
        with self._lock:
            self._active[request.id] = task
        self._queue.put(task)
        event = TaskEvent(request.id, "queued", task.label, f"position {self._queue.qsize()}")
        self._publish(event)
        return event

    def _load(self, request: TaskRequest) -> LoadedTree | str:
        """The request's tree, or the one-line reason it cannot be had (quoting no file)."""
        registry, unavailable = self.runtime.behaviours(), self.runtime.plugins.unavailable()
        dirs = self.runtime.config.tree_dirs()
        path: Path | None = None
        try:
            if request.tree:
                path = find_named_tree(request.tree, dirs)
                if path is None:
                    return f"unknown tree {request.tree!r}; available: {', '.join(available_trees(dirs)) or 'none'}"
                return load_tree(path, registry, unavailable)
            return load_tree_text(request.tree_text, registry, unavailable, origin=f"<task {request.id}>")
        except TreeError as exc:
            reason = str(exc)
            if path is not None:  # name the tree, not where the daemon keeps it
                reason = reason.replace(str(path), path.name)
            return reason
        except ValueError as exc:  # a name that is not a tree name
            return str(exc)
        except Exception as exc:  # a loader fault refuses the task, never the daemon; its text may quote the file
            log.warning("task %s: loading its tree raised %s", request.id, type(exc).__name__, exc_info=True)
            return f"the tree could not be loaded ({type(exc).__name__})"

    def _on_query(self, key: str, payload: bytes) -> list[tuple[str, bytes]]:
        return [(key, encode(self.accept(payload)))]

    def _on_put(self, key: str, payload: bytes) -> None:
        self.accept(payload)

    def _on_status_query(self, key: str, payload: bytes) -> list[tuple[str, bytes]]:
        event = self.latest(key.rsplit("/", 1)[-1])
        return [(key, encode(event))] if event is not None else []

    # -- cancelling --------------------------------------------------------------

    def cancel(self, task_id: str, reason: str = "") -> TaskEvent:
        """Cancel a queued task (it never starts) or interrupt a running one; the answer is its latest event.

        A task already ended answers with its final event; an id the daemon
        does not know is answered with a refusal that is not remembered.
        """
        reason = reason or "cancelled on request"
        with self._lock:
            task = self._active.get(task_id)
            queued = False
            if task is not None and not task.cancel.is_set():  # a second cancel changes nothing
                task.cancel_reason = reason
                task.cancel.set()  # a queued task is skipped; a running one's runner stops within a tick
                queued = not task.started
                if queued:
                    del self._active[task_id]
        if task is not None and queued:
            event = TaskEvent(task_id, "cancelled", task.label, f"cancelled before it started: {reason}")
            self._publish(event)
            return event
        known = self._known(task_id)
        if known is not None:
            return known
        return TaskEvent(task_id, "failed", reason=f"no task {task_id} is known to this daemon", bad_input=True)

    def _cancel_request(self, payload: bytes) -> TaskEvent:
        try:
            request = decode(payload, TaskCancel)
        except MessageError as exc:
            self.runtime.bus.drop(exc.kind, str(exc))
            return TaskEvent(id="rejected", state="failed", reason=f"malformed cancel message ({exc})", bad_input=True)
        log.info("cancel requested for task %s%s", request.id, f": {request.reason}" if request.reason else "")
        return self.cancel(request.id, request.reason)

    def _on_cancel_query(self, key: str, payload: bytes) -> list[tuple[str, bytes]]:
        return [(key, encode(self._cancel_request(payload)))]

    def _on_cancel_put(self, key: str, payload: bytes) -> None:
        self._cancel_request(payload)

    # -- running ---------------------------------------------------------------

    def serve(self) -> int:
        """Take and run tasks until stopped; returns the number of tasks run."""
        bus = self.runtime.bus
        bus.queryable(keys.TASK, self._on_query)
        bus.subscribe(keys.TASK, self._on_put)
        bus.queryable(TASK_CANCEL_KEY, self._on_cancel_query)
        bus.subscribe(TASK_CANCEL_KEY, self._on_cancel_put)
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
        with self._lock:
            if task.cancel.is_set():  # cancelled while queued: its event is out already
                task.tree.release()
                return
            task.started = True
        self._publish(TaskEvent(request.id, "running", task.label))
        py_trees.blackboard.Blackboard.storage.clear()  # each task starts from its own blackboard
        try:
            runner = TreeRunner(
                task.tree, self.runtime, rate_hz=self.runtime.config.tick_rate_hz, stop=self.stop, cancel=task.cancel, timeout_s=request.timeout_s
            )
            result = runner.run(request.blackboard)
        except Exception as exc:  # the runner guards behaviours; this guards the runner
            self._publish(TaskEvent(request.id, "failed", task.label, f"internal error: {type(exc).__name__}: {exc}"))
            return
        finally:
            self.completed += 1
            task.tree.release()  # py_trees' client registry would otherwise grow by every task
            with self._lock:
                self._active.pop(request.id, None)
        self._publish(self._outcome(task, result))

    def _outcome(self, task: _Task, result: RunResult) -> TaskEvent:
        """The final event of a run: succeeded, failed, or cancelled with why it was interrupted."""
        request, nodes = task.request, _event_nodes(result)
        if result.status == "success":
            return TaskEvent(request.id, "succeeded", task.label, nodes=nodes)
        if result.interruption == "interrupted":
            reason = SHUTDOWN_REASON
        elif result.interruption == "cancelled":
            reason = task.cancel_reason or "cancelled on request"
        elif result.interruption == "timeout":
            reason = f"the task's deadline of {request.timeout_s:g}s passed"
        else:
            return TaskEvent(request.id, "failed", task.label, result.reason, nodes=nodes)
        if result.status == "error":  # a behaviour raised while being stopped: say so too
            reason = f"{reason} ({result.reason})"
        return TaskEvent(request.id, "cancelled", task.label, reason, nodes=nodes)

    def _drain(self) -> None:
        while True:
            try:
                task = self._queue.get_nowait()
            except queue.Empty:
                return
            with self._lock:
                skipped = task.cancel.is_set()
                task.cancel.set()
                self._active.pop(task.request.id, None)
            task.tree.release()
            if not skipped:
                self._publish(TaskEvent(task.request.id, "cancelled", task.label, "the daemon shut down before the task ran"))
