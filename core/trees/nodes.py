"""Built-in behaviours that py_trees does not already have.

Every other built-in node form maps straight onto a py_trees class (see
:mod:`groundling.trees.loader`), so a tree loaded from YAML ticks exactly as
fast as the same tree written by hand.

Each behaviour here declares the blackboard keys it reads through a py_trees
blackboard client (``self.bb``), as every behaviour must: ``groundling tree show``
lists them per node, and py_trees refuses a read of an undeclared key.
"""

from __future__ import annotations

import re
import sys
import typing

import py_trees
from py_trees.common import Access, Status

_PLACEHOLDER = re.compile(r"\{(/[^{}\s]+)\}")


def placeholder_keys(text: str) -> list[str]:
    """The blackboard keys ``{/key}`` placeholders in ``text`` name, once each, in order.

    A placeholder may read an attribute (``{/task/object.colour}``); the key is
    the part before the first ``.``, as py_trees reads it.
    """
    keys: list[str] = []
    for match in _PLACEHOLDER.finditer(text):
        key = match.group(1).split(".", 1)[0]
        if key not in keys:
            keys.append(key)
    return keys


def register_placeholders(client: py_trees.blackboard.Client, text: str) -> None:
    """Declare a read of every key ``text``'s placeholders name, so :func:`render` may read them."""
    for key in placeholder_keys(text):
        client.register_key(key=key, access=Access.READ)


def render(text: str, client: py_trees.blackboard.Client) -> str:
    """Fill ``{/blackboard/key}`` placeholders through ``client``; unknown keys stay as written.

    ``client`` must have declared the keys (:func:`register_placeholders`).
    """

    def value(match: re.Match[str]) -> str:
        try:
            return str(client.get(match.group(1)))
        except KeyError:  # not on the blackboard (yet), or no such attribute
            return match.group(0)

    return _PLACEHOLDER.sub(value, text)


class Say(py_trees.behaviour.Behaviour):
    """Say a sentence through every dialogue plugin, then succeed.

    The text may name blackboard values as ``{/task/object}``; the node reads
    those keys. With no dialogue plugin installed the sentence still reaches
    standard error, so nothing the robot means to say is ever lost silently.
    """

    def __init__(self, name: str, text: str) -> None:
        super().__init__(name)
        self.text = text
        self.bb = self.attach_blackboard_client(name=name)
        register_placeholders(self.bb, text)
        self._say: typing.Callable[[str], None] | None = None

    def setup(self, **kwargs: typing.Any) -> None:
        runtime = kwargs.get("runtime")
        self._say = runtime.say if runtime is not None else None

    def update(self) -> Status:
        sentence = render(self.text, self.bb)
        if self._say is not None:
            self._say(sentence)
        else:
            print(f"say: {sentence}", file=sys.stderr, flush=True)
        self.feedback_message = sentence
        return Status.SUCCESS


class CheckAbsent(py_trees.behaviour.Behaviour):
    """Succeed when a blackboard key is not set (``check: KEY`` with ``exists: false``); reads the key."""

    def __init__(self, name: str, variable_name: str) -> None:
        super().__init__(name)
        self.variable_name = variable_name
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=variable_name.split(".", 1)[0], access=Access.READ)

    def update(self) -> Status:
        present = self.bb.exists(self.variable_name)
        self.feedback_message = f"'{self.variable_name}' {'exists' if present else 'is absent'}"
        return Status.FAILURE if present else Status.SUCCESS
