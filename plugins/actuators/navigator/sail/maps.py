"""The SAIL corpus's mazes (MacMahon et al. 2006) as navigator maps: nodes, halls with floors and paintings, items.

A SAIL map file is XML::

    <map name="Grid" xplus="90" xminus="270" yminus="0" yplus="180">
      <node x="0" y="7" item="chair" />
      <node x="0" y="9" id="3" item="" />
      <edge node1="0,7" node2="0,8" wall="fish" floor="blue" />
    </map>

Positions are grid cells ``x, y``; headings are 0, 90, 180 and 270, and the
map's attributes say which heading moves along which axis (``xplus="90"``:
heading 90 goes to x + 1). The corpus's y grows the other way from the
navigator's (at heading 180, +y, a person's left is heading 90, +x), so a
SAIL cell ``(x, y)`` is the navigator cell ``(x, -y)``; the node ids are
``"x,y"`` as the corpus writes them. An axis attribute that is missing or
misspelt (``yminux`` in the shipped Jelly map) is the one heading the other
three leave. Nodes with three or four ways are junctions, the others halls;
every map allows free turns (a person in the maze may face a wall).

:func:`read_sail_map` reads a file, :func:`parse_sail_map` text; every mistake
is a :class:`~groundling.plugins.actuators.navigator.maps.MapError`, one line
(``FILE:0: reason``: the XML reader gives no line for most of them).
:class:`SailMap` holds the map and the heading conversion.
"""

from __future__ import annotations

import dataclasses
import typing
import xml.etree.ElementTree as ET
from pathlib import Path

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from groundling.plugins.actuators.navigator.maps import HEADINGS, Hall, Map, MapError, MapNode

__all__ = ["MAX_MAP_BYTES", "SAIL_HEADINGS", "SailMap", "parse_sail_map", "read_sail_map", "sail_id"]

MAX_MAP_BYTES = 1 << 20
"""The largest map file read (the shipped ones are 4 KB)."""

SAIL_HEADINGS: tuple[int, ...] = (0, 90, 180, 270)
_AXES = {"xplus": "E", "xminus": "W", "yplus": "S", "yminus": "N"}  # after flipping y: SAIL +y is the navigator's south


def sail_id(x: int, y: int) -> str:
    """The node id of SAIL cell ``(x, y)``: ``"x,y"``."""
    return f"{int(x)},{int(y)}"


@dataclasses.dataclass(frozen=True)
class SailMap:
    """A SAIL maze: the navigator :class:`Map` and its headings (SAIL degrees to and from N/E/S/W)."""

    name: str
    map: Map
    to_compass: typing.Mapping[int, str]
    places: typing.Mapping[str, str] = dataclasses.field(default_factory=dict)
    """The numbered places of the experiments (``"3"``) to node ids."""

    def compass(self, heading: int) -> str:
        """N/E/S/W for a SAIL heading (0, 90, 180, 270); ValueError for any other."""
        try:
            return self.to_compass[int(heading)]
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"a SAIL heading is 0, 90, 180 or 270, not {heading!r}") from None

    def degrees(self, compass: str) -> int:
        """The SAIL heading for N/E/S/W."""
        for degrees, name in self.to_compass.items():
            if name == compass:
                return degrees
        raise ValueError(f"heading must be one of N, E, S, W, not {compass!r}")

    def cell(self, node_id: str) -> tuple[int, int]:
        """The SAIL ``(x, y)`` of a node id."""
        x, y = self.map.nodes[node_id].at
        return x, -y


def read_sail_map(path: str | Path) -> SailMap:
    """Read a SAIL map XML file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise MapError(path, 0, "no such map file")
    if path.stat().st_size > MAX_MAP_BYTES:
        raise MapError(path, 0, f"a map file is at most {MAX_MAP_BYTES} bytes, this one has {path.stat().st_size}")
    return parse_sail_map(path.read_bytes(), path)


def _int(element: ET.Element, key: str, source: str | Path) -> int:
    value = element.get(key)
    try:
        return int(str(value).strip())
    except ValueError:
        raise MapError(source, 0, f"<{element.tag}> {key} must be an integer, not {value!r}") from None


def _cell(text: str | None, what: str, source: str | Path) -> tuple[int, int]:
    parts = str(text).split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise MapError(source, 0, f"<edge> {what} must be 'x,y', not {text!r}") from None


def _compass(root: ET.Element, source: str | Path) -> dict[int, str]:
    given: dict[int, str] = {}
    for key, compass in _AXES.items():
        raw = root.get(key)
        if raw is None:
            continue
        try:
            degrees = int(raw)
        except ValueError:
            raise MapError(source, 0, f"<map> {key} must be a heading 0, 90, 180 or 270, not {raw!r}") from None
        if degrees not in SAIL_HEADINGS or degrees in given:
            raise MapError(source, 0, f"<map> {key}={raw!r}: each axis needs its own heading of 0, 90, 180, 270")
        given[degrees] = compass
    if len(given) < 3:
        raise MapError(source, 0, "<map> needs at least three of xplus, xminus, yplus, yminus (the headings along each axis)")
    if len(given) == 3:
        (degrees,) = set(SAIL_HEADINGS) - set(given)
        (compass,) = set(HEADINGS) - set(given.values())
        given[degrees] = compass
    north = HEADINGS.index(given[0])
    if any((HEADINGS.index(given[d]) - north) % 4 != d // 90 for d in SAIL_HEADINGS):
        raise MapError(source, 0, "<map> headings must turn clockwise as the degrees grow (90 to the right of 0)")
    return given


def parse_sail_map(text: str | bytes, source: str | Path = "<string>") -> SailMap:
    """A :class:`SailMap` from XML text; DTDs and entities are refused (the file may come from elsewhere)."""
    if len(text) > MAX_MAP_BYTES:
        raise MapError(source, 0, f"a map file is at most {MAX_MAP_BYTES} bytes")
    try:
        root = SafeET.fromstring(text, forbid_dtd=True)
    except ET.ParseError as exc:
        raise MapError(source, exc.position[0], f"not well-formed XML: {exc}") from None
    except DefusedXmlException as exc:
        raise MapError(source, 0, f"refused: {type(exc).__name__} (a map has no DTD or entities)") from None
    if root.tag != "map":
        raise MapError(source, 0, f"a SAIL map's root element is <map>, not <{root.tag}>")
    name = (root.get("name") or "").strip()
    if not name:
        raise MapError(source, 0, "<map> needs a name")
    compass = _compass(root, source)
    nodes: dict[tuple[int, int], MapNode] = {}
    places: dict[str, str] = {}
    for element in root.iter("node"):
        x, y = _int(element, "x", source), _int(element, "y", source)
        if (x, y) in nodes:
            raise MapError(source, 0, f"duplicate node at {x},{y}")
        nodes[(x, y)] = MapNode(sail_id(x, y), "hall", (x, -y), (element.get("item") or "").strip().lower())
        if (element.get("id") or "").strip():
            places[element.get("id", "").strip()] = sail_id(x, y)
    edges: list[tuple[str, str]] = []
    halls: dict[tuple[str, str], Hall] = {}
    for element in root.iter("edge"):
        a, b = _cell(element.get("node1"), "node1", source), _cell(element.get("node2"), "node2", source)
        for end in (a, b):
            if end not in nodes:
                raise MapError(source, 0, f"<edge> {element.get('node1')} - {element.get('node2')} names no node at {end[0]},{end[1]}")
        pair = (sail_id(*a), sail_id(*b))
        edges.append(pair)
        halls[pair] = Hall((element.get("floor") or "").strip().lower(), (element.get("wall") or "").strip().lower())
    degree = {n.id: 0 for n in nodes.values()}
    for a_id, b_id in edges:
        degree[a_id] += 1
        degree[b_id] += 1
    typed = [dataclasses.replace(n, type="junction" if degree[n.id] >= 3 else "hall") for n in nodes.values()]
    # the navigator's checks (grid neighbours, no duplicates, connected) apply; its errors name the map
    try:
        built = Map(name, typed, edges, halls=halls, free_turns=True)
    except MapError as exc:
        raise MapError(source, 0, exc.message) from None
    return SailMap(name, built, compass, places)
