"""Safe YAML loading that keeps line numbers, so every tree error can point at its line.

The loader is PyYAML's ``SafeLoader`` (libyaml's ``CSafeLoader`` when present) with only the mapping and sequence
constructors replaced: it builds plain data (no tags that construct objects are
accepted), but mappings and lists remember where they started and where each of
their keys or items sits. Duplicate keys are an error here rather than a silent
overwrite, since ``do:`` twice in one node is always a mistake.
"""

from __future__ import annotations

import typing
from pathlib import Path

import yaml

from groundling.trees.errors import TreeError


class LineMap(dict):  # type: ignore[type-arg]
    """A dict from YAML that knows its line and each key's line (1-based)."""

    line: int = 0
    key_lines: dict[typing.Any, int]

    def line_of(self, key: typing.Any) -> int:
        """The line ``key`` was written on, or the mapping's own line."""
        return self.key_lines.get(key, self.line)


class LineList(list):  # type: ignore[type-arg]
    """A list from YAML that knows its line and each item's line (1-based)."""

    line: int = 0
    item_lines: list[int]


class _DuplicateKey(yaml.MarkedYAMLError):
    pass


# libyaml's C scanner, when PyYAML was built with it, parses several times faster;
# construction (and so safety) is the same SafeConstructor either way.
_BASE_LOADER: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class LineLoader(_BASE_LOADER):  # type: ignore[misc, valid-type]
    """SafeLoader whose mappings and sequences carry line numbers."""


def _construct_mapping(loader: LineLoader, node: yaml.MappingNode) -> typing.Iterator[LineMap]:
    mapping = LineMap()
    mapping.line = node.start_mark.line + 1
    mapping.key_lines = {}
    yield mapping
    loader.flatten_mapping(node)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise _DuplicateKey(None, None, "a mapping key must be a plain value", key_node.start_mark) from None
        if key in mapping:
            raise _DuplicateKey(None, None, f"duplicate key {key!r} (first on line {mapping.key_lines[key]})", key_node.start_mark)
        mapping[key] = loader.construct_object(value_node, deep=True)
        mapping.key_lines[key] = key_node.start_mark.line + 1


def _construct_sequence(loader: LineLoader, node: yaml.SequenceNode) -> typing.Iterator[LineList]:
    items = LineList()
    items.line = node.start_mark.line + 1
    items.item_lines = [child.start_mark.line + 1 for child in node.value]
    yield items
    items.extend(loader.construct_object(child, deep=True) for child in node.value)


LineLoader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)
LineLoader.add_constructor("tag:yaml.org,2002:seq", _construct_sequence)


def plain(value: typing.Any) -> typing.Any:
    """Strip the line bookkeeping: plain dicts and lists, for the blackboard and JSON."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def read_yaml(path: Path) -> typing.Any:
    """Parse one YAML document with line numbers; any failure is a :class:`TreeError`."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TreeError(path, 0, "no such tree file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TreeError(path, 0, f"cannot read tree file: {exc}") from None
    try:
        return yaml.load(text, Loader=LineLoader)  # noqa: S506 - LineLoader is a SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 0
        problem = exc.problem or "invalid YAML"
        if exc.context and not isinstance(exc, _DuplicateKey):
            problem = f"{problem} ({exc.context})"
        prefix = "" if isinstance(exc, _DuplicateKey) else "invalid YAML: "
        raise TreeError(path, line, f"{prefix}{problem}") from None
    except yaml.YAMLError as exc:
        raise TreeError(path, 0, f"invalid YAML: {exc}") from None
