"""Message types the core defines: the daemon's task protocol.

A client asks the daemon to run a tree with a :class:`TaskRequest` (a query or a
put on ``groundling/<robot>/task``); the daemon answers and then publishes
:class:`TaskEvent` s on ``groundling/<robot>/event/task/<id>`` as the task moves
through its states. A :class:`TaskCancel` on ``groundling/<robot>/task/cancel``
ends a queued or running task (state ``cancelled``).

A task names its tree (a shipped tree or one in the daemon's configured tree
folders) or carries it inline in ``tree_text``; it never names a path, since
the daemon answers peers on the network and a path would let any of them make
it read a file. Each type validates itself on construction, so a decoded
message is either well formed or refused. Fields stay simply typed (``str``,
``float | None``, ``dict[str, Any]``) so the codec checks each one by its
annotation.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
import typing
import uuid

from groundling.bus.codec import message

TASK_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
# a tree name: letters, digits, '_', '-', '.', at most 64, starting with a letter or digit; never a path
TREE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
MAX_TREE_TEXT = 64 * 1024  # bytes of an inline tree (UTF-8)
MAX_REASON = 500  # characters of an event's reason: never a document's worth
MAX_TIMEOUT_S = 7 * 24 * 3600.0
TASK_CANCEL_KEY = "task/cancel"  # under groundling/<robot>/: TaskCancel, as a query (answered) or a put

TaskState = typing.Literal["queued", "running", "succeeded", "failed", "cancelled"]
TASK_STATES: tuple[str, ...] = ("queued", "running", "succeeded", "failed", "cancelled")
FINAL_STATES: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})


def new_task_id() -> str:
    """A short random id, safe in a key expression."""
    return uuid.uuid4().hex[:12]


def clip(text: str, limit: int = MAX_REASON) -> str:
    """``text`` on one line and at most ``limit`` characters (an ellipsis marks a cut)."""
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 1] + "…"


def tree_name_problem(name: str) -> str:
    """Why ``name`` cannot name a tree ('' when it can): names only, never paths."""
    if not isinstance(name, str) or not name:
        return "tree must be a non-empty name"
    if "/" in name or "\\" in name or ".." in name or name.startswith("~"):
        return "tree must be a name from the daemon's tree folders, not a path (send a file's text inline instead)"
    if len(name) > 64:
        return f"tree name of {len(name)} characters is longer than 64"
    if not TREE_NAME.match(name):
        return f"tree name {name!r} may hold only letters, digits, '_', '-' and '.', starting with a letter or digit"
    return ""


@message("task_request", schema=2)
@dataclasses.dataclass
class TaskRequest:
    """Run the tree named ``tree``, or the YAML text ``tree_text``, with these blackboard values.

    Exactly one of ``tree`` and ``tree_text`` is given. ``timeout_s`` is the
    daemon-side deadline of the run (None: no deadline): when it passes, the
    task is interrupted and ends ``cancelled``.
    """

    tree: str = ""
    blackboard: dict[str, typing.Any] = dataclasses.field(default_factory=dict)
    id: str = dataclasses.field(default_factory=new_task_id)
    stamp: float = dataclasses.field(default_factory=time.time)
    tree_text: str = ""
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.tree, str) or not isinstance(self.tree_text, str):
            raise ValueError("tree and tree_text must be strings")
        if not self.tree and not self.tree_text:
            raise ValueError("tree must be a non-empty string naming a tree (or tree_text the tree's YAML, inline)")
        if self.tree and self.tree_text:
            raise ValueError("a task names a tree or carries its text inline, not both")
        if self.tree:
            problem = tree_name_problem(self.tree)
            if problem:
                raise ValueError(problem)
        elif len(self.tree_text.encode("utf-8", errors="replace")) > MAX_TREE_TEXT:
            raise ValueError(f"inline tree of {len(self.tree_text.encode('utf-8', errors='replace'))} bytes is larger than {MAX_TREE_TEXT}")
        if not isinstance(self.blackboard, dict) or not all(isinstance(k, str) and k.strip("/") for k in self.blackboard):
            raise ValueError("blackboard must be a mapping of key -> value")
        dotted = [k for k in self.blackboard if "." in k]
        if dotted:
            raise ValueError(f"blackboard key {clip(dotted[0], 80)!r} may not contain '.'")
        if not isinstance(self.id, str) or not TASK_ID.match(self.id):
            raise ValueError(f"task id {clip(str(self.id), 80)!r} must be 1-64 letters, digits, '-' or '_'")
        if self.timeout_s is not None:
            if isinstance(self.timeout_s, bool) or not isinstance(self.timeout_s, (int, float)):
                raise ValueError("timeout_s must be a number of seconds or null")
            if not math.isfinite(self.timeout_s) or not 0 < self.timeout_s <= MAX_TIMEOUT_S:
                raise ValueError(f"timeout_s must be above 0 and at most {MAX_TIMEOUT_S:g} seconds")
            self.timeout_s = float(self.timeout_s)

    @property
    def label(self) -> str:
        """What events call the tree: its name, or ``<inline>``."""
        return self.tree or "<inline>"


@message("task_event", schema=2)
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
            raise ValueError(f"state must be one of {', '.join(TASK_STATES)}, not {clip(str(self.state), 40)!r}")
        if not isinstance(self.reason, str):
            raise ValueError("reason must be a string")
        self.reason = clip(self.reason)

    @property
    def final(self) -> bool:
        """True once the task has succeeded, failed or been cancelled."""
        return self.state in FINAL_STATES


@message("task_cancel", schema=1)
@dataclasses.dataclass
class TaskCancel:
    """Cancel task ``id``: a queued task never starts, a running one is interrupted; both end ``cancelled``."""

    id: str
    reason: str = ""
    stamp: float = dataclasses.field(default_factory=time.time)

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not TASK_ID.match(self.id):
            raise ValueError(f"task id {clip(str(self.id), 80)!r} must be 1-64 letters, digits, '-' or '_'")
        if not isinstance(self.reason, str):
            raise ValueError("reason must be a string")
        self.reason = clip(self.reason, 200)
