"""Topological maps: the YAML loader and its errors, the robot's local view and actions, the generator, shipped maps."""

from __future__ import annotations

import dataclasses
import itertools
import re
import textwrap
import time
from collections import deque
from pathlib import Path

import pytest
from conftest import REPO

from groundling.plugins.actuators.navigator.generator import generate_map
from groundling.plugins.actuators.navigator.maps import (
    HEADINGS,
    Map,
    MapError,
    MapNode,
    behind,
    left_of,
    load_map,
    right_of,
    step,
)
from groundling.plugins.actuators.navigator.robot import LocalView, Robot, Seen
from groundling.trees.errors import display_path

MAPS = REPO / "data" / "maps"

# A plus-shaped crossing with a room at each of three ends and a corner hall:
#
#        r1            (1, 1)
#        |
#   h1 - j1 - h2 - r2  (0..3, 0)
#        |
#        h3            (1, -1)
#        |
#        r3            (1, -2)
SMALL = """\
name: small
nodes:
  - {id: h1, type: hall, at: [0, 0]}
  - {id: j1, type: junction, at: [1, 0]}
  - {id: h2, type: hall, at: [2, 0]}
  - {id: r2, type: room, at: [3, 0]}
  - {id: r1, type: room, at: [1, 1]}
  - {id: h3, type: hall, at: [1, -1]}
  - {id: r3, type: room, at: [1, -2]}
edges:
  - [h1, j1]
  - [j1, h2]
  - [h2, r2]
  - [j1, r1]
  - [j1, h3]
  - [h3, r3]
"""


def small_map() -> Map:
    return Map.from_yaml(SMALL, "small.yaml")


def load_text(tmp_path: Path, text: str) -> Map:
    path = tmp_path / "map.yaml"
    path.write_text(textwrap.dedent(text))
    return load_map(path)


def expect_error(tmp_path: Path, text: str, line: int, reason: str) -> None:
    with pytest.raises(MapError) as info:
        load_text(tmp_path, text)
    assert str(info.value) == f"{display_path(tmp_path / 'map.yaml')}:{line}: {reason}"
    assert "\n" not in str(info.value)
    assert info.value.line == line


def cycles(m: Map) -> int:
    """Independent cycles of a connected map (edges - nodes + 1)."""
    return len(m.edges) - len(m.nodes) + 1


def reachable(m: Map) -> set[str]:
    start = next(iter(m.nodes))
    seen, queue = {start}, deque([start])
    while queue:
        for nxt in m.neighbours(queue.popleft()).values():
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return seen


# -- headings ---------------------------------------------------------------------


def test_heading_helpers():
    assert HEADINGS == ("N", "E", "S", "W")
    assert [left_of(h) for h in HEADINGS] == ["W", "N", "E", "S"]
    assert [right_of(h) for h in HEADINGS] == ["E", "S", "W", "N"]
    assert [behind(h) for h in HEADINGS] == ["S", "W", "N", "E"]
    assert step((0, 0), "N") == (0, 1) and step((0, 0), "E") == (1, 0)
    assert step((2, 3), "S") == (2, 2) and step((2, 3), "W") == (1, 3)
    with pytest.raises(ValueError, match="one of N, E, S, W"):
        left_of("north")
    with pytest.raises(ValueError, match="one of N, E, S, W"):
        step((0, 0), "x")


# -- the map ----------------------------------------------------------------------


def test_map_queries():
    m = small_map()
    assert m.name == "small" and len(m) == 7 and "j1" in m and "zz" not in m
    assert m.nodes["j1"] == MapNode("j1", "junction", (1, 0))
    assert m.neighbour("j1", "N") == "r1" and m.neighbour("j1", "W") == "h1"
    assert m.neighbour("h1", "N") is None  # no node there
    assert m.neighbour("r1", "E") is None
    assert m.neighbours("j1") == {"N": "r1", "E": "h2", "S": "h3", "W": "h1"}
    assert list(m.neighbours("j1")) == ["N", "E", "S", "W"]
    assert m.degree("j1") == 4 and m.degree("r2") == 1
    assert m.edges == (("h1", "j1"), ("h2", "j1"), ("h2", "r2"), ("h3", "j1"), ("h3", "r3"), ("j1", "r1"))
    assert repr(m) == "<Map 'small': 7 nodes, 6 edges>"
    with pytest.raises(KeyError, match=r"no node 'j2' \(did you mean h2, j1, r2\?\)"):
        m.neighbours("j2")
    with pytest.raises(ValueError, match="one of N, E, S, W"):
        m.neighbour("j1", "up")


def test_edges_sort_naturally():
    nodes = [MapNode(f"h{i}", "hall", (i, 0)) for i in range(1, 12)]
    m = Map("run", nodes, [(f"h{i + 1}", f"h{i}") for i in range(1, 11)])
    assert m.edges[:2] == (("h1", "h2"), ("h2", "h3"))
    assert m.edges[-1] == ("h10", "h11")


def test_map_is_immutable():
    m = small_map()
    with pytest.raises(AttributeError):
        m.name = "other"  # type: ignore[misc]
    with pytest.raises(AttributeError):
        m._nodes = {}  # type: ignore[misc]
    with pytest.raises(TypeError):
        m.nodes["h1"] = MapNode("h1", "room", (9, 9))  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.nodes["h1"].type = "room"  # type: ignore[misc]
    m.neighbours("j1")["N"] = "h1"  # a copy
    assert m.neighbour("j1", "N") == "r1"
    assert hash(m) == hash(small_map()) and m == small_map()


def test_round_trip():
    m = small_map()
    text = m.to_yaml()
    assert text.splitlines()[:3] == ["name: small", "nodes:", "  - {id: h1, type: hall, at: [0, 0]}"]
    assert "  - [h1, j1]" in text.splitlines()
    again = Map.from_yaml(text)
    assert again == m and again.to_yaml() == text
    assert list(again.nodes) == list(m.nodes)


def test_round_trip_quotes_what_yaml_would_misread():
    odd = ["yes", "1a", "a b", "x: y", "null", "#c", "Off"]
    nodes = [MapNode(node_id, "hall", (i, 0)) for i, node_id in enumerate(odd)]
    m = Map("floor: 2, west", nodes, list(itertools.pairwise(odd)))
    again = Map.from_yaml(m.to_yaml())
    assert again == m and list(again.nodes) == odd


def test_single_node_map_round_trips():
    m = Map("cell", [MapNode("r1", "room", (0, 0))], [])
    assert "edges: []" in m.to_yaml()
    assert Map.from_yaml(m.to_yaml()) == m
    assert Map.from_yaml("name: cell\nnodes:\n  - {id: r1, type: room, at: [0, 0]}\n") == m


def test_map_built_in_code_is_checked():
    with pytest.raises(MapError) as info:
        Map("bad", [MapNode("a", "hall", (0, 0)), MapNode("b", "hall", (1, 1))], [("a", "b")])
    assert str(info.value) == "<map 'bad'>:0: edge [a, b] joins (0, 0) and (1, 1), which are not grid neighbours"
    with pytest.raises(MapError, match=r"^<map 'bad'>:0: duplicate node id 'a'$"):
        Map("bad", [MapNode("a", "hall", (0, 0)), MapNode("a", "hall", (1, 0))], [])
    with pytest.raises(MapError, match=r"^<map 'bad'>:0: an edge is a pair of node ids, not 'ab'$"):
        Map("bad", [MapNode("a", "hall", (0, 0)), MapNode("b", "hall", (1, 0))], ["ab"])  # type: ignore[list-item]
    with pytest.raises(MapError, match=r"at must be two integers"):
        Map("bad", [MapNode("a", "hall", [0, 0])], [])  # type: ignore[arg-type]


# -- loader errors: FILE:LINE: reason ------------------------------------------------

TWO = """\
name: m
nodes:
  - {id: a, type: hall, at: [0, 0]}
  - {id: b, type: hall, at: [1, 0]}
edges:
  - [a, b]
"""


def test_the_base_file_loads(tmp_path):
    m = load_text(tmp_path, TWO)
    assert m.edges == (("a", "b"),)


@pytest.mark.parametrize(
    ("text", "line", "reason"),
    [
        ("nodes: []\n", 1, "missing key 'name' (a map needs name, nodes and edges)"),
        ("name: m\nedges: []\n", 1, "missing key 'nodes' (a map needs name, nodes and edges)"),
        (TWO + "edge: []\n", 7, "unknown key 'edge' in map (expected name, nodes, edges) (did you mean edges?)"),
        ("- a\n- b\n", 1, "a map file is a mapping with keys name, nodes and edges"),
        ("name: ''\nnodes:\n  - {id: a, type: hall, at: [0, 0]}\n", 1, "name must be a non-empty string, not ''"),
        ("name: m\nnodes: []\n", 2, "a map needs at least one node"),
        ("name: m\nnodes: {a: 1}\n", 2, "nodes must be a list, not LineMap"),
        ("name: m\nnodes:\n  - [a, hall]\n", 3, "a node is a mapping {id, type, at}, not ['a', 'hall']"),
        ("name: m\nnodes:\n  - {id: a, type: hall, at: [0, 0], kind: x}\n", 3, "unknown key 'kind' in node (expected id, type, at)"),
        ("name: m\nnodes:\n  - {id: a, at: [0, 0]}\n", 3, "node is missing 'type' (a node has id, type and at)"),
        ("name: m\nnodes:\n  - id: 101\n    type: room\n    at: [0, 0]\n", 3, "node id must be a non-empty string, not 101 (quote it: '101')"),
        ("name: m\nnodes:\n  - {id: a, type: corridor, at: [0, 0]}\n", 3, "node a: unknown type 'corridor' (expected room, hall or junction)"),
        ("name: m\nnodes:\n  - {id: a, type: hal, at: [0, 0]}\n", 3, "node a: unknown type 'hal' (expected room, hall or junction) (did you mean hall?)"),
        ("name: m\nnodes:\n  - {id: a, type: hall, at: [0.5, 1]}\n", 3, "node a: at must be two integers [x, y], not [0.5, 1]"),
        ("name: m\nnodes:\n  - {id: a, type: hall, at: [1]}\n", 3, "node a: at must be two integers [x, y], not [1]"),
        ("name: m\nnodes:\n  - {id: a, type: hall, at: [true, 0]}\n", 3, "node a: at must be two integers [x, y], not [True, 0]"),
        ("name: m\nnodes:\n  - id: a\n    type: hall\n    at: 3\n", 5, "node a: at must be two integers [x, y], not 3"),
    ],
)
def test_format_errors(tmp_path, text, line, reason):
    expect_error(tmp_path, text, line, reason)


@pytest.mark.parametrize(
    ("nodes", "edges", "line", "reason"),
    [
        # ids unique, positions unique
        ("  - {id: a, type: hall, at: [0, 0]}\n  - {id: a, type: hall, at: [1, 0]}\n", "", 4, "duplicate node id 'a' (first on line 3)"),
        ("  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [0, 0]}\n", "", 4, "node b is at (0, 0), where a already is (line 3)"),
        # edges between existing grid neighbours, once, never a node to itself
        (None, "  - [a, c]\n", 6, "edge [a, c] names unknown node 'c'"),
        (None, "  - [a, bb]\n", 6, "edge [a, bb] names unknown node 'bb' (did you mean b?)"),
        (
            "  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [1, 1]}\n",
            "  - [a, b]\n",
            6,
            "edge [a, b] joins (0, 0) and (1, 1), which are not grid neighbours",
        ),
        (
            "  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [2, 0]}\n",
            "  - [a, b]\n",
            6,
            "edge [a, b] joins (0, 0) and (2, 0), which are not grid neighbours",
        ),
        (None, "  - [a, b]\n  - [b, a]\n", 7, "duplicate edge [b, a] (first on line 6)"),
        (None, "  - [a, b]\n  - [a, a]\n", 7, "edge [a, a] joins a to itself"),
        (None, "  - [a]\n", 6, "an edge is a list of two node ids, not ['a']"),
        (None, "  - a-b\n", 6, "an edge is a list of two node ids, not 'a-b'"),
        # consistency: junctions join 3 or more, halls at most 2 corridors, connected
        (
            "  - {id: a, type: junction, at: [0, 0]}\n  - {id: b, type: hall, at: [1, 0]}\n",
            "  - [a, b]\n",
            3,
            "junction a has 1 neighbour; a junction joins at least 3",
        ),
        ("  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [1, 0]}\n", "", 4, "node b cannot be reached from a; a map must be connected"),
    ],
)
def test_content_errors(tmp_path, nodes, edges, line, reason):
    if nodes is None:
        nodes = "  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [1, 0]}\n"
    expect_error(tmp_path, f"name: m\nnodes:\n{nodes}edges:\n{edges or '  []'}\n", line, reason)


def test_a_hall_where_three_corridors_meet_is_refused(tmp_path):
    text = """\
    name: t
    nodes:
      - {id: h1, type: hall, at: [0, 0]}
      - {id: h2, type: hall, at: [1, 0]}
      - {id: h3, type: hall, at: [2, 0]}
      - {id: h4, type: hall, at: [1, -1]}
      - {id: r1, type: room, at: [1, 1]}
    edges: [[h1, h2], [h2, h3], [h2, h4], [h2, r1]]
    """
    expect_error(tmp_path, text, 4, "hall h2 joins 3 halls or junctions (h1, h3, h4); where three ways meet, type the node junction")
    # rooms off a hall do not count: doors on both sides keep it a hall
    m = load_text(
        tmp_path,
        """\
    name: t
    nodes:
      - {id: h1, type: hall, at: [0, 0]}
      - {id: h2, type: hall, at: [1, 0]}
      - {id: h3, type: hall, at: [2, 0]}
      - {id: r1, type: room, at: [1, 1]}
      - {id: r2, type: room, at: [1, -1]}
    edges: [[h1, h2], [h2, h3], [h2, r1], [h2, r2]]
    """,
    )
    assert m.nodes["h2"].type == "hall" and m.degree("h2") == 4


def test_yaml_errors_and_missing_file(tmp_path):
    with pytest.raises(MapError) as info:
        load_text(tmp_path, "name: m\nnodes:\n  - {id: a, type: hall, at: [0, 0]\n  - {id: b}\n")
    assert re.fullmatch(re.escape(display_path(tmp_path / "map.yaml")) + r":\d: invalid YAML: [^\n]+", str(info.value))
    assert info.value.line in (3, 4)
    with pytest.raises(MapError, match=r"^<string>:\d: invalid YAML: "):
        Map.from_yaml("name: m\nnodes:\n  - {id: a, type: hall, at: [0, 0]\n  - {id: b}\n")
    expect_error(tmp_path, "name: m\nname: n\n", 2, "duplicate key 'name' (first on line 1)")
    with pytest.raises(MapError) as info:
        load_map(tmp_path / "nowhere.yaml")
    assert str(info.value) == f"{display_path(tmp_path / 'nowhere.yaml')}:0: no such map file"


def test_from_yaml_names_its_source():
    with pytest.raises(MapError) as info:
        Map.from_yaml("name: m\nnodes:\n  - {id: a, type: hal, at: [0, 0]}\n", "inline.yaml")
    assert str(info.value).startswith("inline.yaml:3: node a: unknown type 'hal'")
    with pytest.raises(MapError, match=r"^<string>:1: missing key 'nodes'"):
        Map.from_yaml("name: m\n")


def test_unsafe_yaml_is_refused():
    with pytest.raises(MapError, match="invalid YAML"):
        Map.from_yaml("name: !!python/object/apply:os.system [echo hi]\nnodes: []\n")


# -- the robot ----------------------------------------------------------------------


def test_robot_moves_and_turns():
    robot = Robot(small_map(), "h1", "E")
    assert (robot.node, robot.heading, robot.path, robot.actions) == ("h1", "E", ("h1",), 0)
    assert robot.move("forward") and robot.node == "j1" and robot.actions == 1
    # moving left turns and moves: one action
    assert robot.move("left")
    assert (robot.node, robot.heading, robot.actions) == ("r1", "N", 2)
    # nothing ahead of the room: no move, no turn, no action
    assert not robot.move("forward") and not robot.move("left") and not robot.move("right")
    assert (robot.node, robot.heading, robot.actions) == ("r1", "N", 2)
    assert robot.move("back")
    assert (robot.node, robot.heading, robot.actions) == ("j1", "S", 3)
    assert robot.move("right")  # facing S, right is W
    assert (robot.node, robot.heading) == ("h1", "W")
    assert robot.path == ("h1", "j1", "r1", "j1", "h1")
    assert repr(robot) == "<Robot at h1 facing W after 4 actions>"


def test_robot_faces_without_moving():
    robot = Robot(small_map(), "j1", "E")
    assert robot.face("left") and (robot.node, robot.heading, robot.actions) == ("j1", "N", 1)
    assert robot.face("back") and robot.heading == "S" and robot.actions == 2
    assert robot.face("right") and robot.heading == "W" and robot.actions == 3
    assert robot.path == ("j1",)  # turning on the spot adds nothing to the path
    assert robot.move("forward") and robot.move("back")
    assert robot.path == ("j1", "h1", "j1")
    # from h1 facing E there is nothing left, right or behind: face fails and counts nothing
    robot = Robot(small_map(), "h1", "E")
    assert not robot.face("left") and not robot.face("right") and not robot.face("back")
    assert (robot.heading, robot.actions) == ("E", 0)
    with pytest.raises(ValueError, match="face takes left, right or back"):
        robot.face("forward")
    with pytest.raises(ValueError, match="move takes forward, left, right or back"):
        robot.move("up")


def test_robot_view():
    robot = Robot(small_map(), "h1", "E")
    view = robot.view()
    assert view == LocalView("E", Seen("h1", "hall", 1, "dead-end"), Seen("j1", "junction", 4, "four"), None, None, None)
    assert view.halls == {} and view.down_hall == {}  # a map without landmarks shows none
    robot.move("forward")
    view = robot.view()
    assert view.heading == "E"
    assert (view.forward.id, view.forward.type, view.forward.degree) == ("h2", "hall", 2)
    assert view.left == Seen("r1", "room", 1, "dead-end")
    assert view.right is not None and (view.right.id, view.right.degree) == ("h3", 2)
    assert view.back == Seen("h1", "hall", 1, "dead-end")
    assert view.current == view.relative("current") == Seen("j1", "junction", 4, "four")
    assert [view.relative(r) for r in ("forward", "left", "right", "back")] == [view.forward, view.left, view.right, view.back]
    with pytest.raises(ValueError, match="current, forward, left, right and back"):
        view.relative("ahead")


def test_robot_start_is_checked():
    m = small_map()
    with pytest.raises(ValueError, match=r"^heading must be one of N, E, S, W, not 'north'$"):
        Robot(m, "h1", "north")
    with pytest.raises(ValueError, match=r"^no start node 'h4' in map 'small' \(did you mean h1, h2, h3\?\)$"):
        Robot(m, "h4", "N")
    with pytest.raises(ValueError, match=r"^no start node 'lobby' in map 'small' \(it has 7 nodes\)$"):
        Robot(m, "lobby", "N")


def _values(obj: object) -> list[object]:
    return [getattr(obj, name) for name in dir(obj) if not name.startswith("_")]


def test_the_robot_sees_only_its_node_and_neighbours():
    m = small_map()
    robot = Robot(m, "j1", "E")
    view = robot.view()
    # a view holds plain values only: a heading, and Seen records made of str and int
    assert set(vars(view)) == {"heading", "current", "forward", "left", "right", "back", "halls", "down_hall"}
    assert {n for n in dir(view) if not n.startswith("_")} == set(vars(view)) | {"relative", "hall"}
    fields = {"id", "type", "degree", "shape", "item"}
    for seen in (view.current, view.forward, view.left, view.right, view.back):
        assert type(seen) is Seen
        assert set(vars(seen)) == fields
        assert {n for n in dir(seen) if not n.startswith("_")} == fields
        assert type(seen.id) is str and type(seen.type) is str and type(seen.degree) is int
    # ... and only of the current node and its neighbours
    robot = Robot(m, "h1", "E")
    robot.move("forward")
    robot.move("right")
    ids = {s.id for s in vars(robot.view()).values() if isinstance(s, Seen)}
    assert ids == {"h3", "j1", "r3"} and ids <= {robot.node, *m.neighbours(robot.node).values()}
    # the robot's public face: three methods and four read-only plain values
    public = {n for n in dir(robot) if not n.startswith("_")}
    assert public == {"view", "move", "face", "heading", "node", "path", "actions"}
    assert all(name.startswith("_") for name in vars(robot))
    for value in _values(robot):
        assert not isinstance(value, (Map, MapNode, dict))
    assert isinstance(robot.path, tuple) and all(type(p) is str for p in robot.path)
    for name in ("heading", "node", "path", "actions"):
        with pytest.raises(AttributeError):
            setattr(robot, name, None)
    assert "small" not in repr(robot) and "Map" not in repr(robot)


# -- the generator ------------------------------------------------------------------


def test_generator_is_deterministic():
    a, b = generate_map(400, seed=11), generate_map(400, seed=11)
    assert a == b and a.to_yaml() == b.to_yaml()
    assert generate_map(400, seed=12) != a
    assert a.name == "generated-400-seed-11"


@pytest.mark.parametrize("n", [1, 2, 3, 10, 57, 400])
def test_generator_gives_exactly_n_connected_nodes(n):
    m = generate_map(n, seed=n)
    assert len(m.nodes) == n
    assert reachable(m) == set(m.nodes)


def test_generated_maps_look_like_buildings():
    m = generate_map(2000, seed=5)
    kinds = {kind: [i for i, node in m.nodes.items() if node.type == kind] for kind in ("room", "hall", "junction")}
    assert all(kinds.values())
    assert 0.25 < len(kinds["room"]) / len(m) < 0.45
    assert {m.degree(j) for j in kinds["junction"]} == {3, 4}
    for room in kinds["room"]:
        (door,) = m.neighbours(room).values()
        assert m.nodes[door].type == "hall"
    for hall in kinds["hall"]:
        corridors = [n for n in m.neighbours(hall).values() if m.nodes[n].type != "room"]
        assert len(corridors) <= 2
    assert cycles(m) > 0
    # halls come in straight runs: most halls with two corridor neighbours have them opposite
    straight = corner = 0
    for hall in kinds["hall"]:
        ways = [h for h, n in m.neighbours(hall).items() if m.nodes[n].type != "room"]
        if len(ways) == 2:
            straight += behind(ways[0]) == ways[1]
            corner += behind(ways[0]) != ways[1]
    assert straight > 4 * corner
    assert generate_map(2000, seed=5, loop_fraction=0.0).edges and cycles(generate_map(2000, seed=5, loop_fraction=0)) == 0
    assert not any(n.type == "room" for n in generate_map(300, seed=1, room_fraction=0).nodes.values())


def test_generator_arguments_are_checked():
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="n_nodes"):
            generate_map(bad, seed=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="loop_fraction"):
        generate_map(10, seed=1, loop_fraction=1.5)
    with pytest.raises(ValueError, match="room_fraction"):
        generate_map(10, seed=1, room_fraction=0.9)


def test_generator_builds_ten_thousand_nodes_fast():
    start = time.process_time()  # CPU time: a machine busy with other work does not fail it
    m = generate_map(10_000, seed=2024)
    elapsed = time.process_time() - start
    assert len(m.nodes) == 10_000
    assert elapsed < 1.5, f"{elapsed:.2f} s"


# -- the shipped maps ------------------------------------------------------------------

SHIPPED = {
    "cs_building.yaml": "cs-building",
    "research_lab.yaml": "research-lab",
    "apartment.yaml": "apartment-building",
    "academic_support.yaml": "academic-support-center",
}


@pytest.mark.parametrize("file", sorted(SHIPPED))
def test_shipped_maps_load(file):
    m = load_map(MAPS / file)
    assert m.name == SHIPPED[file]
    assert reachable(m) == set(m.nodes)
    prefix = {"room": "r", "hall": "h", "junction": "j"}
    assert all(node_id.startswith(prefix[node.type]) for node_id, node in m.nodes.items())
    assert Map.from_yaml(m.to_yaml()) == m
    assert file in (MAPS / "README.md").read_text()


@pytest.mark.parametrize("file", ["cs_building.yaml", "research_lab.yaml"])
def test_simple_maps_are_long_halls_with_rooms(file):
    m = load_map(MAPS / file)
    types = [n.type for n in m.nodes.values()]
    assert 30 <= len(m) <= 60
    assert 1 <= types.count("junction") <= 2
    assert types.count("room") >= 15
    assert cycles(m) == 0


@pytest.mark.parametrize("file", ["apartment.yaml", "academic_support.yaml"])
def test_complex_maps_have_loops_and_crossings(file):
    m = load_map(MAPS / file)
    junction_degrees = [m.degree(i) for i, n in m.nodes.items() if n.type == "junction"]
    assert len(m) >= 80
    assert cycles(m) >= 2
    assert junction_degrees.count(3) >= 2 and junction_degrees.count(4) >= 2
    assert sum(n.type == "room" for n in m.nodes.values()) >= 30
