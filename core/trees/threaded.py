"""Behaviours whose work takes seconds: run it on a worker thread, report RUNNING until it is done.

A tick must never block (py_trees' rule), yet a task step often does: a
pick-and-place, waiting for a person, a look that renders a frame. A
:class:`ThreadedStep` hands its :meth:`~ThreadedStep.work` to a worker in
``initialise``, answers RUNNING while it runs, then SUCCESS or FAILURE by its
answer; an exception becomes a FAILURE whose feedback message says why. All
steps of one task share one worker thread (``worker_key``), so they never
overlap, as one robot's arm and camera cannot be in two places either; a
step with ``threaded = False`` answers at once on the tick (a quick check).

The task's state is one object per runtime, found by :meth:`ThreadedStep.subject`
(typically ``runtime.shared(KEY, make)``); when its step fails, the subject's
``problem`` attribute, if it has one, carries the reason to the next step (an
"ask for help" fallback, say).

The module holds :class:`Worker` and :class:`ThreadedStep`.
"""

from __future__ import annotations

import concurrent.futures
import typing

import py_trees
from py_trees.common import Status

__all__ = ["ThreadedStep", "Worker"]


class Worker:
    """The one thread a task's steps run on; closed with the runtime."""

    def __init__(self, name: str = "groundling-step") -> None:
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix=name)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class ThreadedStep(py_trees.behaviour.Behaviour):
    """Subclasses give :meth:`subject` and :meth:`work`; set ``threaded = False`` for a check answered on the tick."""

    threaded = True
    worker_key = "groundling.worker"
    needs = "the groundling runtime (run them with groundling run or the daemon)"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.runtime: typing.Any = None
        self.future: concurrent.futures.Future[typing.Any] | None = None

    def setup(self, **kwargs: typing.Any) -> None:
        self.runtime = kwargs.get("runtime")
        if self.runtime is None:
            raise RuntimeError(f"{type(self).__name__} needs {self.needs}")

    def subject(self) -> typing.Any:
        """The task state the step works on."""
        raise NotImplementedError

    def work(self, subject: typing.Any) -> bool:
        raise NotImplementedError

    def initialise(self) -> None:
        self.future = None
        self.feedback_message = ""
        if self.threaded:
            worker = self.runtime.shared(self.worker_key, lambda: Worker(self.worker_key.replace(".", "-")))
            self.future = worker.pool.submit(self.work, self.subject())

    def update(self) -> Status:
        if not self.threaded:
            return Status.SUCCESS if self.work(self.subject()) else Status.FAILURE
        assert self.future is not None
        if not self.future.done():
            return Status.RUNNING
        subject = self.subject()
        try:
            ok = self.future.result()
        except Exception as exc:  # noqa: BLE001 - a step's fault ends the step, with the reason shown
            self.feedback_message = f"{type(exc).__name__}: {exc}"
            if hasattr(subject, "problem"):
                subject.problem = subject.problem or str(exc)
            return Status.FAILURE
        if not ok:
            self.feedback_message = str(getattr(subject, "problem", ""))
        return Status.SUCCESS if ok else Status.FAILURE
