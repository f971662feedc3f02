"""The robot on a topological map: it sees only where it stands and what is next to it.

A :class:`Robot` stands on one node facing one heading. What it can see is a
:class:`LocalView`: the current node and the neighbours ahead, to its left, to
its right and behind, each a :class:`Seen` (id, type and how many neighbours
that node has). The neighbour count is visible from next door by choice: from
the entrance of an intersection you can see how many corridors leave it, so
``(junction4 forward-loc)`` can be answered before stepping in. Nothing else of
the map is visible: no positions, no nodes two steps away, no map object.

The robot does two things, each one action:

- ``move(relative)`` faces the neighbour ``forward``, ``left``, ``right`` or
  ``back`` and moves into it (turning and moving together count as one action);
  it returns False, without moving or turning, when there is no such neighbour.
- ``face(relative)`` turns to face the neighbour ``left``, ``right`` or ``back``
  without moving; False, without turning, when there is none.

``path`` is the visited node ids from the start on, consecutive repeats
collapsed; ``actions`` counts the moves and turns taken, for the step limit of
RCL programs.

    >>> from groundling.plugins.actuators.navigator.maps import Map, MapNode
    >>> m = Map("ell", [MapNode("h1", "hall", (0, 0)), MapNode("h2", "hall", (1, 0)),
    ...                 MapNode("r1", "room", (1, 1))], [("h1", "h2"), ("h2", "r1")])
    >>> robot = Robot(m, "h1", "E")
    >>> robot.move("forward"), robot.move("left"), robot.move("forward")
    (True, True, False)
    >>> robot
    <Robot at r1 facing N after 2 actions>
    >>> robot.path
    ('h1', 'h2', 'r1')
    >>> robot.view().back
    Seen(id='h2', type='hall', degree=2)

The map is kept in a name-mangled attribute. That keeps honest code honest (no
public attribute, property or return value reaches it); it is not a sandbox.
"""

from __future__ import annotations

import dataclasses
import typing

from groundling.plugins.actuators.navigator.maps import HEADINGS, Hall, Map, _suggest, behind, left_of, right_of

RELATIVES: tuple[str, ...] = ("forward", "left", "right", "back")
"""The directions ``move`` takes, relative to the robot's heading."""

_VIEW_NAMES = ("current", *RELATIVES)
_FACEABLE = ("left", "right", "back")
_TURN: dict[str, typing.Callable[[str], str]] = {
    "forward": lambda h: h,
    "left": left_of,
    "right": right_of,
    "back": behind,
}


@dataclasses.dataclass(frozen=True)
class Seen:
    """What the robot can see of one node: its id, type, how many neighbours it has, its shape and the item there."""

    id: str
    type: str
    degree: int
    shape: str = ""
    item: str = ""


@dataclasses.dataclass(frozen=True)
class LocalView:
    """The robot's heading, the node it stands on and its neighbours by direction (None: no such node)."""

    heading: str
    current: Seen
    forward: Seen | None
    left: Seen | None
    right: Seen | None
    back: Seen | None
    halls: typing.Mapping[str, Hall] = dataclasses.field(default_factory=dict)
    """The hall leaving towards ``forward``, ``left``, ``right``, ``back``, where one does (floor and painting)."""
    down_hall: typing.Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    """The items a person sees looking down the hall that way, nearest first (the halls are straight lines)."""

    def relative(self, name: str) -> Seen | None:
        """The node called ``name``: ``current``, ``forward``, ``left``, ``right`` or ``back``."""
        if name not in _VIEW_NAMES:
            raise ValueError(f"a view has current, forward, left, right and back, not {name!r}")
        return typing.cast("Seen | None", getattr(self, name))

    def hall(self, name: str) -> Hall | None:
        """The hall towards ``forward``, ``left``, ``right`` or ``back`` (None: a wall that way)."""
        if name not in RELATIVES:
            raise ValueError(f"halls lead forward, left, right or back, not {name!r}")
        return self.halls.get(name) if self.relative(name) is not None else None


class Robot:
    """A robot on ``map`` at node ``start``, facing ``heading`` (N, E, S or W)."""

    def __init__(self, map: Map, start: str, heading: str) -> None:
        if not isinstance(map, Map):
            raise TypeError(f"a Robot needs a Map, not {type(map).__name__}")
        if heading not in HEADINGS:
            raise ValueError(f"heading must be one of N, E, S, W, not {heading!r}")
        if not isinstance(start, str) or start not in map:
            hint = _suggest(str(start), map.nodes) or f" (it has {len(map)} nodes)"
            raise ValueError(f"no start node {start!r} in map {map.name!r}{hint}")
        self.__map = map
        self.__node = start
        self.__heading = heading
        self.__path = [start]
        self.__actions = 0

    @property
    def heading(self) -> str:
        return self.__heading

    @property
    def node(self) -> str:
        """The id of the node the robot stands on."""
        return self.__node

    @property
    def path(self) -> tuple[str, ...]:
        """Visited node ids from the start on, consecutive repeats collapsed."""
        return tuple(self.__path)

    @property
    def actions(self) -> int:
        """Moves and turns taken so far (a move that also turns is one action)."""
        return self.__actions

    def __seen(self, node_id: str | None) -> Seen | None:
        if node_id is None:
            return None
        node = self.__map.nodes[node_id]
        return Seen(node_id, node.type, self.__map.degree(node_id), self.__map.shape(node_id), node.item)

    def __down(self, heading: str) -> tuple[str, ...]:
        items, node, seen = [], self.__map.neighbour(self.__node, heading), {self.__node}
        while node is not None and node not in seen:
            seen.add(node)
            if self.__map.nodes[node].item:
                items.append(self.__map.nodes[node].item)
            node = self.__map.neighbour(node, heading)
        return tuple(items)

    def view(self) -> LocalView:
        """What the robot sees from where it stands."""
        here, heading = self.__node, self.__heading
        ways = self.__map.neighbours(here)
        current = self.__seen(here)
        assert current is not None
        halls: dict[str, Hall] = {}
        down: dict[str, tuple[str, ...]] = {}
        if self.__map.landmarks:
            for r in RELATIVES:
                hall = self.__map.hall(here, _TURN[r](heading))
                if hall is not None:
                    halls[r] = hall
                    down[r] = self.__down(_TURN[r](heading))
        forward, left, right, back = (self.__seen(ways.get(_TURN[r](heading))) for r in RELATIVES)
        return LocalView(heading, current, forward, left, right, back, halls=halls, down_hall=down)

    def move(self, relative: str) -> bool:
        """Face the neighbour ``relative`` to the heading and move into it; False if there is none."""
        if relative not in RELATIVES:
            raise ValueError(f"move takes forward, left, right or back, not {relative!r}")
        heading = _TURN[relative](self.__heading)
        target = self.__map.neighbour(self.__node, heading)
        if target is None:
            return False
        self.__heading = heading
        self.__node = target
        self.__actions += 1
        if self.__path[-1] != target:
            self.__path.append(target)
        return True

    def face(self, relative: str) -> bool:
        """Turn to face the neighbour ``left``, ``right`` or ``back`` without moving; False if there is none.

        On a map with free turns (:attr:`~.maps.Map.free_turns`) a wall may be faced too.
        """
        if relative not in _FACEABLE:
            raise ValueError(f"face takes left, right or back, not {relative!r}")
        heading = _TURN[relative](self.__heading)
        if self.__map.neighbour(self.__node, heading) is None and not self.__map.free_turns:
            return False
        self.__heading = heading
        self.__actions += 1
        return True

    def __repr__(self) -> str:
        return f"<Robot at {self.__node} facing {self.__heading} after {self.__actions} actions>"
