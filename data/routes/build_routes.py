"""Build data/routes/short.jsonl (1,000 one-sentence cases) and long.jsonl (200 five-sentence cases).

Run with the project's Python (about ten seconds)::

    python data/routes/build_routes.py            # writes short.jsonl and long.jsonl next to this file
    python data/routes/build_routes.py --check    # rebuild in memory and compare with the files

As in the original route-following experiments, cases are made by recombining corpus
sentences (data/corpus/directions.jsonl) over random paths on the four shipped maps
(data/maps/*.yaml), with the direct interpreter as the judge:

- short: a random map (250 cases each), start node and heading; a corpus sentence whose
  program, run from there, succeeds, moves at least 2 nodes and in which every clause it
  mentions took at least one move or turn, and every clause other than a bare turn moved
  at least one node (so "go to the end of the hall and turn left" is not used where the
  robot already stands at the end). The path is ``Outcome.path``.
- long: the same on 50 cases per map, chaining 4-6 such sentences (most often 5) by ONE
  author, each starting where the previous one ended, heading included; the whole chain also
  runs as one program within the default step limit of 200. The path is the whole visited
  sequence (consecutive repeats collapsed).

Each line: ``{"map": "../maps/<file>.yaml", "start", "heading", "instruction", "path",
"authors", "programs", "sentences"}``; ``authors``, ``programs`` and ``sentences`` are
parallel lists, one entry per sentence, so evaluation can hold authors out and tests can
replay every program. ``instruction`` is the sentences each ending with a period, joined by
a space.
"""

from __future__ import annotations

import json
import random
import sys
import time
from pathlib import Path

from groundling.plugins.actuators.navigator.interpreter import DEFAULT_STEP_LIMIT, execute
from groundling.plugins.actuators.navigator.maps import HEADINGS, Map, load_map
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import Expr, read_program

HERE = Path(__file__).resolve().parent
CORPUS = HERE.parent / "corpus" / "directions.jsonl"
MAPS = ["cs_building", "research_lab", "apartment", "academic_support"]
SEED = 4242
N_SHORT, N_LONG = 1000, 200
LONG_LENGTHS = [4, 5, 5, 5, 5, 6]
MIN_MOVE = 2
TURNS = {"turn-left", "turn-right", "verify"}  # clauses that need not change the node


def sentence_text(text: str) -> str:
    """The sentence ending in exactly one period."""
    return text.strip().rstrip(".!?;, ").strip() + "."


class Sentence:
    def __init__(self, row: dict) -> None:
        self.text: str = row["text"]
        self.rcl: str = row["rcl"]
        self.author: str = row["author"]
        self.program: Expr = read_program(row["rcl"])
        self.clauses: list[Expr] = [read_program(c) for c in row.get("clauses") or [row["rcl"]]]


_RUNS: dict[tuple[int, int, str, str], tuple[list[str], str, int] | None] = {}


def run(sentence: Sentence, world: Map, node: str, heading: str) -> tuple[list[str], str, int] | None:
    """Path, final heading and steps of ``sentence`` from (node, heading), or None if it is not usable there."""
    key = (id(sentence), id(world), node, heading)
    if key not in _RUNS:
        _RUNS[key] = _run(sentence, world, node, heading)
    return _RUNS[key]


def _run(sentence: Sentence, world: Map, node: str, heading: str) -> tuple[list[str], str, int] | None:
    outcome = execute(sentence.program, Robot(world, node, heading))
    if outcome.status != "success" or len(outcome.path) - 1 < MIN_MOVE:
        return None
    if len(sentence.clauses) > 1:
        robot = Robot(world, node, heading)
        for clause in sentence.clauses:
            before, visited = robot.actions, len(robot.path)
            if execute(clause, robot).status != "success" or robot.actions == before:
                return None  # a clause the sentence mentions did nothing here: a simpler reading fits
            if clause.op not in TURNS and len(robot.path) == visited:
                return None  # a clause that should move ("to the end of the hall") only turned
        if list(robot.path) != outcome.path:
            return None
    return outcome.path, outcome.heading, outcome.steps


def case(map_name: str, start: str, heading: str, used: list[Sentence], path: list[str]) -> dict:
    return {
        "map": f"../maps/{map_name}.yaml",
        "start": start,
        "heading": heading,
        "instruction": " ".join(sentence_text(s.text) for s in used),
        "path": path,
        "authors": [s.author for s in used],
        "programs": [s.rcl for s in used],
        "sentences": [s.text for s in used],
    }


def build_short(rng: random.Random, maps: dict[str, Map], corpus: list[Sentence]) -> list[dict]:
    cases: list[dict] = []
    seen: set[tuple] = set()
    hopeless: set[tuple[str, str]] = set()
    order: list[Sentence] = []
    for i in range(N_SHORT):
        map_name = MAPS[i % len(MAPS)]
        world = maps[map_name]
        nodes = sorted(world.nodes)
        while True:
            if not order:
                order = corpus[:]
                rng.shuffle(order)
            sentence = order.pop()
            if (map_name, sentence.text) in hopeless:
                continue
            found = None
            for _ in range(40):
                start, heading = rng.choice(nodes), rng.choice(HEADINGS)
                key = (map_name, start, heading, sentence.text)
                if key in seen:
                    continue
                result = run(sentence, world, start, heading)
                if result is not None:
                    found = (start, heading, result[0])
                    break
            if found:
                break
            hopeless.add((map_name, sentence.text))  # 40 random starts failed: do not try it here again
        start, heading, path = found
        seen.add((map_name, start, heading, sentence.text))
        cases.append(case(map_name, start, heading, [sentence], path))
    return cases


def build_long(rng: random.Random, maps: dict[str, Map], corpus: list[Sentence]) -> list[dict]:
    by_author: dict[str, list[Sentence]] = {}
    for s in corpus:
        by_author.setdefault(s.author, []).append(s)
    authors = sorted(by_author)
    cases: list[dict] = []
    for i in range(N_LONG):
        map_name = MAPS[i % len(MAPS)]
        world = maps[map_name]
        nodes = sorted(world.nodes)
        rooms = [n for n in nodes if world.nodes[n].type == "room"]
        author = authors[i % len(authors)]
        pool = by_author[author]
        want = rng.choice(LONG_LENGTHS)
        while True:
            start = rng.choice(rooms if rng.random() < 0.5 else nodes)
            heading = rng.choice(HEADINGS)
            used: list[Sentence] = []
            node, facing, path, total = start, heading, [start], 0
            while len(used) < want:
                candidates = [s for s in rng.sample(pool, len(pool)) if s not in used]
                for s in candidates[:60]:
                    result = run(s, world, node, facing)
                    if result is not None and total + result[2] <= DEFAULT_STEP_LIMIT:
                        seg, facing, steps = result
                        path += seg[1:] if seg[0] == path[-1] else seg
                        node, total = seg[-1], total + steps
                        used.append(s)
                        break
                else:
                    break
            if len(used) == want:
                # the whole instruction, run as one program on one robot, gives the same path
                whole = read_program("(do-sequentially " + " ".join(s.rcl for s in used) + ")")
                outcome = execute(whole, Robot(world, start, heading))
                if outcome.status == "success" and outcome.path == path:
                    break
        cases.append(case(map_name, start, heading, used, path))
    return cases


def write(path: Path, rows: list[dict]) -> None:
    with path.open("w", encoding="utf-8") as f:
        for row in rows:
            f.write(json.dumps(row, ensure_ascii=False) + "\n")


def build() -> tuple[list[dict], list[dict]]:
    """The short and the long cases, from the shipped corpus and maps and :data:`SEED`."""
    _RUNS.clear()
    rng = random.Random(SEED)
    corpus = [Sentence(json.loads(line)) for line in CORPUS.read_text(encoding="utf-8").splitlines() if line.strip()]
    maps = {name: load_map(HERE.parent / "maps" / f"{name}.yaml") for name in MAPS}
    short = build_short(rng, maps, corpus)
    return short, build_long(rng, maps, corpus)


def main(argv: list[str] | None = None) -> int:
    began = time.perf_counter()
    short, long = build()
    if "--check" in (sys.argv[1:] if argv is None else argv):
        same = all(
            [json.loads(line) for line in (HERE / name).read_text(encoding="utf-8").splitlines()] == built
            for name, built in (("short.jsonl", short), ("long.jsonl", long))
        )
        print("up to date" if same else "differs", file=sys.stderr)
        return 0 if same else 1
    write(HERE / "short.jsonl", short)
    write(HERE / "long.jsonl", long)
    used = {s for c in short + long for s in c["sentences"]}
    print(
        json.dumps(
            {
                "short": len(short),
                "long": len(long),
                "corpus_sentences_used": len(used),
                "corpus_sentences": sum(1 for line in CORPUS.read_text(encoding="utf-8").splitlines() if line.strip()),
                "seconds": round(time.perf_counter() - began, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
