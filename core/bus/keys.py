"""Key expressions: everything a robot says lives under ``groundling/<robot>/``.

Keeping the prefix in one place is what lets two robots (or two test runs)
share one zenoh network without hearing each other.
"""

from __future__ import annotations

PREFIX = "groundling"

TASK = "task"  # learner <- clients: task requests
TASK_EVENTS = "event/task"  # daemon -> everyone: event/task/<id>


def robot_prefix(robot: str) -> str:
    """``groundling/<robot>``."""
    return f"{PREFIX}/{robot}"


def key(robot: str, suffix: str) -> str:
    """The full key expression for ``suffix`` (e.g. ``sensor/joint_state``) on ``robot``."""
    return f"{robot_prefix(robot)}/{suffix.strip('/')}"


def suffix_of(robot: str, full_key: str) -> str:
    """The part of ``full_key`` after ``groundling/<robot>/``."""
    prefix = robot_prefix(robot) + "/"
    return full_key[len(prefix) :] if full_key.startswith(prefix) else full_key
