"""Topological maps: rooms, halls and junctions on an integer grid, joined by edges.

A map is a set of nodes, each on one grid cell (``at: [x, y]``, +y is north), and
edges between nodes on neighbouring cells. Headings are ``N``, ``E``, ``S``, ``W``;
``step((x, y), "N") == (x, y + 1)`` and ``step((x, y), "E") == (x + 1, y)``.

The YAML format (docs/formats.md, "Maps") is read by :func:`load_map` /
:meth:`Map.from_yaml` and written by :meth:`Map.to_yaml`, symmetrically::

    >>> text = '''
    ... name: map-b
    ... nodes:
    ...   - {id: r1, type: room, at: [0, 0]}
    ...   - {id: h1, type: hall, at: [0, 1]}
    ... edges:
    ...   - [r1, h1]
    ... '''
    >>> m = Map.from_yaml(text)
    >>> m.neighbour("r1", "N")
    'h1'
    >>> Map.from_yaml(m.to_yaml()) == m
    True

Loading is strict. Every mistake is a :class:`MapError` whose ``str()`` is one
line, ``FILE:LINE: reason``. Besides the format itself (keys, ids, types,
integer positions, edges between existing grid neighbours, no duplicate or self
edges) a map must be *consistent*:

- a junction has at least 3 neighbours (on a grid, 3 or 4);
- a hall joins at most 2 other halls or junctions: where three or more ways
  meet, the node is a junction (rooms off a hall do not count, so a hall with
  doors on both sides stays a hall and "the third junction" means what it says);
- the map is connected: every node can be reached from every other.

Rooms may have any number of doors (``take-uniq-exit`` checks for exactly one).

This module holds :data:`HEADINGS`, :data:`NODE_TYPES`, the heading helpers
:func:`left_of`, :func:`right_of`, :func:`behind` and :func:`step`, the value type
:class:`MapNode`, the edge labels :class:`Hall`, the node :data:`SHAPES`, the immutable
:class:`Map`, :class:`MapError` and :func:`load_map`.

Maps may also carry landmarks, as the SAIL corpus's mazes do (an item at a
node, a floor pattern and a wall painting along each edge) and let the robot
turn to face a wall; those come from :mod:`.sail` and are not in the YAML format.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import re
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path

from groundling.trees.errors import TreeError, display_path
from groundling.trees.source import LineMap, parse_yaml, read_yaml

Heading = typing.Literal["N", "E", "S", "W"]
NodeType = typing.Literal["room", "hall", "junction"]

HEADINGS: tuple[str, ...] = ("N", "E", "S", "W")  # clockwise
NODE_TYPES: tuple[str, ...] = ("room", "hall", "junction")

_DELTA = {"N": (0, 1), "E": (1, 0), "S": (0, -1), "W": (-1, 0)}
_NODE_KEYS = ("id", "type", "at")
_MAP_KEYS = ("name", "nodes", "edges")
_PLAIN_SCALAR = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_YAML_WORDS = {"y", "n", "yes", "no", "true", "false", "on", "off", "null"}


def _turn(heading: str, quarter_turns: int) -> str:
    try:
        index = HEADINGS.index(heading)
    except ValueError:
        raise ValueError(f"heading must be one of N, E, S, W, not {heading!r}") from None
    return HEADINGS[(index + quarter_turns) % 4]


def left_of(heading: str) -> str:
    """The heading a quarter turn anticlockwise: ``left_of("N") == "W"``."""
    return _turn(heading, -1)


def right_of(heading: str) -> str:
    """The heading a quarter turn clockwise: ``right_of("N") == "E"``."""
    return _turn(heading, 1)


def behind(heading: str) -> str:
    """The opposite heading: ``behind("N") == "S"``."""
    return _turn(heading, 2)


def step(at: tuple[int, int], heading: str) -> tuple[int, int]:
    """The grid cell one step from ``at`` towards ``heading``: ``step((0, 0), "N") == (0, 1)``."""
    try:
        dx, dy = _DELTA[heading]
    except (KeyError, TypeError):
        raise ValueError(f"heading must be one of N, E, S, W, not {heading!r}") from None
    return (at[0] + dx, at[1] + dy)


class MapError(ValueError):
    """A map that cannot be loaded. ``str()`` is one line: ``FILE:LINE: reason``."""

    def __init__(self, file: str | Path, line: int, message: str) -> None:
        self.file = display_path(file)
        self.line = line
        self.message = message
        super().__init__(f"{self.file}:{self.line}: {message}")


@dataclasses.dataclass(frozen=True)
class MapNode:
    """One node: its id, its type (room, hall or junction), its grid cell and the object standing there (``""``: none)."""

    id: str
    type: str
    at: tuple[int, int]
    item: str = ""


@dataclasses.dataclass(frozen=True)
class Hall:
    """What a person sees of the hall along one edge: its floor pattern and the painting on its wall (``""``: none)."""

    floor: str = ""
    wall: str = ""


SHAPES: tuple[str, ...] = ("isolated", "dead-end", "straight", "corner", "t", "four")
"""A node's shape by its ways: none, one, two opposite, two at a right angle, three, four."""


def _natural(text: str) -> tuple[list[int | str], str]:
    """Sort key that puts h2 before h10."""
    parts: list[int | str] = [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text)]
    return parts, text


def _scalar(text: str) -> str:
    """A string as a YAML scalar: plain when that reads back as the same string."""
    if _PLAIN_SCALAR.match(text) and text.lower() not in _YAML_WORDS:
        return text
    return json.dumps(text)  # a JSON string is a double-quoted YAML scalar


def _suggest(word: str, known: Iterable[str], cutoff: float = 0.5) -> str:
    """`` (did you mean ...?)`` for close matches; ids are short, so h4 suggests h1 (ratio 0.5)."""
    scored = []
    for candidate in known:
        matcher = difflib.SequenceMatcher(None, word, candidate)
        if matcher.real_quick_ratio() >= cutoff and matcher.quick_ratio() >= cutoff and matcher.ratio() >= cutoff:
            scored.append((-matcher.ratio(), _natural(candidate), candidate))
    close = [candidate for *_, candidate in sorted(scored)[:3]]
    return f" (did you mean {', '.join(close)}?)" if close else ""


class _Lines:
    """Where each part of a map was written, for error messages (all 0 when built in code)."""

    def __init__(self, source: str | Path, name: int = 0, nodes: int = 0, node_lines: list[int] | None = None, edge_lines: list[int] | None = None) -> None:
        self.source = source
        self.name = name
        self.nodes = nodes
        self.node_lines = node_lines or []
        self.edge_lines = edge_lines or []

    def node(self, index: int) -> int:
        return self.node_lines[index] if index < len(self.node_lines) else 0

    def edge(self, index: int) -> int:
        return self.edge_lines[index] if index < len(self.edge_lines) else 0

    @staticmethod
    def first(line: int) -> str:
        """`` (first on line N)``, when lines are known."""
        return f" (first on line {line})" if line else ""

    def error(self, line: int, message: str) -> MapError:
        return MapError(self.source, line, message)


class Map:
    """An immutable topological map.

    ``nodes`` maps id to :class:`MapNode` in the order they were given; ``edges``
    is a tuple of id pairs, each pair and the whole tuple in natural id order
    (h2 before h10). ``neighbour(id, heading)`` is the node one grid cell that
    way when an edge joins them. Two maps are equal when their names, nodes and
    edges are.

    >>> m = Map("corner", [MapNode("h1", "hall", (0, 0)), MapNode("h2", "hall", (1, 0))], [("h2", "h1")])
    >>> m
    <Map 'corner': 2 nodes, 1 edges>
    >>> m.edges, m.neighbours("h1"), m.degree("h2")
    ((('h1', 'h2'),), {'E': 'h2'}, 1)
    """

    __slots__ = ("_adjacent", "_edges", "_free_turns", "_halls", "_name", "_nodes", "_nodes_view")

    _name: str
    _nodes: dict[str, MapNode]
    _nodes_view: Mapping[str, MapNode]
    _adjacent: dict[str, dict[str, str]]
    _edges: tuple[tuple[str, str], ...]
    _halls: dict[frozenset[str], Hall]
    _free_turns: bool

    def __init__(
        self,
        name: str,
        nodes: Iterable[MapNode],
        edges: Iterable[tuple[str, str]],
        *,
        halls: Mapping[tuple[str, str], Hall] | None = None,
        free_turns: bool = False,
    ) -> None:
        """``halls`` labels edges (either order of the pair) with what a person sees along them; ``free_turns``
        lets the robot face a wall (a person in a maze may turn to any heading; a robot in a building only to a way out)."""
        pairs = [tuple(e) if isinstance(e, (list, tuple)) else e for e in edges]
        self._build(name, list(nodes), pairs, _Lines(f"<map {name!r}>"))
        labelled: dict[frozenset[str], Hall] = {}
        for pair, hall in (halls or {}).items():
            key = frozenset(pair)
            if len(key) != 2 or not all(n in self._nodes for n in key) or not any(b in self._adjacent[a].values() for a in key for b in key):
                raise MapError(f"<map {name!r}>", 0, f"hall labels name an edge the map does not have: {list(pair)!r}")
            if not isinstance(hall, Hall):
                raise MapError(f"<map {name!r}>", 0, f"a hall label is a Hall, not {hall!r}")
            labelled[key] = hall
        object.__setattr__(self, "_halls", labelled)
        object.__setattr__(self, "_free_turns", bool(free_turns))

    def _build(self, name: str, nodes: list[MapNode], edges: list[typing.Any], lines: _Lines) -> None:
        if not isinstance(name, str) or not name.strip():
            raise lines.error(lines.name, f"name must be a non-empty string, not {name!r}")
        if not nodes:
            raise lines.error(lines.nodes, "a map needs at least one node")
        by_id: dict[str, MapNode] = {}
        index_of: dict[str, int] = {}
        by_cell: dict[tuple[int, int], str] = {}
        for i, node in enumerate(nodes):
            line = lines.node(i)
            if not isinstance(node, MapNode):
                raise lines.error(line, f"a node must be a MapNode, not {node!r}")
            if not isinstance(node.id, str) or not node.id:
                raise lines.error(line, f"node id must be a non-empty string, not {node.id!r}")
            if node.type not in NODE_TYPES:
                raise lines.error(line, f"node {node.id}: unknown type {node.type!r} (expected room, hall or junction)")
            at = node.at
            if not isinstance(at, tuple) or len(at) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in at):
                raise lines.error(line, f"node {node.id}: at must be two integers [x, y], not {at!r}")
            if node.id in by_id:
                raise lines.error(line, f"duplicate node id {node.id!r}{lines.first(lines.node(index_of[node.id]))}")
            if at in by_cell:
                other = by_cell[at]
                where = lines.node(index_of[other])
                raise lines.error(line, f"node {node.id} is at {at}, where {other} already is" + (f" (line {where})" if where else ""))
            by_id[node.id] = node
            index_of[node.id] = i
            by_cell[at] = node.id

        adjacent: dict[str, dict[str, str]] = {node_id: {} for node_id in by_id}
        first_line: dict[frozenset[str], int] = {}
        for j, edge in enumerate(edges):
            line = lines.edge(j)
            if not isinstance(edge, tuple) or len(edge) != 2 or not all(isinstance(e, str) for e in edge):
                raise lines.error(line, f"an edge is a pair of node ids, not {edge!r}")
            a, b = edge
            shown = f"[{a}, {b}]"
            for end in (a, b):
                if end not in by_id:
                    raise lines.error(line, f"edge {shown} names unknown node {end!r}{_suggest(end, by_id)}")
            if a == b:
                raise lines.error(line, f"edge {shown} joins {a} to itself")
            key = frozenset((a, b))
            if key in first_line:
                raise lines.error(line, f"duplicate edge {shown}{lines.first(first_line[key])}")
            first_line[key] = line
            (ax, ay), (bx, by) = by_id[a].at, by_id[b].at
            heading = next((h for h, (dx, dy) in _DELTA.items() if (ax + dx, ay + dy) == (bx, by)), None)
            if heading is None:
                raise lines.error(line, f"edge {shown} joins {by_id[a].at} and {by_id[b].at}, which are not grid neighbours")
            adjacent[a][heading] = b
            adjacent[b][behind(heading)] = a

        for node_id, node in by_id.items():
            ways = adjacent[node_id]
            if node.type == "junction" and len(ways) < 3:
                raise lines.error(
                    lines.node(index_of[node_id]), f"junction {node_id} has {len(ways)} neighbour{'s' * (len(ways) != 1)}; a junction joins at least 3"
                )
            if node.type == "hall":
                corridors = [n for n in ways.values() if by_id[n].type != "room"]
                if len(corridors) > 2:
                    raise lines.error(
                        lines.node(index_of[node_id]),
                        f"hall {node_id} joins {len(corridors)} halls or junctions "
                        f"({', '.join(sorted(corridors, key=_natural))}); "
                        "where three ways meet, type the node junction",
                    )

        start = next(iter(by_id))
        seen = {start}
        frontier = [start]
        while frontier:
            for nxt in adjacent[frontier.pop()].values():
                if nxt not in seen:
                    seen.add(nxt)
                    frontier.append(nxt)
        if len(seen) != len(by_id):
            lost = next(n for n in by_id if n not in seen)
            raise lines.error(lines.node(index_of[lost]), f"node {lost} cannot be reached from {start}; a map must be connected")

        pairs = (tuple(sorted(pair, key=_natural)) for pair in first_line)
        set_ = object.__setattr__
        set_(self, "_name", name)
        set_(self, "_nodes", by_id)
        set_(self, "_nodes_view", types.MappingProxyType(by_id))
        set_(self, "_adjacent", {n: {h: ways[h] for h in HEADINGS if h in ways} for n, ways in adjacent.items()})
        set_(self, "_edges", tuple(sorted(pairs, key=lambda p: (_natural(p[0]), _natural(p[1])))))
        set_(self, "_halls", {})
        set_(self, "_free_turns", False)

    def __setattr__(self, name: str, value: typing.Any) -> None:
        raise AttributeError("a Map is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("a Map is immutable")

    # -- reading ------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self._name

    @property
    def nodes(self) -> Mapping[str, MapNode]:
        """Id to node, in the order the map gave them (a read-only view)."""
        return self._nodes_view

    @property
    def edges(self) -> tuple[tuple[str, str], ...]:
        return self._edges

    def _ways(self, node_id: str) -> dict[str, str]:
        try:
            return self._adjacent[node_id]
        except (KeyError, TypeError):
            raise KeyError(f"map {self._name!r} has no node {node_id!r}{_suggest(str(node_id), self._nodes)}") from None

    def neighbour(self, node_id: str, heading: str) -> str | None:
        """The node one grid cell from ``node_id`` towards ``heading``, if an edge joins them."""
        ways = self._ways(node_id)
        if heading not in _DELTA:
            raise ValueError(f"heading must be one of N, E, S, W, not {heading!r}")
        return ways.get(heading)

    def neighbours(self, node_id: str) -> dict[str, str]:
        """Heading to neighbour id, in the order N, E, S, W (a new dict)."""
        return dict(self._ways(node_id))

    def degree(self, node_id: str) -> int:
        """How many neighbours ``node_id`` has."""
        return len(self._ways(node_id))

    def shape(self, node_id: str) -> str:
        """The node's shape by its ways (one of :data:`SHAPES`): what a person sees standing in it."""
        ways = self._ways(node_id)
        if len(ways) == 2:
            a, b = ways
            return "straight" if behind(a) == b else "corner"
        return ("isolated", "dead-end", "", "t", "four")[len(ways)]

    def hall(self, node_id: str, heading: str) -> Hall | None:
        """The labels of the edge leaving ``node_id`` towards ``heading`` (None: no edge; an unlabelled edge: ``Hall()``)."""
        other = self.neighbour(node_id, heading)
        if other is None:
            return None
        return self._halls.get(frozenset((node_id, other)), Hall())

    @property
    def free_turns(self) -> bool:
        """Whether the robot may face a heading no edge leaves by (see :meth:`__init__`)."""
        return self._free_turns

    @property
    def landmarks(self) -> bool:
        """Whether any node holds an item or any edge is labelled."""
        return bool(self._halls) or any(node.item for node in self._nodes.values())

    def __len__(self) -> int:
        return len(self._nodes)

    def __contains__(self, node_id: object) -> bool:
        return node_id in self._nodes

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Map):
            return NotImplemented
        mine = (self._name, self._nodes, self._edges, self._halls, self._free_turns)
        return mine == (other._name, other._nodes, other._edges, other._halls, other._free_turns)

    def __hash__(self) -> int:
        return hash((self._name, frozenset(self._nodes.values()), self._edges, self._free_turns))

    def __repr__(self) -> str:
        return f"<Map {self._name!r}: {len(self._nodes)} nodes, {len(self._edges)} edges>"

    # -- the YAML format ------------------------------------------------------------

    def to_yaml(self) -> str:
        """The map in the docs/formats.md format; :meth:`from_yaml` reads it back equal.

        The YAML format holds no landmarks: a map with items, hall labels or
        free turns (a SAIL map, read from its XML) is refused with ValueError.
        """
        if self.landmarks or self._free_turns:
            raise ValueError(f"map {self._name!r} has landmarks or free turns, which the YAML map format does not hold (read it from its SAIL XML)")
        out = [f"name: {_scalar(self._name)}", "nodes:"]
        for node in self._nodes.values():
            out.append(f"  - {{id: {_scalar(node.id)}, type: {node.type}, at: [{node.at[0]}, {node.at[1]}]}}")
        if self._edges:
            out.append("edges:")
            out.extend(f"  - [{_scalar(a)}, {_scalar(b)}]" for a, b in self._edges)
        else:
            out.append("edges: []")
        return "\n".join(out) + "\n"

    @classmethod
    def from_yaml(cls, text: str, source: str | Path = "<string>") -> Map:
        """Read a map from YAML text; errors name ``source`` and the line. A map may come from elsewhere,
        so it is read with the tree files' bounded loader (size, depth, no anchors, integers)."""
        try:
            data = parse_yaml(text, source, what="map")
        except TreeError as exc:
            raise MapError(source, exc.line, exc.message) from None
        return cls._from_data(data, source)

    @classmethod
    def _from_data(cls, data: typing.Any, source: str | Path) -> Map:
        if not isinstance(data, LineMap):
            line = getattr(data, "line", 1)
            raise MapError(source, line, "a map file is a mapping with keys name, nodes and edges")
        for key in data:
            if key not in _MAP_KEYS:
                raise MapError(source, data.line_of(key), f"unknown key {key!r} in map (expected name, nodes, edges){_suggest(str(key), _MAP_KEYS, 0.75)}")
        for key in ("name", "nodes"):
            if key not in data:
                raise MapError(source, data.line, f"missing key {key!r} (a map needs name, nodes and edges)")
        raw_nodes, raw_edges = data["nodes"], data.get("edges", [])
        if raw_edges is None:
            raw_edges = []
        for key, value in (("nodes", raw_nodes), ("edges", raw_edges)):
            if not isinstance(value, list):
                raise MapError(source, data.line_of(key), f"{key} must be a list, not {type(value).__name__}")
        node_lines = list(getattr(raw_nodes, "item_lines", []))
        edge_lines = list(getattr(raw_edges, "item_lines", []))
        lines = _Lines(source, data.line_of("name"), data.line_of("nodes"), node_lines, edge_lines)

        nodes = []
        for i, item in enumerate(raw_nodes):
            line = lines.node(i)
            if not isinstance(item, dict):
                raise MapError(source, line, f"a node is a mapping {{id, type, at}}, not {_shown(item)}")
            for key in item:
                if key not in _NODE_KEYS:
                    raise MapError(
                        source, _line_of(item, key, line), f"unknown key {key!r} in node (expected id, type, at){_suggest(str(key), _NODE_KEYS, 0.75)}"
                    )
            for key in _NODE_KEYS:
                if key not in item:
                    raise MapError(source, line, f"node is missing {key!r} (a node has id, type and at)")
            node_id, node_type, at = item["id"], item["type"], item["at"]
            if not isinstance(node_id, str) or not node_id:
                hint = f" (quote it: '{node_id}')" if isinstance(node_id, (int, float, bool)) else ""
                raise MapError(source, _line_of(item, "id", line), f"node id must be a non-empty string, not {node_id!r}{hint}")
            if node_type not in NODE_TYPES:
                raise MapError(
                    source,
                    _line_of(item, "type", line),
                    f"node {node_id}: unknown type {node_type!r} (expected room, hall or junction){_suggest(str(node_type), NODE_TYPES, 0.75)}",
                )
            if not isinstance(at, list) or len(at) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in at):
                raise MapError(source, _line_of(item, "at", line), f"node {node_id}: at must be two integers [x, y], not {_shown(at)}")
            nodes.append(MapNode(node_id, node_type, (at[0], at[1])))

        edges = []
        for j, item in enumerate(raw_edges):
            if not isinstance(item, list) or len(item) != 2 or not all(isinstance(e, str) for e in item):
                raise MapError(source, lines.edge(j), f"an edge is a list of two node ids, not {_shown(item)}")
            edges.append((item[0], item[1]))

        result = cls.__new__(cls)
        result._build(data["name"], nodes, edges, lines)
        return result


def _line_of(item: typing.Any, key: str, default: int) -> int:
    return item.line_of(key) if isinstance(item, LineMap) else default


def _shown(value: typing.Any) -> str:
    """A YAML value as the user wrote it, roughly: lists in brackets, strings bare."""
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_shown(v)}" for k, v in value.items()) + "}"
    if value is None:
        return "null"
    return str(value) if not isinstance(value, str) else repr(value)


def load_map(path: str | Path) -> Map:
    """Read a map file (docs/formats.md format); any mistake is a :class:`MapError` at ``FILE:LINE``."""
    path = Path(path)
    if not path.is_file():
        raise MapError(path, 0, "no such map file")
    try:
        data = read_yaml(path)
    except TreeError as exc:
        raise MapError(path, exc.line, exc.message) from None
    return Map._from_data(data, path)
