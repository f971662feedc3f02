"""The daemon's client: submit a task and, if asked, follow it to its end.

The client chooses the task id and subscribes to the task's events *before*
sending the request, so no event can slip past between the daemon's answer and
the subscription; it also asks for the latest event now and then, so a dropped
sample only delays the outcome instead of hiding it. :func:`cancel` asks the
daemon to cancel a task by id and, if asked, follows it to its end.
"""

from __future__ import annotations

import queue
import time
import typing

from groundling.bus import keys
from groundling.bus.codec import MessageError, decode, encode
from groundling.bus.messages import TASK_CANCEL_KEY, TaskCancel, TaskEvent, TaskRequest
from groundling.bus.session import Bus


class NoDaemon(RuntimeError):
    """Nobody answered on ``groundling/<robot>/task``."""


def submit(
    bus: Bus,
    request: TaskRequest,
    *,
    wait: bool = False,
    connect_timeout: float = 5.0,
    timeout: float | None = None,
    on_event: typing.Callable[[TaskEvent], None] | None = None,
) -> TaskEvent:
    """Send ``request``; return its first event, or with ``wait`` its final one."""
    events: queue.Queue[TaskEvent] = queue.Queue()
    if wait:
        bus.subscribe_messages(f"{keys.TASK_EVENTS}/{request.id}", TaskEvent, lambda _k, e: events.put(e))
    replies = bus.query(keys.TASK, encode(request), timeout=2.0, wait_for_answer=connect_timeout)
    if not replies:
        raise NoDaemon(f"no daemon answered on {bus.key(keys.TASK)} within {connect_timeout:g}s (is 'groundling daemon' running for robot {bus.robot!r}?)")
    try:
        first = decode(replies[0][1], TaskEvent)
    except MessageError as exc:
        raise NoDaemon(f"the daemon's answer did not decode: {exc}") from None
    if on_event is not None:
        on_event(first)
    if not wait or first.final:
        return first
    return _follow(bus, request.id, first, events, timeout, on_event)


def cancel(
    bus: Bus,
    task_id: str,
    reason: str = "",
    *,
    wait: bool = False,
    connect_timeout: float = 5.0,
    timeout: float | None = None,
    on_event: typing.Callable[[TaskEvent], None] | None = None,
) -> TaskEvent:
    """Ask the daemon to cancel ``task_id``; return its latest event, or with ``wait`` its final one.

    The answer is ``cancelled`` for a task that was queued, ``running`` for one
    being interrupted (its ``cancelled`` event follows), the final event of a
    task already ended, or a ``bad_input`` refusal for an id the daemon does not know.
    """
    request = TaskCancel(task_id, reason)  # ValueError for an id that cannot be one
    events: queue.Queue[TaskEvent] = queue.Queue()
    if wait:
        bus.subscribe_messages(f"{keys.TASK_EVENTS}/{task_id}", TaskEvent, lambda _k, e: events.put(e))
    replies = bus.query(TASK_CANCEL_KEY, encode(request), timeout=2.0, wait_for_answer=connect_timeout)
    if not replies:
        raise NoDaemon(
            f"no daemon answered on {bus.key(TASK_CANCEL_KEY)} within {connect_timeout:g}s (is 'groundling daemon' running for robot {bus.robot!r}?)"
        )
    try:
        first = decode(replies[0][1], TaskEvent)
    except MessageError as exc:
        raise NoDaemon(f"the daemon's answer did not decode: {exc}") from None
    if on_event is not None:
        on_event(first)
    if not wait or first.final or first.bad_input:
        return first
    return _follow(bus, task_id, first, events, timeout, on_event)


def _follow(
    bus: Bus,
    task_id: str,
    latest: TaskEvent,
    events: queue.Queue[TaskEvent],
    timeout: float | None,
    on_event: typing.Callable[[TaskEvent], None] | None,
) -> TaskEvent:
    deadline = time.monotonic() + timeout if timeout else float("inf")
    seen = {latest.state}
    while not latest.final:
        if time.monotonic() > deadline:
            raise TimeoutError(f"task {task_id} still {latest.state} after {timeout:g}s")
        try:
            event = events.get(timeout=1.0)
        except queue.Empty:
            event = _poll(bus, task_id)
            if event is None:
                continue
        if event.state in seen and not event.final:
            continue
        seen.add(event.state)
        latest = event
        if on_event is not None:
            on_event(event)
    return latest


def _poll(bus: Bus, task_id: str) -> TaskEvent | None:
    for _key, payload in bus.query(f"{keys.TASK_EVENTS}/{task_id}", timeout=1.0):
        try:
            return decode(payload, TaskEvent)
        except MessageError:
            return None
    return None
