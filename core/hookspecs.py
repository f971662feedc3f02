"""The whole contract between the groundling runtime and its plugins.

A plugin is a module (or any object) whose functions are marked with
:data:`groundling.hookimpl` and whose names match the specifications below. It
is announced by an entry point in one of the groups ``groundling.parsers``,
``groundling.perception``, ``groundling.actuators`` or ``groundling.dialogue``;
the entry point's name is the plugin's name, and a tree refers to its behaviours
as ``<plugin name>.<behaviour key>``. A plugin implements only the hooks it
needs; every hook is optional.

The runtime calls each implementation on its own: one that raises is reported
with its plugin's name and the reason, and the others still answer.

Hooks, in one line each:

=============================  =================================================
``groundling_behaviours``      behaviour classes a tree may use (every kind)
``groundling_add_commands``    extra ``groundling`` sub-commands (every kind)
``groundling_say``             speak or print a sentence (dialogue)
``groundling_ask``             ask a question, answer later (dialogue)
``groundling_parse``           natural language to a formal program (parsers)
``groundling_beliefs``         belief types a plugin writes to the blackboard (perception)
=============================  =================================================
"""

from __future__ import annotations

import argparse
import typing
from concurrent.futures import Future

import pluggy

if typing.TYPE_CHECKING:
    import py_trees

    from groundling.beliefs import Belief

PROJECT = "groundling"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class ParseResult(typing.NamedTuple):
    """One reading of a sentence: a program in the target language and its probability."""

    program: str
    probability: float


@hookspec
def groundling_behaviours() -> dict[str, type[py_trees.behaviour.Behaviour]]:
    """Return the behaviours this plugin offers, keyed by the name trees use.

    Each value is a ``py_trees.behaviour.Behaviour`` subclass whose constructor
    takes ``name`` plus keyword parameters; a tree node ``do: <plugin>.<key>``
    with ``with: {...}`` constructs it with those keywords, checked against the
    constructor's signature when the tree is loaded. Construction must be cheap:
    connect to hardware or the bus in ``setup(**kwargs)``, where the runtime
    passes ``runtime=`` (a :class:`groundling.runtime.Runtime`).
    """
    raise NotImplementedError  # a specification: pluggy calls the plugins' implementations, never this


@hookspec
def groundling_add_commands(subparsers: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add sub-commands to the ``groundling`` command line.

    Call ``subparsers.add_parser(...)`` and give the parser a default ``func``
    taking ``(args, runtime)`` and returning the exit status (0 success,
    1 task failed, 2 bad input). This is how ``groundling arm`` or
    ``groundling rcl run`` come from their plugins without the core knowing them.
    ``groups`` holds the shared command groups ``train`` and ``eval``, so that
    several plugins can add ``groundling train parser``, ``groundling eval
    routes`` ... side by side; an implementation may leave the argument out.
    """


@hookspec
def groundling_say(text: str) -> None:
    """Say ``text`` to the people around the robot: print it, speak it, or both.

    Every dialogue plugin that implements this is called, so a console and a
    speech channel can both carry the same sentence. Must not block for longer
    than it takes to hand the sentence over.
    """


@hookspec(firstresult=True)
def groundling_ask(prompt: str) -> Future[str] | None:
    """Ask ``prompt`` and return a future that resolves to the answer.

    The first plugin that returns a future answers; return ``None`` to pass.
    The future resolves to the answer text, or raises ``EOFError`` when nobody
    can answer. Behaviours poll it from ``update`` so a tree never blocks.
    """


@hookspec
def groundling_beliefs() -> list[type[Belief]]:
    """Return the belief classes this plugin's behaviours write to the blackboard.

    Each is a frozen dataclass deriving from :class:`groundling.beliefs.Belief`
    with a unique ``KIND``; the plugin manager registers them when the plugin
    loads, so that a logged, replayed or received belief can be decoded by kind
    (``groundling.beliefs.from_any_dict``) and ``groundling plugins`` lists
    them. An answer that is not a list of such classes (or takes a kind another
    class holds) fails the plugin, as a bad ``groundling_behaviours`` answer
    does. Define them in the plugin's public ``api`` module, which other
    plugins may import.
    """
    raise NotImplementedError  # a specification, as above


@hookspec(firstresult=True)
def groundling_parse(text: str, target: str, nbest: int) -> list[ParseResult] | None:
    """Parse ``text`` into programs of the formal language ``target`` (e.g. ``"rcl"``).

    Return up to ``nbest`` readings, most probable first, or ``None`` when this
    plugin does not parse into ``target``. The first plugin that answers wins.
    """
