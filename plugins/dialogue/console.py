"""The console dialogue channel: say to the terminal, ask and read an answer from it.

``say`` writes ``robot: <text>`` to standard output. ``ask`` prints the prompt
and answers with the next line of standard input. One background thread reads
standard input for the whole process (a blocked ``readline`` cannot be
cancelled, so there must never be two); lines typed or piped before a question
is asked are kept for the next question, so ``printf 'yes\\n' | groundling run``
answers a tree's first question.

Behaviour ``console.ask`` asks ``prompt`` (with ``{/blackboard/key}`` placeholders
filled, as ``say`` does) and stores the answer under ``key``
on the blackboard; it fails when input ends or ``timeout`` seconds pass.
"""

from __future__ import annotations

import collections
import sys
import threading
import time
from concurrent.futures import Future

import py_trees
from py_trees.common import Status

from groundling import hookimpl
from groundling.trees.nodes import register_placeholders, render


class _Stdin:
    """The process-wide reader of standard input, handing lines to waiting questions in order."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._waiting: collections.deque[Future[str]] = collections.deque()
        self._lines: collections.deque[str] = collections.deque()
        self._eof = False
        self._thread: threading.Thread | None = None

    def next_line(self) -> Future[str]:
        future: Future[str] = Future()
        with self._lock:
            if self._lines:
                future.set_result(self._lines.popleft())
            elif self._eof:
                future.set_exception(EOFError("standard input is closed"))
            else:
                self._waiting.append(future)
                if self._thread is None:
                    self._thread = threading.Thread(target=self._read, name="groundling-console-stdin", daemon=True)
                    self._thread.start()
        return future

    def _read(self) -> None:
        while True:
            try:
                line = sys.stdin.readline()
            except (OSError, ValueError):
                line = ""
            with self._lock:
                if not line:
                    self._eof = True
                    while self._waiting:
                        self._waiting.popleft().set_exception(EOFError("standard input is closed"))
                    return
                text = line.rstrip("\r\n")
                while self._waiting and self._waiting[0].cancelled():
                    self._waiting.popleft()
                if self._waiting:
                    self._waiting.popleft().set_result(text)
                else:
                    self._lines.append(text)


_STDIN = _Stdin()


@hookimpl
def groundling_say(text: str) -> None:
    print(f"robot: {text}", flush=True)


@hookimpl
def groundling_ask(prompt: str) -> Future[str]:
    print(f"robot asks: {prompt}", flush=True)
    return _STDIN.next_line()


class Ask(py_trees.behaviour.Behaviour):
    """Ask a question on the console and put the answer on the blackboard.

    Reads the keys the prompt's placeholders name; writes ``key``.
    """

    def __init__(self, name: str, prompt: str, key: str, timeout: float | None = None) -> None:
        super().__init__(name)
        self.prompt = prompt
        self.key = key if key.startswith("/") else "/" + key
        self.bb = self.attach_blackboard_client(name=name)
        register_placeholders(self.bb, prompt)
        self.bb.register_key(key=self.key.split(".", 1)[0], access=py_trees.common.Access.WRITE)
        self.timeout = timeout
        self._future: Future[str] | None = None
        self._deadline = 0.0

    def initialise(self) -> None:
        self._future = groundling_ask(render(self.prompt, self.bb))
        self._deadline = time.monotonic() + self.timeout if self.timeout else float("inf")

    def update(self) -> Status:
        assert self._future is not None
        if not self._future.done():
            if time.monotonic() > self._deadline:
                self.feedback_message = f"no answer within {self.timeout}s"
                return Status.FAILURE
            return Status.RUNNING
        try:
            answer = self._future.result()
        except EOFError as exc:
            self.feedback_message = f"no answer: {exc}"
            return Status.FAILURE
        self.bb.set(self.key, answer, overwrite=True)
        self.feedback_message = f"answered {answer!r}"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self._future is not None and not self._future.done():
            self._future.cancel()  # the reader skips cancelled questions
        self._future = None


@hookimpl
def groundling_behaviours() -> dict[str, type[py_trees.behaviour.Behaviour]]:
    return {"ask": Ask}
