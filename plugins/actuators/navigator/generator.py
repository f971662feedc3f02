"""Seeded building-like maps of any size, for tests and benchmarks.

:func:`generate_map` grows a corridor network on the grid from one cell: it
picks a corridor cell, picks a free direction and lays a straight run of 3 to 9
cells. A run never goes alongside another corridor (a one-cell gap stays free
for rooms, unless the map is so crowded that no such start is left); when it
runs into a corridor it joins it with probability ``loop_fraction``, closing a
loop, or stops short. About a quarter of the runs start from the free side of a T,
making a 4-way crossing. A corridor cell where three or four corridors meet is
a ``junction``; the others are ``hall``. Rooms (one door each) then go on free
cells beside halls, ``room_fraction`` of the nodes. The map has exactly
``n_nodes`` nodes, is connected and is the same for the same arguments (it uses
``random.Random(seed)`` only).

    >>> m = generate_map(200, seed=3)
    >>> len(m.nodes), m == generate_map(200, seed=3)
    (200, True)

Ids are ``h1, h2, ...`` for halls and ``j1, ...`` for junctions, numbered in
the order their cells were laid, then ``r1, ...`` for rooms, in the order of the
halls they open off.
"""

from __future__ import annotations

import math
import random

from groundling.plugins.actuators.navigator.maps import HEADINGS, Map, MapNode

_DELTA = {"N": (0, 1), "E": (1, 0), "S": (0, -1), "W": (-1, 0)}
_SIDES = {"N": ((-1, 0), (1, 0)), "S": ((-1, 0), (1, 0)), "E": ((0, -1), (0, 1)), "W": ((0, -1), (0, 1))}
_RUN = (3, 9)
_CROSSING_CHANCE = 0.25


class _Corridors:
    """The corridor network while it grows: cells in laying order and their links."""

    def __init__(self, rng: random.Random, loop_fraction: float) -> None:
        self.rng = rng
        self.loop_fraction = loop_fraction
        self.cells: list[tuple[int, int]] = [(0, 0)]
        self.index: dict[tuple[int, int], int] = {(0, 0): 0}
        self.links: list[dict[str, int]] = [{}]
        self.tees: list[int] = []  # cells that had three corridors when they got their third

    def _link(self, a: int, heading: str, b: int) -> None:
        opposite = HEADINGS[(HEADINGS.index(heading) + 2) % 4]
        self.links[a][heading] = b
        self.links[b][opposite] = a
        for cell in (a, b):
            if len(self.links[cell]) == 3:
                self.tees.append(cell)

    def _open(self, cell: tuple[int, int], heading: str) -> bool:
        """Whether a corridor may be laid on ``cell`` going ``heading``: free, with free cells either side."""
        if cell in self.index:
            return False
        x, y = cell
        return all((x + dx, y + dy) not in self.index for dx, dy in _SIDES[heading])

    def grow(self, target: int) -> None:
        rng, cells, index = self.rng, self.cells, self.index
        failures = 0
        while len(cells) < target:
            if self.tees and rng.random() < _CROSSING_CHANCE:
                start = rng.choice(self.tees)
                free = [h for h in HEADINGS if h not in self.links[start]]
                if not free:
                    continue
                heading = free[0]
            else:
                start = rng.randrange(len(cells))
                heading = HEADINGS[rng.randrange(4)]
                if heading in self.links[start]:
                    continue
            dx, dy = _DELTA[heading]
            x, y = cells[start]
            first = (x + dx, y + dy)
            if not self._open(first, heading) and not (failures > 50 and first not in index):
                failures += 1
                continue
            failures = 0
            here = start
            for _ in range(rng.randint(*_RUN)):
                x, y = cells[here]
                nxt = (x + dx, y + dy)
                other = index.get(nxt)
                if other is not None:
                    if heading not in self.links[here] and rng.random() < self.loop_fraction:
                        self._link(here, heading, other)
                    break
                if here != start and not self._open(nxt, heading):
                    break
                index[nxt] = len(cells)
                cells.append(nxt)
                self.links.append({})
                self._link(here, heading, index[nxt])
                here = index[nxt]
                if len(cells) >= target:
                    break

    def room_slots(self) -> dict[tuple[int, int], list[int]]:
        """Free cells beside halls (corridor cells with at most two corridor links), with their halls."""
        slots: dict[tuple[int, int], list[int]] = {}
        for i, (x, y) in enumerate(self.cells):
            if len(self.links[i]) > 2:
                continue
            for heading in HEADINGS:
                if heading in self.links[i]:
                    continue
                dx, dy = _DELTA[heading]
                cell = (x + dx, y + dy)
                if cell not in self.index:
                    slots.setdefault(cell, []).append(i)
        return slots


def generate_map(n_nodes: int, seed: int, *, loop_fraction: float = 0.3, room_fraction: float = 0.35, name: str | None = None) -> Map:
    """A connected building-like map with exactly ``n_nodes`` nodes, the same for the same arguments.

    ``loop_fraction`` (0..1) is the chance that a corridor growing into another
    one joins it and closes a loop (0 gives a tree); ``room_fraction`` (0..0.5)
    is the share of nodes that are rooms. ``name`` defaults to
    ``generated-N-seed-S``.
    """
    if isinstance(n_nodes, bool) or not isinstance(n_nodes, int) or n_nodes < 1:
        raise ValueError(f"n_nodes must be a positive integer, not {n_nodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, not {seed!r}")
    if not 0.0 <= loop_fraction <= 1.0:
        raise ValueError(f"loop_fraction must be between 0 and 1, not {loop_fraction!r}")
    if not 0.0 <= room_fraction <= 0.5:
        raise ValueError(f"room_fraction must be between 0 and 0.5, not {room_fraction!r}")
    rng = random.Random(seed)
    rooms = min(round(n_nodes * room_fraction), n_nodes - 1)
    corridors = _Corridors(rng, loop_fraction)
    corridors.grow(n_nodes - rooms)
    slots = corridors.room_slots()
    while len(slots) < rooms:  # rare: too few free cells beside halls; lay more corridor instead
        more = max(1, math.ceil((rooms - len(slots)) / 2))
        rooms -= more
        corridors.grow(n_nodes - rooms)
        slots = corridors.room_slots()

    counts = {"hall": 0, "junction": 0, "room": 0}
    prefix = {"hall": "h", "junction": "j", "room": "r"}

    def new_id(kind: str) -> str:
        counts[kind] += 1
        return f"{prefix[kind]}{counts[kind]}"

    nodes: list[MapNode] = []
    ids: list[str] = []
    for i, cell in enumerate(corridors.cells):
        kind = "junction" if len(corridors.links[i]) >= 3 else "hall"
        ids.append(new_id(kind))
        nodes.append(MapNode(ids[-1], kind, cell))
    edges = [(ids[a], ids[b]) for a, links in enumerate(corridors.links) for b in links.values() if a < b]
    chosen = sorted(rng.sample(range(len(slots)), rooms))
    slot_cells = list(slots)
    for k in chosen:
        cell = slot_cells[k]
        door = rng.choice(slots[cell])
        room_id = new_id("room")
        nodes.append(MapNode(room_id, "room", cell))
        edges.append((ids[door], room_id))
    return Map(name or f"generated-{n_nodes}-seed-{seed}", nodes, edges)
