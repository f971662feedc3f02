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

Interrupting. When a step is stopped while its work still runs (a timeout
decorator, a cancelled task, SIGTERM), :meth:`ThreadedStep.terminate` sets the
step's :attr:`~ThreadedStep.cancelled` event (work that loops should check it),
calls :meth:`~ThreadedStep.on_cancel` (by default ``subject.cancel()`` if the
subject has one; a plugin overrides it to halt its actuator, e.g. abort the
arm so every move in progress fails at once), and waits a bounded time
(:attr:`~ThreadedStep.cancel_wait_s`) for the work to unwind. When it has,
:meth:`~ThreadedStep.on_resume` (``subject.resume()``) readies the subject for
the next task; when it has not, the next work on that worker resumes first.
A tick is therefore never blocked for more than ``cancel_wait_s``, and the core
knows no plugin by name.

The module holds :class:`Worker` and :class:`ThreadedStep`.
"""

from __future__ import annotations

import concurrent.futures
import logging
import queue
import threading
import typing

import py_trees
from py_trees.common import Status

__all__ = ["ThreadedStep", "Worker"]

log = logging.getLogger("groundling.trees.threaded")

_Job = tuple[concurrent.futures.Future, typing.Callable[..., typing.Any], tuple[typing.Any, ...]]


class Worker:
    """The one thread a task's steps run on; closed with the runtime.

    A daemon thread of its own rather than a thread pool's: work that does not
    unwind after a cancel (a plugin ignoring it) must not keep the process from
    exiting, and :meth:`close` waits for it only a bounded time.
    """

    def __init__(self, name: str = "groundling-step") -> None:
        self.name = name
        self._jobs: queue.SimpleQueue[_Job | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._closed = False
        self._thread.start()

    def submit(self, fn: typing.Callable[..., typing.Any], *args: typing.Any) -> concurrent.futures.Future:
        """Run ``fn(*args)`` after the work submitted before it; the future holds its answer or exception."""
        if self._closed:
            raise RuntimeError(f"worker {self.name} is closed")
        future: concurrent.futures.Future = concurrent.futures.Future()
        self._jobs.put((future, fn, args))
        return future

    def _loop(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            future, fn, args = job
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(fn(*args))
            except BaseException as exc:  # the step reads it from the future
                future.set_exception(exc)

    def close(self, timeout: float = 5.0) -> None:
        """Cancel queued work and wait up to ``timeout`` seconds for the running one."""
        self._closed = True
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                break
            if job is not None:
                job[0].cancel()
        self._jobs.put(None)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.warning("worker %s still busy %gs after close; leaving it", self.name, timeout)


class ThreadedStep(py_trees.behaviour.Behaviour):
    """Subclasses give :meth:`subject` and :meth:`work`; set ``threaded = False`` for a check answered on the tick.

    ``cancelled`` is set when the step is stopped while its work runs; ``cancel_wait_s``
    bounds how long :meth:`terminate` waits for the work to end.
    """

    threaded = True
    worker_key = "groundling.worker"
    needs = "the groundling runtime (run them with groundling run or the daemon)"
    cancel_wait_s = 2.0

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.runtime: typing.Any = None
        self.future: concurrent.futures.Future[typing.Any] | None = None
        self.cancelled = threading.Event()

    def setup(self, **kwargs: typing.Any) -> None:
        self.runtime = kwargs.get("runtime")
        if self.runtime is None:
            raise RuntimeError(f"{type(self).__name__} needs {self.needs}")

    def subject(self) -> typing.Any:
        """The task state the step works on."""
        raise NotImplementedError

    def work(self, subject: typing.Any) -> bool:
        raise NotImplementedError

    def publish(self, subject: typing.Any) -> None:
        """Write what the work found to the blackboard: called on the tick, once the work succeeded.

        Work runs on the worker thread and must not touch the blackboard (only
        the tick writes it, so a tree never sees half a result); it leaves its
        result on the subject or on ``self``, and this writes it to the keys the
        step registered on its blackboard client.
        """

    # -- cancellation hooks ------------------------------------------------------------

    def on_cancel(self, subject: typing.Any) -> None:
        """Halt what the work drives (called on the tick thread while the work still runs): ``subject.cancel()``."""
        cancel = getattr(subject, "cancel", None)
        if callable(cancel):
            cancel()

    def on_resume(self, subject: typing.Any) -> None:
        """Undo :meth:`on_cancel` once no work of this step runs: ``subject.resume()``."""
        resume = getattr(subject, "resume", None)
        if callable(resume):
            resume()

    # -- lifecycle -----------------------------------------------------------------------

    def _run(self, subject: typing.Any, cancelled: threading.Event) -> bool:
        """On the worker: skip work stopped before it began; otherwise ready the subject and work."""
        if cancelled.is_set():
            return False
        self.on_resume(subject)  # work left over from a cancel that did not unwind in time has ended now
        return self.work(subject)

    def initialise(self) -> None:
        self.future = None
        self.feedback_message = ""
        self.cancelled = threading.Event()
        if self.threaded:
            worker = self.runtime.shared(self.worker_key, lambda: Worker(self.worker_key.replace(".", "-")))
            self.future = worker.submit(self._run, self.subject(), self.cancelled)

    def update(self) -> Status:
        if not self.threaded:
            subject = self.subject()
            ok = self.work(subject)
            if ok:
                self.publish(subject)
            return Status.SUCCESS if ok else Status.FAILURE
        assert self.future is not None
        if not self.future.done():
            return Status.RUNNING
        subject = self.subject()
        try:
            ok = self.future.result()
        except Exception as exc:  # a step's fault ends the step, with the reason shown
            self.feedback_message = f"{type(exc).__name__}: {exc}"
            if hasattr(subject, "problem"):
                subject.problem = subject.problem or str(exc)
            return Status.FAILURE
        if not ok:
            self.feedback_message = str(getattr(subject, "problem", ""))
            return Status.FAILURE
        self.publish(subject)
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        """Stopped while the work runs: signal it, halt the actuator, wait for it a bounded time."""
        future = self.future
        if new_status != Status.INVALID or future is None or future.done():
            return
        self.cancelled.set()
        if future.cancel():  # queued behind other work: it never starts
            return
        subject = self.subject()
        try:
            self.on_cancel(subject)
        except Exception as exc:  # stopping goes on: the wait below still bounds it
            log.warning("%s: cancelling raised %s: %s", self.name, type(exc).__name__, exc)
        try:
            future.result(timeout=self.cancel_wait_s)
        except concurrent.futures.TimeoutError:
            log.warning("%s: its work did not end within %gs of the cancel; it is left to finish", self.name, self.cancel_wait_s)
            self.feedback_message = f"stopped; its work did not end within {self.cancel_wait_s:g}s"
            return
        except Exception:  # the work ended (by failing, as a cancelled move does)
            pass
        try:
            self.on_resume(subject)
        except Exception as exc:
            log.warning("%s: resuming raised %s: %s", self.name, type(exc).__name__, exc)
