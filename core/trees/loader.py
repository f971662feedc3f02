"""YAML task trees -> py_trees behaviour trees.

A tree file has a ``name``, an optional ``blackboard`` of initial values, and a
``root`` holding exactly one node. Each node is a mapping with one *form* key
(``sequence``, ``do``, ``retry``, ...) plus the attributes that form takes, and
``name:`` everywhere. The full reference with examples is docs/trees.md.

Loading is strict and safe: YAML is read with a safe loader, only registered
behaviours can be named, a behaviour's ``with:`` is checked against its
constructor, subtree includes are resolved relative to the including file and
cycles are refused. Every failure is a :class:`TreeError` whose text starts with
``FILE:LINE:``, is one line, and quotes the file only in short clips.

Trees are bounded as well as checked (a task request may carry one inline, see
:func:`load_tree_text`): the YAML limits of :mod:`groundling.trees.source`, numbers
within :data:`MAX_NUMBER`, includes at most :data:`MAX_INCLUDE_DEPTH` deep and at
most :data:`MAX_BEHAVIOURS` behaviours in one loaded tree (a tree that includes a
subtree twice, which includes another twice, ... grows exponentially otherwise).
An inline tree may not include files at all.

Built-in forms become py_trees' own classes (``Sequence``, ``Retry``,
``Timer``, ``SetBlackboardVariable`` ...) with no wrapper in between, so a
loaded tree costs nothing extra to tick.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
import json
import math
import operator
import typing
import uuid
from collections.abc import Mapping
from pathlib import Path

import py_trees
from py_trees.behaviour import Behaviour

from groundling.trees.errors import TreeError, display_path, one_line, quote
from groundling.trees.nodes import CheckAbsent, Say
from groundling.trees.parameters import ParameterError, check_parameters
from groundling.trees.source import MAX_TREE_BYTES, LineList, LineMap, parse_yaml, plain, read_yaml

TOP_LEVEL_KEYS = ("name", "description", "blackboard", "root")
INLINE_ORIGIN = "<inline>"
MAX_NUMBER = 10**9
"""The largest ``times:``, ``seconds:`` or ``wait:`` a tree may give."""
MAX_INCLUDE_DEPTH = 16
"""How deep ``subtree:`` includes may nest."""
MAX_BEHAVIOURS = 10_000
"""The most behaviours one loaded tree may have, subtrees included."""


@dataclasses.dataclass(frozen=True)
class NodeSource:
    """Where a behaviour came from: the file, the line and the node form."""

    file: str
    line: int
    form: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}"


@dataclasses.dataclass(frozen=True)
class KeyAccess:
    """The blackboard keys one behaviour declared through its py_trees clients.

    Read from ``behaviour.blackboards`` (each client's ``read``, ``write`` and
    ``exclusive`` sets, remapped to where the value is stored), so it shows what
    py_trees itself will allow the behaviour to touch.
    """

    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    exclusive: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.reads or self.writes or self.exclusive)

    def as_dict(self) -> dict[str, list[str]]:
        return {"reads": list(self.reads), "writes": list(self.writes), "exclusive": list(self.exclusive)}


def key_access(behaviour: Behaviour) -> KeyAccess:
    """The keys ``behaviour`` reads, writes and writes exclusively, each sorted, from its blackboard clients."""
    found: dict[str, set[str]] = {"read": set(), "write": set(), "exclusive": set()}
    for client in getattr(behaviour, "blackboards", ()):
        remappings = client.remappings
        for access, keys in found.items():
            keys.update(remappings.get(key, key) for key in getattr(client, access))
    return KeyAccess(tuple(sorted(found["read"])), tuple(sorted(found["write"])), tuple(sorted(found["exclusive"])))


@dataclasses.dataclass
class LoadedTree:
    """A tree ready to run: its root behaviour, initial blackboard and node sources.

    ``file`` is the tree file's resolved path, or ``Path("<inline>")`` (the
    ``origin`` given) for a tree loaded from text by :func:`load_tree_text`.
    """

    name: str
    file: Path
    root: Behaviour
    blackboard: dict[str, typing.Any]
    sources: dict[uuid.UUID, NodeSource]
    description: str = ""
    _initial: py_trees.blackboard.Client | None = dataclasses.field(default=None, init=False, repr=False, compare=False)

    def nodes(self) -> list[tuple[int, Behaviour]]:
        """Every behaviour with its depth, parents before children (pre-order)."""
        out: list[tuple[int, Behaviour]] = []
        stack: list[tuple[int, Behaviour]] = [(0, self.root)]
        while stack:
            depth, node = stack.pop()
            out.append((depth, node))
            stack.extend((depth + 1, child) for child in reversed(node.children))
        return out

    def release(self) -> None:
        """Unregister the behaviours' blackboard clients once the tree is done with.

        py_trees keeps every client in a process-wide registry (``Blackboard.clients``)
        until it is unregistered, so a daemon that loads a tree per task would grow by
        every task it ever ran; it releases each task's tree when the task ends. A
        released tree cannot run again (its behaviours no longer hold their keys).
        """
        clients = [client for _, node in self.nodes() for client in getattr(node, "blackboards", ())]
        if self._initial is not None:
            clients.append(self._initial)
        for client in clients:
            with contextlib.suppress(KeyError):  # released already
                client.unregister(clear=False)  # the values stay: the next task clears the blackboard itself

    def apply_blackboard(self, overrides: Mapping[str, typing.Any] | None = None) -> None:
        """Write the initial values, then ``overrides`` (e.g. from ``--set``), to the blackboard.

        The values are written through a blackboard client of the tree's own
        (named ``<tree> initial values``) that declares a write of each key, so
        the blackboard's own records show who set them. Raises ValueError for an
        override key the blackboard cannot store, or a key another client writes
        exclusively.
        """
        for key in overrides or {}:
            problem = storable_key(key)
            if problem:
                raise ValueError(problem)
        values = {**self.blackboard, **{blackboard_key(k): v for k, v in (overrides or {}).items()}}
        if not values:
            return
        if self._initial is None:
            self._initial = py_trees.blackboard.Client(name=f"{self.name} initial values")
        for key, value in values.items():
            try:
                self._initial.register_key(key=key, access=py_trees.common.Access.WRITE)
            except AttributeError as exc:  # py_trees: another client holds an exclusive write
                raise ValueError(f"blackboard key {quote(key)} cannot be set before the run: {exc}") from None
            self._initial.set(key, copy.deepcopy(value), overwrite=True)  # a run never edits the file's values


def blackboard_key(key: str) -> str:
    """Blackboard keys are absolute paths: ``task/text`` and ``/task/text`` are the same key."""
    return key if key.startswith("/") else "/" + key


def storable_key(key: typing.Any) -> str | None:
    """Why ``key`` cannot hold an initial value, or None. py_trees reads a '.' as attribute access."""
    if not isinstance(key, str) or not key.strip("/"):
        return f"blackboard key {quote(key)} must be a string such as /task/text"
    if "." in key:
        return f"blackboard key {quote(key)} may not contain '.' (py_trees reads it as attribute access)"
    return None


@dataclasses.dataclass(frozen=True)
class _Form:
    build: typing.Callable[[_Builder, LineMap, str], Behaviour]
    attributes: tuple[str, ...] = ()
    required: tuple[str, ...] = ()


class _Builder:
    """Builds one tree, recursing through subtrees; tracks the include chain for cycles."""

    def __init__(self, registry: Mapping[str, type[Behaviour]], unavailable: Mapping[str, str], *, origin: str | None = None) -> None:
        self.registry = registry
        self.unavailable = unavailable
        self.origin = origin  # an inline tree's name for errors (text from a request: no includes, they would read files)
        self.inline = origin is not None
        self.sources: dict[uuid.UUID, NodeSource] = {}
        self.blackboard: dict[str, typing.Any] = {}
        self.include_chain: list[Path] = []
        self._documents: dict[Path, typing.Any] = {}

    # -- files ---------------------------------------------------------------

    def file(self) -> Path:
        return self.include_chain[-1]

    def where(self) -> str:
        """The current file as errors and sources name it."""
        return self.origin if self.origin is not None else display_path(self.file())

    def error(self, line: int, message: str) -> TreeError:
        return TreeError(self.where(), line, message)

    def load_file(self, path: Path) -> tuple[str, str, Behaviour]:
        """Read one tree file; returns (name, description, root behaviour)."""
        self.include_chain.append(path)
        try:
            if path not in self._documents:
                self._documents[path] = read_yaml(path)
            doc = self._documents[path]
            if not isinstance(doc, LineMap):  # the whole document: say what it is, never quote it
                raise self.error(getattr(doc, "line", 1), f"expected a mapping with keys {', '.join(TOP_LEVEL_KEYS)}; got {_kind(doc, content=False)}")
            if doc and "name" not in doc and "root" not in doc:  # some other file: quote none of its keys
                raise self.error(doc.line, f"not a tree file: expected a mapping with keys {', '.join(TOP_LEVEL_KEYS)}")
            for key in doc:
                if key not in TOP_LEVEL_KEYS:
                    raise self.error(
                        doc.line_of(key), f"unknown top-level key {quote(key)}; expected one of: {', '.join(TOP_LEVEL_KEYS)}{_suggest(key, TOP_LEVEL_KEYS)}"
                    )
            name = doc.get("name")
            if not isinstance(name, str) or not name.strip():
                got = f"; got {_kind(name)} (quote it)" if "name" in doc else ""
                raise self.error(doc.line_of("name"), f"expected 'name:' with the tree's name (a string){got}")
            description = doc.get("description", "")
            if not isinstance(description, str):
                raise self.error(doc.line_of("description"), "expected 'description:' to be a string")
            self._read_blackboard(doc)
            if "root" not in doc:
                raise self.error(doc.line, "expected 'root:' holding exactly one node")
            root = self.node(doc["root"], doc.line_of("root"))
            return name, description, root
        finally:
            self.include_chain.pop()

    def _read_blackboard(self, doc: LineMap) -> None:
        if "blackboard" not in doc or doc["blackboard"] is None:
            return
        values = doc["blackboard"]
        if not isinstance(values, LineMap):
            raise self.error(doc.line_of("blackboard"), f"expected 'blackboard:' to map keys to values; got {_kind(values)}")
        for key, value in values.items():
            problem = storable_key(key)
            if problem:
                raise self.error(values.line_of(key), problem)
            # the including (outer) file's values win over a subtree's
            self.blackboard.setdefault(blackboard_key(key), plain(value))

    # -- nodes ---------------------------------------------------------------

    def node(self, spec: typing.Any, line: int) -> Behaviour:
        """Build the behaviour for one node spec written at ``line``."""
        if isinstance(spec, str) and spec in SCALAR_FORMS:
            spec_map = LineMap({spec: None})
            spec_map.line, spec_map.key_lines = line, {spec: line}
            spec = spec_map
        if not isinstance(spec, LineMap):
            hint = " (several nodes belong in a sequence, selector or parallel)" if isinstance(spec, list) else ""
            raise self.error(getattr(spec, "line", line), f"expected a node (a mapping with one of: {', '.join(FORMS)}); got {_kind(spec)}{hint}")
        if not spec:
            raise self.error(spec.line, f"empty node; expected a mapping with one of: {', '.join(FORMS)}")
        if len(self.sources) >= MAX_BEHAVIOURS:
            raise self.error(spec.line, f"too many behaviours in one tree (the limit is {MAX_BEHAVIOURS}, subtrees included)")
        forms = [key for key in spec if key in FORMS]
        if not forms:
            unknown = next(iter(spec), None)
            hint = f"; did you mean 'do: {unknown}'?" if isinstance(unknown, str) and "." in unknown else _suggest(unknown, FORMS)
            raise self.error(spec.line_of(unknown), f"unknown node form {quote(unknown)}; expected one of: {', '.join(FORMS)}{hint}")
        if len(forms) > 1:
            raise self.error(
                spec.line_of(forms[1]), f"one node per mapping, but this one has both {forms[0]!r} and {forms[1]!r}; put several nodes in a sequence"
            )
        form = forms[0]
        rule = FORMS[form]
        allowed = (form, "name", *rule.attributes)
        for key in spec:
            if key not in allowed:
                raise self.error(
                    spec.line_of(key),
                    f"unknown key {quote(key)} in a {form!r} node; expected: {', '.join(allowed[1:]) or 'nothing else'}{_suggest(key, allowed)}",
                )
        for key in rule.required:
            if key not in spec:
                raise self.error(spec.line, f"a {form!r} node needs '{key}:'")
        if "name" in spec and (not isinstance(spec["name"], str) or not spec["name"]):
            raise self.error(spec.line_of("name"), "expected 'name:' to be a non-empty string")
        behaviour = rule.build(self, spec, form)
        self.sources[behaviour.id] = NodeSource(self.where(), spec.line_of(form), form)
        return behaviour

    def child(self, spec: LineMap, form: str) -> Behaviour:
        value = spec[form]
        if isinstance(value, list):
            raise self.error(spec.line_of(form), f"'{form}' decorates exactly one node; wrap several in a sequence")
        return self.node(value, spec.line_of(form))

    def children(self, spec: LineMap, form: str) -> list[Behaviour]:
        items = spec[form]
        if not isinstance(items, LineList) or not items:
            raise self.error(spec.line_of(form), f"'{form}' expects a list of at least one node; got {_kind(items)}")
        if len(self.sources) + len(items) > MAX_BEHAVIOURS:
            raise self.error(spec.line_of(form), f"too many behaviours in one tree (the limit is {MAX_BEHAVIOURS}, subtrees included)")
        return [self.node(item, line) for item, line in zip(items, items.item_lines)]

    def number(self, spec: LineMap, key: str, *, integer: bool, minimum: float, allow: tuple[int, ...] = ()) -> typing.Any:
        value = spec[key]
        kind_ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        kind_ok = kind_ok and not isinstance(value, bool)
        # magnitude first: math.isfinite raises OverflowError on an int too large for a float
        if not kind_ok or abs(value) > MAX_NUMBER or not math.isfinite(value) or (value < minimum and value not in allow):
            what = "an integer" if integer else "a number"
            extra = f" (or {', '.join(map(str, allow))})" if allow else ""
            bound = f" and at most {MAX_NUMBER:,}" if kind_ok and abs(value) > MAX_NUMBER else ""
            raise self.error(spec.line_of(key), f"'{key}' expects {what} >= {minimum:g}{extra}{bound}; got {quote(value)}")
        return value

    def flag(self, spec: LineMap, key: str, default: bool) -> bool:
        value = spec.get(key, default)
        if not isinstance(value, bool):
            raise self.error(spec.line_of(key), f"'{key}' expects true or false; got {quote(value)}")
        return value

    def string(self, spec: LineMap, key: str, what: str) -> str:
        value = spec[key]
        if not isinstance(value, str) or not value:
            raise self.error(spec.line_of(key), f"'{key}' expects {what}; got {_kind(value)}")
        return value


def _unavailable_reason(reason: str) -> str:
    return "is disabled" if reason == "disabled" else reason


def _kind(value: typing.Any, *, content: bool = True) -> str:
    """What ``value`` is, for an error: its kind and (with ``content``) a short clip of it."""
    if value is None:
        return "nothing"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list" if value else "an empty list"
    if not content:
        return "a string" if isinstance(value, str) else f"a single value ({type(value).__name__})"
    return f"{type(value).__name__} {quote(value)}"


def _suggest(word: typing.Any, choices: typing.Iterable[str]) -> str:
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _name(spec: LineMap, default: str) -> str:
    return spec.get("name") or default


# -- one builder per form ----------------------------------------------------


def _sequence(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    return py_trees.composites.Sequence(_name(spec, form), memory=b.flag(spec, "memory", True), children=b.children(spec, form))


def _selector(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    return py_trees.composites.Selector(_name(spec, form), memory=b.flag(spec, "memory", False), children=b.children(spec, form))


def _parallel(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    policy_name = spec.get("policy", "all")
    policies = {"all": py_trees.common.ParallelPolicy.SuccessOnAll, "one": py_trees.common.ParallelPolicy.SuccessOnOne}
    if not isinstance(policy_name, str) or policy_name not in policies:
        raise b.error(spec.line_of("policy"), f"'policy' expects all or one; got {quote(policy_name)}")
    return py_trees.composites.Parallel(_name(spec, form), policy=policies[policy_name](), children=b.children(spec, form))


def _do(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    ref = b.string(spec, form, "a behaviour such as plugin.behaviour")
    line = spec.line_of(form)
    cls = b.registry.get(ref)
    if cls is None:
        plugin, _, key = ref.partition(".")
        if not key:
            raise b.error(line, f"'do' expects <plugin>.<behaviour>, e.g. console.ask; got {quote(ref)}")
        if plugin in b.unavailable:
            raise b.error(line, f"unknown behaviour {quote(ref)}: plugin {quote(plugin)} {_unavailable_reason(b.unavailable[plugin])}")
        offered = sorted(k for k in b.registry if k.startswith(plugin + "."))
        if offered:
            raise b.error(line, f"plugin {quote(plugin)} has no behaviour {quote(key)}; it offers: {', '.join(offered)}{_suggest(ref, offered)}")
        known = sorted(b.registry)
        listing = ", ".join(known) if known else "none (is the plugin installed?)"
        raise b.error(line, f"unknown behaviour {quote(ref)}; registered behaviours: {listing}{_suggest(ref, known)}")
    params = spec.get("with")
    if params is None:
        params = LineMap()
        params.line, params.key_lines = line, {}
    if not isinstance(params, LineMap):
        raise b.error(spec.line_of("with"), f"'with' expects a mapping of parameter: value; got {_kind(params)}")
    try:
        check_parameters(cls, params)
    except ParameterError as exc:
        at = params.line_of(exc.key) if exc.key is not None else spec.line_of("with") if "with" in spec else line
        raise b.error(at, f"{ref}: {exc}") from None
    try:
        return cls(name=_name(spec, ref), **plain(params))
    except Exception as exc:
        raise b.error(line, f"{ref}: constructing the behaviour failed: {type(exc).__name__}: {one_line(str(exc), 120)}") from None


def _subtree(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    written = b.string(spec, form, "a path to a tree file, relative to this file")
    if b.inline:
        raise b.error(spec.line_of(form), "'subtree' includes are not allowed in an inline tree (they would read files)")
    if len(b.include_chain) > MAX_INCLUDE_DEPTH:
        raise b.error(spec.line_of(form), f"subtree includes nested too deeply (the limit is {MAX_INCLUDE_DEPTH})")
    path = (b.file().parent / written).resolve()
    if path in b.include_chain:
        chain = " -> ".join(p.name for p in [*b.include_chain[b.include_chain.index(path) :], path])
        raise b.error(spec.line_of(form), f"include cycle: {chain}")
    if not path.is_file():
        raise b.error(spec.line_of(form), f"subtree file {quote(written)} not found (looked for {display_path(path)})")
    name, _, root = b.load_file(path)
    root.name = _name(spec, name)
    return root


def _retry(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    times = b.number(spec, "times", integer=True, minimum=1)
    return py_trees.decorators.Retry(_name(spec, f"retry x{times}"), child=b.child(spec, form), num_failures=times)


def _repeat(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    times = b.number(spec, "times", integer=True, minimum=1, allow=(-1,))
    label = "repeat forever" if times == -1 else f"repeat x{times}"
    return py_trees.decorators.Repeat(_name(spec, label), child=b.child(spec, form), num_success=times)


def _timeout(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    seconds = b.number(spec, "seconds", integer=False, minimum=0)
    return py_trees.decorators.Timeout(_name(spec, f"timeout {seconds}s"), child=b.child(spec, form), duration=float(seconds))


def _invert(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    return py_trees.decorators.Inverter(_name(spec, form), child=b.child(spec, form))


def _constant(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    if spec[form] not in (None, {}):
        raise b.error(spec.line_of(form), f"'{form}' takes no value; write '- {form}' or '{form}: {{}}'")
    cls = py_trees.behaviours.Success if form == "succeed" else py_trees.behaviours.Failure
    return cls(_name(spec, form))


def _wait(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    seconds = b.number(spec, form, integer=False, minimum=0)
    return py_trees.timers.Timer(_name(spec, f"wait {seconds}s"), duration=float(seconds))


def _set(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    key = blackboard_key(b.string(spec, form, "a blackboard key such as /task/text"))
    value = plain(spec["value"])
    if isinstance(value, (dict, list)):  # each tick sets a fresh copy, never an object edited since
        return py_trees.behaviours.SetBlackboardVariable(
            _name(spec, f"set {key}"), variable_name=key, variable_value=lambda: copy.deepcopy(value), overwrite=True
        )
    return py_trees.behaviours.SetBlackboardVariable(_name(spec, f"set {key}"), variable_name=key, variable_value=value, overwrite=True)


def _check(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    key = blackboard_key(b.string(spec, form, "a blackboard key such as /task/text"))
    if ("equals" in spec) == ("exists" in spec):
        raise b.error(spec.line_of(form), "a 'check' node needs exactly one of 'equals: VALUE' or 'exists: true|false'")
    if "equals" in spec:
        value = plain(spec["equals"])
        expression = py_trees.common.ComparisonExpression(variable=key, value=value, operator=operator.eq)
        return py_trees.behaviours.CheckBlackboardVariableValue(_name(spec, f"check {key} == {json.dumps(value, default=str)}"), check=expression)
    if b.flag(spec, "exists", True):
        return py_trees.behaviours.CheckBlackboardVariableExists(_name(spec, f"check {key} exists"), variable_name=key)
    return CheckAbsent(_name(spec, f"check {key} absent"), variable_name=key)


def _say(b: _Builder, spec: LineMap, form: str) -> Behaviour:
    if isinstance(spec[form], (int, float)) and not isinstance(spec[form], bool):
        spec[form] = str(spec[form])
    text = b.string(spec, form, "the text to say")
    short = text if len(text) <= 40 else text[:37] + "..."
    return Say(_name(spec, f'say "{short}"'), text=text)


FORMS: dict[str, _Form] = {
    "sequence": _Form(_sequence, ("memory",)),
    "selector": _Form(_selector, ("memory",)),
    "parallel": _Form(_parallel, ("policy",)),
    "do": _Form(_do, ("with",)),
    "subtree": _Form(_subtree),
    "retry": _Form(_retry, ("times",), ("times",)),
    "repeat": _Form(_repeat, ("times",), ("times",)),
    "timeout": _Form(_timeout, ("seconds",), ("seconds",)),
    "invert": _Form(_invert),
    "succeed": _Form(_constant),
    "fail": _Form(_constant),
    "wait": _Form(_wait),
    "set": _Form(_set, ("value",), ("value",)),
    "check": _Form(_check, ("equals", "exists")),
    "say": _Form(_say),
}
SCALAR_FORMS = ("succeed", "fail")


def load_tree(
    path: str | Path,
    registry: Mapping[str, type[Behaviour]] | None = None,
    unavailable: Mapping[str, str] | None = None,
) -> LoadedTree:
    """Load a YAML tree file.

    ``registry`` maps ``"<plugin>.<key>"`` to behaviour classes (normally
    ``PluginManager.behaviours()``); ``unavailable`` maps plugin names that
    failed or were disabled to the reason, so errors can say why.
    """
    file = Path(path).resolve()
    builder = _Builder(registry or {}, unavailable or {})
    name, description, root = builder.load_file(file)
    return LoadedTree(name=name, file=file, root=root, blackboard=builder.blackboard, sources=builder.sources, description=description)


def load_tree_text(
    text: str,
    registry: Mapping[str, type[Behaviour]] | None = None,
    unavailable: Mapping[str, str] | None = None,
    *,
    origin: str = INLINE_ORIGIN,
    max_bytes: int = MAX_TREE_BYTES,
) -> LoadedTree:
    """Load a tree from YAML text, e.g. one carried inline in a task request.

    The same checks and limits as :func:`load_tree` (``max_bytes`` may lower the
    size limit), except that ``subtree:`` includes are refused: an inline tree
    cannot make the loader read files. Errors are ``<inline>:LINE: ...`` (or
    ``origin``); the tree's ``file`` is ``Path(origin)``.
    """
    file = Path(origin)
    builder = _Builder(registry or {}, unavailable or {}, origin=origin)
    builder._documents[file] = parse_yaml(text, origin, max_bytes=min(max_bytes, MAX_TREE_BYTES))
    name, description, root = builder.load_file(file)
    return LoadedTree(name=name, file=file, root=root, blackboard=builder.blackboard, sources=builder.sources, description=description)
