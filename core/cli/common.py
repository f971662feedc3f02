"""What every command shares: bad-input errors, ``--set`` values, JSON output, exit codes."""

from __future__ import annotations

import argparse
import json
import sys
import typing

import yaml

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Input the command cannot use; printed as one line, exit status 2."""


def parse_assignments(items: typing.Iterable[str]) -> dict[str, typing.Any]:
    """``KEY=VALUE`` pairs; values are read as YAML scalars, so ``n=3`` is an int and ``ok=true`` a bool."""
    values: dict[str, typing.Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip().strip("/"):
            raise BadInput(f"--set expects KEY=VALUE, got {item!r}")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        if isinstance(value, (dict, list)) and not raw.lstrip().startswith(("{", "[")):
            value = raw  # "a: b" was meant as text, not a mapping
        if "." in key:
            raise BadInput(f"--set key {key.strip()!r} may not contain '.' (py_trees reads it as attribute access)")
        values[key.strip()] = value
    return values


def print_json(obj: typing.Any) -> None:
    """The machine-readable answer: one JSON object, the last line of standard output."""
    sys.stdout.write(json.dumps(obj, default=str) + "\n")
    sys.stdout.flush()


def note(message: str) -> None:
    """Human-readable progress, on standard error."""
    print(message, file=sys.stderr, flush=True)


class CommandGroups(dict[str, argparse._SubParsersAction]):
    """The shared command groups (``train``, ``eval`` ...) handed to ``groundling_add_commands``.

    A plain mapping of group name to its sub-command action, plus :meth:`group`,
    which makes a group on first use. Several plugins can then add commands
    under one word (``groundling chess perceive`` from perception, ``groundling
    chess selfplay`` from an actuator) in whatever order they are loaded, and
    the core names none of them.
    """

    def __init__(self, subparsers: argparse._SubParsersAction, groups: typing.Mapping[str, argparse._SubParsersAction]) -> None:
        super().__init__(groups)
        self._subparsers = subparsers

    def group(self, name: str, help: str) -> argparse._SubParsersAction:  # argparse's own word
        """The sub-command action of group ``name``, created (with ``help``) if no plugin made it yet."""
        if name not in self:
            parser = self._subparsers.add_parser(name, help=help)
            self[name] = parser.add_subparsers(dest=f"{name}_command", metavar="COMMAND", required=True)
        return self[name]
