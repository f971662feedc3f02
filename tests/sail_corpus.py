"""A small corpus of ours in the SAIL corpus's formats, for the tests (the real one is GPL-2.0 and is never read by them).

Three seeded 4 x 3 mazes named Grid, Jelly and L (floors, paintings and
items drawn from the SAIL kinds), and templated sentences whose paths are
what a known RCL program does on them, recorded pose by pose as the corpus
records people. :func:`write_corpus` writes the three map files and both
example files into a directory, as ``--data`` expects.
"""

from __future__ import annotations

import random
from pathlib import Path

from groundling.plugins.actuators.navigator.interpreter import Interpreter
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.actuators.navigator.sail.maps import parse_sail_map
from groundling.plugins.parsers.rcl.language import read_program

FLOORS = ("blue", "brick", "concrete", "flower", "grass", "gravel", "wood", "yellow")
PAINTINGS = ("butterfly", "fish", "tower")
ITEMS = ("barstool", "chair", "easel", "hatrack", "lamp", "sofa")
NUMBERS = {1: "one", 2: "two", 3: "three"}

# every cell of a 4 x 3 grid; these edges, a spanning tree plus two loops
_EDGES = [((0, 0), (1, 0)), ((1, 0), (2, 0)), ((2, 0), (3, 0)), ((1, 0), (1, 1)), ((0, 1), (1, 1)), ((1, 1), (2, 1)), ((2, 1), (3, 1)),
          ((3, 0), (3, 1)), ((3, 1), (3, 2)), ((1, 1), (1, 2)), ((1, 2), (2, 2)), ((0, 1), (0, 2))]  # fmt: skip


def maze_xml(name: str, seed: int) -> str:
    """A maze in the SAIL map XML: the fixed layout, seeded floors (one per straight hall), paintings and items."""
    rng = random.Random(seed)
    cells = sorted({c for e in _EDGES for c in e})
    items = {c: (rng.choice(ITEMS) if rng.random() < 0.5 else "") for c in cells}
    lines = [f'<?xml version="1.0"?>\n<map name="{name}" xplus="90" xminus="270" yminus="0" yplus="180">']
    lines += [f'  <node x="{x}" y="{y}" item="{items[(x, y)]}" />' for x, y in cells]
    for (ax, ay), (bx, by) in _EDGES:
        lines.append(f'  <edge node1="{ax},{ay}" node2="{bx},{by}" wall="{rng.choice(PAINTINGS)}" floor="{rng.choice(FLOORS)}" />')
    return "\n".join(lines + ["</map>\n"])


MAPS = {"Grid": maze_xml("Grid", 1), "Jelly": maze_xml("Jelly", 2), "L": maze_xml("L", 3)}


def _templates(rng: random.Random) -> list[tuple[str, str]]:
    """(sentence, program) pairs of a few kinds, worded several ways."""
    side = rng.choice(("left", "right"))
    n = rng.choice((1, 2, 3))
    item = rng.choice(ITEMS)
    count = rng.choice((NUMBERS[n], str(n)))
    go = rng.choice(("go forward", "walk", "move forward"))
    return [
        (f"{rng.choice(('turn', 'take a', 'make a'))} {side}", f"(face {side}-loc)"),
        (f"{go} {count} {rng.choice(('segments', 'steps', 'blocks'))}", f"(do-n-times {n} (move-to forward-loc))"),
        (f"{rng.choice(('walk to', 'go to', 'move until you reach'))} the {item}",
         f"(do-sequentially (move-to forward-loc) (do-until (item current-loc :{item}) (move-to forward-loc)))"),
        (f"{rng.choice(('turn around', 'turn back', 'face the other way'))}", "(face back-loc)"),
        (f"turn {side} and {go} {count}", f"(do-sequentially (face {side}-loc) (do-n-times {n} (move-to forward-loc)))"),
        (f"{rng.choice(('go to the end of the hall', 'walk until the wall', 'go all the way down'))}",
         "(do-until (not (exists forward-loc)) (move-to forward-loc))"),
    ]  # fmt: skip


def _walk(m: object, program: str, node: str, heading: str) -> list[tuple[str, str]] | None:
    """The poses a program passes through, one per action, from the start; None where it fails."""
    robot = Robot(m, node, heading)  # type: ignore[arg-type]
    poses = [(node, heading)]
    steps = Interpreter(robot).eval(read_program(program))
    try:
        while True:
            next(steps)
            poses.append((robot.node, robot.heading))
    except StopIteration as done:
        return poses if done.value else None


def examples(n_per_map: int, seed: int = 0) -> tuple[list[str], list[str]]:
    """The ``<example>`` elements of both files: single sentences, and paragraphs of three of them run in turn."""
    rng = random.Random(seed)
    singles, paragraphs = [], []
    for name, text in MAPS.items():
        sail = parse_sail_map(text, name)
        nodes = list(sail.map.nodes)
        made = 0
        while made < n_per_map:
            node, heading = rng.choice(nodes), rng.choice("NESW")
            sentences, path = [], [(node, heading)]
            floors = sorted({h.floor for h in (sail.map.hall(node, d) for d in "NESW") if h is not None})
            for k in range(3):
                if k == 0:  # the start heading is unknown (as in the corpus): people first say which way to face
                    floor = rng.choice(floors)
                    sentence = f"{rng.choice(('face the', 'turn to face the', 'look down the'))} {floor} {rng.choice(('hall', 'floor', 'path'))}"
                    program = f"(do-until (floor forward-loc :{floor}) (face left-loc))"
                else:
                    sentence, program = rng.choice(_templates(rng))
                poses = _walk(sail.map, program, *path[-1])
                if poses is None:
                    break
                first = len(path) == 1
                pid = f"{name}{made}"
                sentences.append(sentence)
                singles.append(_element(f"{pid}-{len(sentences)}", name, sentence, [_cell(sail, p, unknown=first and i == 0) for i, p in enumerate(poses)]))
                path += poses[1:]
            if len(sentences) == 3:
                paragraphs.append(_element(f"{name}{made}", name, ". ".join(sentences) + ".", [_cell(sail, p, unknown=i == 0) for i, p in enumerate(path)]))
            made += 1
    return singles, paragraphs


def _cell(sail: object, pose: tuple[str, str], unknown: bool = False) -> tuple[int, int, int]:
    x, y = sail.cell(pose[0])  # type: ignore[attr-defined]
    return x, y, -1 if unknown else sail.degrees(pose[1])  # type: ignore[attr-defined]


def _element(ident: str, name: str, text: str, path: list[tuple[int, int, int]]) -> str:
    return (
        f'  <example id="{ident}" map="{name}">\n    <instruction filename="Ours-{name}.txt">\n      {text}\n    </instruction>\n'
        f"    <path>\n      {path!r}\n    </path>\n  </example>"
    )


def write_corpus(directory: Path, n_per_map: int = 60, seed: int = 0) -> Path:
    """The three maps and both example files in ``directory``; returns it."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, file in (("Grid", "map-grid.xml"), ("Jelly", "map-jelly.xml"), ("L", "map-l.xml")):
        (directory / file).write_text(MAPS[name])
    singles, paragraphs = examples(n_per_map, seed)
    (directory / "SingleSentence.xml").write_text('<?xml version="1.0"?>\n<examples>\n' + "\n".join(singles) + "\n</examples>\n")
    (directory / "Paragraph.xml").write_text('<?xml version="1.0"?>\n<examples>\n' + "\n".join(paragraphs) + "\n</examples>\n")
    return directory
