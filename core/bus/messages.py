"""Message types the core defines: the daemon's task protocol.

A client asks the daemon to run a tree with a :class:`TaskRequest` (a query or a
put on ``groundling/<robot>/task``); the daemon answers and then publishes
:class:`TaskEvent` s on ``groundling/<robot>/event/task/<id>`` as the task moves
through its states. Each type validates itself on construction, so a decoded
message is either well formed or refused.
"""

from __future__ import annotations

import dataclasses
import re
import time
import typing
import uuid

from groundling.bus.codec import message

TASK_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
TaskState = typing.Literal["queued", "running", "succeeded", "failed"]
TASK_STATES: tuple[str, ...] = ("queued", "running", "succeeded", "failed")
FINAL_STATES: frozenset[str] = frozenset({"succeeded", "failed"})


def new_task_id() -> str:
    """A short random id, safe in a key expression."""
    return uuid.uuid4().hex[:12]


@message("task_request", schema=1)
@dataclasses.dataclass
class TaskRequest:
    """Run ``tree`` (a name from the trees folders, or a path) with these blackboard values."""

    tree: str
    blackboard: dict[str, typing.Any] = dataclasses.field(default_factory=dict)
    id: str = dataclasses.field(default_factory=new_task_id)
    stamp: float = dataclasses.field(default_factory=time.time)

    def __post_init__(self) -> None:
        if not isinstance(self.tree, str) or not self.tree.strip():
            raise ValueError("tree must be a non-empty string naming a tree or a path")
        if not isinstance(self.blackboard, dict) or not all(isinstance(k, str) and k.strip("/") for k in self.blackboard):
            raise ValueError("blackboard must be a mapping of key -> value")
        dotted = [k for k in self.blackboard if "." in k]
        if dotted:
            raise ValueError(f"blackboard key {dotted[0]!r} may not contain '.'")
        if not isinstance(self.id, str) or not TASK_ID.match(self.id):
            raise ValueError(f"task id {self.id!r} must be 1-64 letters, digits, '-' or '_'")


@message("task_event", schema=1)
@dataclasses.dataclass
class TaskEvent:
    """One step in a task's life. ``bad_input`` marks a refusal (unknown tree, malformed request)."""

    id: str
    state: str
    tree: str = ""
    reason: str = ""
    bad_input: bool = False
    nodes: list[dict[str, typing.Any]] = dataclasses.field(default_factory=list)
    stamp: float = dataclasses.field(default_factory=time.time)

    def __post_init__(self) -> None:
        if self.state not in TASK_STATES:
            raise ValueError(f"state must be one of {', '.join(TASK_STATES)}, not {self.state!r}")

    @property
    def final(self) -> bool:
        """True once the task has succeeded or failed."""
        return self.state in FINAL_STATES
