"""Built-in behaviours that py_trees does not already have.

Every other built-in node form maps straight onto a py_trees class (see
:mod:`groundling.trees.loader`), so a tree loaded from YAML ticks exactly as
fast as the same tree written by hand.
"""

from __future__ import annotations

import re
import sys
import typing

import py_trees
from py_trees.common import Status

_PLACEHOLDER = re.compile(r"\{(/[^{}\s]+)\}")


def render(text: str) -> str:
    """Fill ``{/blackboard/key}`` placeholders from the blackboard; unknown keys stay as written."""

    def value(match: re.Match[str]) -> str:
        key = match.group(1)
        if py_trees.blackboard.Blackboard.exists(key):
            return str(py_trees.blackboard.Blackboard.get(key))
        return match.group(0)

    return _PLACEHOLDER.sub(value, text)


class Say(py_trees.behaviour.Behaviour):
    """Say a sentence through every dialogue plugin, then succeed.

    The text may name blackboard values as ``{/task/object}``. With no dialogue
    plugin installed the sentence still reaches standard error, so nothing the
    robot means to say is ever lost silently.
    """

    def __init__(self, name: str, text: str) -> None:
        super().__init__(name)
        self.text = text
        self._say: typing.Callable[[str], None] | None = None

    def setup(self, **kwargs: typing.Any) -> None:
        runtime = kwargs.get("runtime")
        self._say = runtime.say if runtime is not None else None

    def update(self) -> Status:
        sentence = render(self.text)
        if self._say is not None:
            self._say(sentence)
        else:
            print(f"say: {sentence}", file=sys.stderr, flush=True)
        self.feedback_message = sentence
        return Status.SUCCESS


class CheckAbsent(py_trees.behaviour.Behaviour):
    """Succeed when a blackboard key is not set (``check: KEY`` with ``exists: false``)."""

    def __init__(self, name: str, variable_name: str) -> None:
        super().__init__(name)
        self.variable_name = variable_name

    def update(self) -> Status:
        present = py_trees.blackboard.Blackboard.exists(self.variable_name)
        self.feedback_message = f"'{self.variable_name}' {'exists' if present else 'is absent'}"
        return Status.FAILURE if present else Status.SUCCESS
