"""Safe, bounded YAML loading that keeps line numbers, so every tree error can point at its line.

The loader is PyYAML's ``SafeLoader`` (libyaml's ``CSafeLoader`` when present) with only the mapping, sequence
and integer constructors replaced: it builds plain data (no tags that construct objects are
accepted), but mappings and lists remember where they started and where each of
their keys or items sits. Duplicate keys are an error here rather than a silent
overwrite, since ``do:`` twice in one node is always a mistake.

Tree files may come from other people (a task request can carry one inline), so
reading one is bounded before any of it is built: the file's size (by ``stat``
and by reading at most the limit plus one byte), UTF-8 and YAML's printable
characters (a bad one is reported at its own line), then a flat pass over the
parser's event stream that refuses anchors and aliases (a tree never needs them,
and they are how billion-laughs files multiply), nesting deeper than
:data:`MAX_DEPTH` (checked before the recursive composer and constructor could
overflow the stack) and more than :data:`MAX_NODES` values. Integers are bounded
to :data:`MAX_INTEGER` as they are constructed. Every failure is one
:class:`TreeError` line, and none quotes the file's text: PyYAML's quoted tokens
are dropped from its messages.
"""

from __future__ import annotations

import os
import re
import stat
import typing
from pathlib import Path

import yaml

from groundling.trees.errors import TreeError, quote

MAX_TREE_BYTES = 1 << 20
"""The largest tree file (or inline tree) read, in bytes of UTF-8."""
MAX_DEPTH = 64
"""The deepest nesting of lists and mappings a tree file may have."""
MAX_NODES = 20_000
"""The most YAML values (scalars, lists and mappings) one tree file may hold."""
MAX_INTEGER = 10**18
"""The largest integer magnitude a tree file may write; larger ones are refused, never built."""

# YAML 1.1's printable set (PyYAML's Reader uses the same): tab, line breaks and printable Unicode.
_NON_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010FFFF]")
# a quoted token in a PyYAML message ("found character '\t' that ...", "... the tag 'x'") is file text
_QUOTED = re.compile(r"""\s*(?:'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")""")
# digits an integer of MAX_INTEGER's size could be written with (sign, '0x', '_' separators, base 60 ...)
_MAX_INTEGER_TEXT = 40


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
    """A mapping problem whose message is ours (and so needs no 'invalid YAML' prefix)."""


class _Refused(yaml.MarkedYAMLError):
    """A limit of tree files; the message is ours."""


# libyaml's C scanner, when PyYAML was built with it, parses several times faster;
# construction (and so safety) is the same SafeConstructor either way.
_BASE_LOADER: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


_YAML_TAG = "tag:yaml.org,2002:"


class LineLoader(_BASE_LOADER):  # type: ignore[misc, valid-type]
    """SafeLoader whose mappings and sequences carry line numbers and whose integers are bounded.

    PyYAML's own constructors raise plain Python errors for some scalars its
    resolver accepted (``2001-13-45`` as a timestamp, ``!!float abc``); here every
    such error is a YAML error at the value's line.
    """

    def construct_object(self, node: yaml.Node, deep: bool = False) -> typing.Any:
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except Exception:  # noqa: BLE001 - any constructor failure is one error line, never a traceback
            kind = node.tag[len(_YAML_TAG):] if isinstance(node.tag, str) and node.tag.startswith(_YAML_TAG) else "value"
            raise _Refused(None, None, f"not a valid {kind}", node.start_mark) from None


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
            raise _DuplicateKey(None, None, f"duplicate key {quote(key)} (first on line {mapping.key_lines[key]})", key_node.start_mark)
        mapping[key] = loader.construct_object(value_node, deep=True)
        mapping.key_lines[key] = key_node.start_mark.line + 1


def _construct_sequence(loader: LineLoader, node: yaml.SequenceNode) -> typing.Iterator[LineList]:
    items = LineList()
    items.line = node.start_mark.line + 1
    items.item_lines = [child.start_mark.line + 1 for child in node.value]
    yield items
    items.extend(loader.construct_object(child, deep=True) for child in node.value)


def _construct_integer(loader: LineLoader, node: yaml.ScalarNode) -> int:
    """YAML's integer, refused (never built) beyond :data:`MAX_INTEGER`: a 400-digit number is one error line."""
    text = loader.construct_scalar(node)
    too_large = _Refused(None, None, "integer too large (the limit is 10^18)", node.start_mark)
    if len(text) > _MAX_INTEGER_TEXT:
        raise too_large
    try:
        value = yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)
    except ValueError:  # int() refusing some form the resolver matched
        raise _Refused(None, None, "not a valid integer", node.start_mark) from None
    if abs(value) > MAX_INTEGER:
        raise too_large
    return int(value)


LineLoader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)
LineLoader.add_constructor("tag:yaml.org,2002:seq", _construct_sequence)
LineLoader.add_constructor("tag:yaml.org,2002:int", _construct_integer)


def plain(value: typing.Any) -> typing.Any:
    """Strip the line bookkeeping: plain dicts and lists, for the blackboard and JSON."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def _size(limit: int) -> str:
    return f"{limit // (1 << 20)} MiB" if limit % (1 << 20) == 0 else f"{limit} bytes"


def _read_bytes(path: Path, limit: int) -> bytes:
    """At most ``limit`` bytes of a regular file; a TreeError (line 0) for anything else."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise TreeError(path, 0, "no such tree file") from None
    except OSError as exc:
        raise TreeError(path, 0, f"cannot read tree file: {exc.strerror or type(exc).__name__}") from None
    if stat.S_ISDIR(info.st_mode):
        raise TreeError(path, 0, "is a folder, not a tree file")
    if not stat.S_ISREG(info.st_mode):
        raise TreeError(path, 0, "not a regular file")
    if info.st_size > limit:
        raise TreeError(path, 0, f"tree file too large ({info.st_size} bytes; the limit is {_size(limit)})")
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)  # the file may have grown since the stat
    except OSError as exc:
        raise TreeError(path, 0, f"cannot read tree file: {exc.strerror or type(exc).__name__}") from None
    if len(data) > limit:
        raise TreeError(path, 0, f"tree file too large (more than {_size(limit)})")
    return data


def _decode(data: bytes, origin: str | Path) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TreeError(origin, data.count(b"\n", 0, exc.start) + 1, "not UTF-8 text (a tree file is UTF-8 YAML)") from None


def _check_characters(text: str, origin: str | Path) -> None:
    bad = _NON_PRINTABLE.search(text)
    if bad is not None:
        line = text.count("\n", 0, bad.start()) + 1
        raise TreeError(origin, line, f"control character U+{ord(bad.group()):04X} is not allowed in a tree file")


def _scan_events(text: str) -> None:
    """Refuse anchors, aliases, deep nesting and too many values in one flat pass over the parser's events.

    The parser keeps its own explicit stack, so this never recurses however deep
    the text nests; the recursive composer and constructor run only after it passes.
    """
    depth = 0
    values = 0
    for event in yaml.parse(text, Loader=LineLoader):
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _Refused(None, None, "YAML anchors and aliases are not allowed in tree files", event.start_mark)
        if isinstance(event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            values += 1
            if values > MAX_NODES:
                raise _Refused(None, None, f"too many values in one tree file (the limit is {MAX_NODES})", event.start_mark)
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise _Refused(None, None, f"nested too deeply (the limit is {MAX_DEPTH} levels)", event.start_mark)
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1


def _without_quotes(text: str) -> str:
    return " ".join(_QUOTED.sub("", text).split())


def _yaml_error(exc: yaml.YAMLError, origin: str | Path) -> TreeError:
    """One line for a PyYAML error: its kind of problem and line, never the text it quotes."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    line = mark.line + 1 if mark is not None else 0
    if isinstance(exc, (_DuplicateKey, _Refused)):
        return TreeError(origin, line, exc.problem or "invalid YAML")
    if isinstance(exc, yaml.reader.ReaderError):  # caught earlier by _check_characters; kept for safety
        return TreeError(origin, line, "invalid character in a tree file")
    problem = _without_quotes(getattr(exc, "problem", None) or "") or "invalid YAML"
    context = _without_quotes(getattr(exc, "context", None) or "")
    return TreeError(origin, line, f"invalid YAML: {problem}" + (f" ({context})" if context else ""))


def parse_yaml(text: str, origin: str | Path, *, max_bytes: int = MAX_TREE_BYTES, what: str = "tree") -> typing.Any:
    """Parse one YAML document of tree-file text with line numbers and every limit; failures are :class:`TreeError`.

    ``origin`` names the text in errors (a path, or ``<inline>``); ``what`` says what the text is
    (``tree``, ``map``, ``config``): other files that may come from elsewhere get the same limits.
    """
    if not isinstance(text, str):
        raise TreeError(origin, 0, f"a {what} is text; got {type(text).__name__}")
    if len(text) > max_bytes:  # every character is at least one byte of UTF-8
        raise TreeError(origin, 0, f"{what} too large (more than {_size(max_bytes)})")
    try:
        size = len(text.encode("utf-8"))
    except UnicodeEncodeError as exc:  # a lone surrogate
        raise TreeError(origin, text.count("\n", 0, exc.start) + 1, f"not UTF-8 text (a {what} file is UTF-8 YAML)") from None
    if size > max_bytes:
        raise TreeError(origin, 0, f"{what} too large ({size} bytes; the limit is {_size(max_bytes)})")
    _check_characters(text, origin)
    try:
        _scan_events(text)
        return yaml.load(text, Loader=LineLoader)  # noqa: S506 - LineLoader is a SafeLoader
    except yaml.YAMLError as exc:
        raise _yaml_error(exc, origin) from None
    except RecursionError:  # cannot happen below MAX_DEPTH; never a traceback if it does
        raise TreeError(origin, 0, f"nested too deeply (the limit is {MAX_DEPTH} levels)") from None


def read_yaml(path: Path, *, max_bytes: int = MAX_TREE_BYTES) -> typing.Any:
    """Read and parse one YAML tree file with line numbers and every limit; any failure is a :class:`TreeError`."""
    text = _decode(_read_bytes(Path(path), max_bytes), path)
    return parse_yaml(text, path, max_bytes=max_bytes)
