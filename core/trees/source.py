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

Configs, maps and chess-set specs may come from elsewhere too, so they are read
through the same :func:`read_text` / :func:`parse_yaml` (``what=`` names the
kind of file in the messages); there is one bounded reader, not one per format.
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
_NON_PRINTABLE = re.compile("[^\x09\x0a\x0d\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
# a quoted token in a PyYAML message ("found character '\t' that ...", "... the tag 'x'") is file text
_QUOTED = re.compile(r"""\s*(?:'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")""")
# digits an integer of MAX_INTEGER's size could be written with (sign, '0x', '_' separators, base 60 ...)
_MAX_INTEGER_TEXT = 40


class LineMap(dict):
    """A dict from YAML that knows its line and each key's line (1-based)."""

    line: int = 0
    key_lines: dict[typing.Any, int]

    def line_of(self, key: typing.Any) -> int:
        """The line ``key`` was written on, or the mapping's own line."""
        return self.key_lines.get(key, self.line)


class LineList(list):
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


class LineLoader(_BASE_LOADER):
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
        except Exception:  # any constructor failure is one error line, never a traceback
            kind = node.tag[len(_YAML_TAG) :] if isinstance(node.tag, str) and node.tag.startswith(_YAML_TAG) else "value"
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
    if limit % (1 << 20) == 0:
        return f"{limit // (1 << 20)} MiB"
    return f"{limit // 1024} KiB" if limit % 1024 == 0 else f"{limit} bytes"


class TooLarge(TreeError):
    """A file or text over its size limit; a caller may add where larger ones belong."""


def read_text(path: str | Path, *, max_bytes: int = MAX_TREE_BYTES, what: str = "tree") -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; any other file is one :class:`TreeError` line.

    The one bounded reader for files that may come from another machine (tree
    files, configs, maps, chess-set specs, inline trees a client sends): the size
    is checked by ``stat`` before opening and again by reading at most one byte
    past the limit (the file may grow in between); folders and special files
    (a FIFO would block the reader forever) are refused without opening them.
    ``what`` names the kind of file in the message (``no such config file``);
    errors carry line 0 except a bad UTF-8 byte, which names its own line.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise TreeError(path, 0, f"no such {what} file") from None
    except OSError as exc:
        raise TreeError(path, 0, f"cannot read {what} file: {exc.strerror or type(exc).__name__}") from None
    if stat.S_ISDIR(info.st_mode):
        raise TreeError(path, 0, f"is a folder, not a {what} file")
    if not stat.S_ISREG(info.st_mode):
        raise TreeError(path, 0, "not a regular file")
    if info.st_size > max_bytes:
        raise TooLarge(path, 0, f"{what} file too large ({info.st_size} bytes; the limit is {_size(max_bytes)})")
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)  # the file may have grown since the stat
    except OSError as exc:
        raise TreeError(path, 0, f"cannot read {what} file: {exc.strerror or type(exc).__name__}") from None
    if len(data) > max_bytes:
        raise TooLarge(path, 0, f"{what} file too large (more than {_size(max_bytes)})")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TreeError(path, data.count(b"\n", 0, exc.start) + 1, f"not UTF-8 text (a {what} file is UTF-8 YAML)") from None


def _check_characters(text: str, origin: str | Path, what: str) -> None:
    bad = _NON_PRINTABLE.search(text)
    if bad is not None:
        line = text.count("\n", 0, bad.start()) + 1
        raise TreeError(origin, line, f"control character U+{ord(bad.group()):04X} is not allowed in a {what} file")


def _event_refused(message: str, event: yaml.Event) -> _Refused:
    # libyaml's events carry its own Mark type, which the stubs keep apart from PyYAML's; both have .line
    mark: typing.Any = event.start_mark
    return _Refused(None, None, message, mark)


def _scan_events(text: str, what: str) -> None:
    """Refuse anchors, aliases, deep nesting and too many values in one flat pass over the parser's events.

    The parser keeps its own explicit stack, so this never recurses however deep
    the text nests; the recursive composer and constructor run only after it passes.
    """
    depth = 0
    values = 0
    for event in yaml.parse(text, Loader=LineLoader):
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _event_refused(f"YAML anchors and aliases are not allowed in {what} files", event)
        if isinstance(event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            values += 1
            if values > MAX_NODES:
                raise _event_refused(f"too many values in one {what} file (the limit is {MAX_NODES})", event)
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise _event_refused(f"nested too deeply (the limit is {MAX_DEPTH} levels)", event)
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
        raise TooLarge(origin, 0, f"{what} too large (more than {_size(max_bytes)})")
    try:
        size = len(text.encode("utf-8"))
    except UnicodeEncodeError as exc:  # a lone surrogate
        raise TreeError(origin, text.count("\n", 0, exc.start) + 1, f"not UTF-8 text (a {what} file is UTF-8 YAML)") from None
    if size > max_bytes:
        raise TooLarge(origin, 0, f"{what} too large ({size} bytes; the limit is {_size(max_bytes)})")
    _check_characters(text, origin, what)
    try:
        _scan_events(text, what)
        return yaml.load(text, Loader=LineLoader)  # LineLoader is a SafeLoader
    except yaml.YAMLError as exc:
        raise _yaml_error(exc, origin) from None
    except RecursionError:  # cannot happen below MAX_DEPTH; never a traceback if it does
        raise TreeError(origin, 0, f"nested too deeply (the limit is {MAX_DEPTH} levels)") from None


def read_yaml(path: str | Path, *, max_bytes: int = MAX_TREE_BYTES, what: str = "tree") -> typing.Any:
    """Read and parse one YAML file with line numbers and every limit; any failure is a :class:`TreeError`.

    ``what`` names the kind of file in errors (``tree``, ``map``, ``config``), as for :func:`read_text`.
    """
    return parse_yaml(read_text(path, max_bytes=max_bytes, what=what), path, max_bytes=max_bytes, what=what)
