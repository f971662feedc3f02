"""Following multi-sentence route directions, and the route cases they are evaluated on.

An instruction is split into sentences; each sentence has a ranked list of
readings (RCL programs from a parser). The readings run in order on the robot,
each sentence starting where the last one ended. With ``recover``, when a
sentence's best reading fails (a verify fails, no left turn exists ...), the
robot goes back to where that sentence began and tries the next-best reading,
and so on down the list, and back to earlier sentences when no reading of a
sentence runs (:func:`follow`); without it, the best reading is all there is, as in
the original system. A case succeeds when the visited path (consecutive
repeats collapsed) equals the case's path.

This module is the environment's side of an evaluation: it holds the map to
place the robot, but the programs still see only the robot's local view.
"""

from __future__ import annotations

import dataclasses
import json
import re
import typing
from pathlib import Path

from groundling.plugins.actuators.navigator.interpreter import DEFAULT_STEP_LIMIT, execute
from groundling.plugins.actuators.navigator.maps import Map, load_map
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import Expr

_SENTENCE_END = re.compile(r"(?<=[.!?;])\s+|\n+")


@dataclasses.dataclass
class RouteCase:
    """One route: where the robot starts, what it is told, where it should go."""

    map: Path
    start: str
    heading: str
    instruction: str
    path: list[str]
    authors: list[str] = dataclasses.field(default_factory=list)


def load_cases(path: str | Path) -> list[RouteCase]:
    """Route cases from JSONL; map paths are relative to the file. Errors name the line."""
    path = Path(path)
    cases = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror}") from None
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            cases.append(
                RouteCase(
                    (path.parent / data["map"]).resolve(),
                    data["start"],
                    data["heading"],
                    data["instruction"],
                    list(data["path"]),
                    list(data.get("authors", [])),
                )
            )
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{number}: not a route case ({type(exc).__name__}: {exc})") from None
    return cases


def split_sentences(text: str) -> list[str]:
    """Sentences of an instruction, without their final punctuation."""
    return [s.strip().rstrip(".!?;").strip() for s in _SENTENCE_END.split(text.strip()) if s.strip().rstrip(".!?;").strip()]


@dataclasses.dataclass
class Followed:
    path: list[str]
    heading: str
    succeeded: bool  # every sentence ran a reading to success
    fallbacks: int  # sentences rescued by a lower-ranked reading


def follow(
    world: Map,
    start: str,
    heading: str,
    readings: typing.Sequence[typing.Sequence[Expr]],
    *,
    recover: bool = True,
    step_limit: int = DEFAULT_STEP_LIMIT,
    budget: int = 200,
) -> Followed:
    """Run each sentence's readings in turn from where the previous sentence left the robot.

    Without ``recover`` each sentence runs its best reading, failing or not.
    With it, the readings are searched depth first in rank order: when every
    reading of a sentence fails, the robot goes back to where the previous
    sentence began and tries that sentence's next reading — a misread sentence
    often shows only later, when the robot is somewhere the next sentence makes
    no sense. At most ``budget`` programs are run; if no combination runs to the
    end, the greedy result (each sentence's first reading that succeeds, else
    its best) is returned.
    """
    greedy = _follow_greedy(world, start, heading, readings, recover, step_limit)
    if not recover or greedy.succeeded:
        return greedy
    runs = [0]

    def search(k: int, node: str, facing: str) -> tuple[list[list[str]], str, int] | None:
        if k == len(readings):
            return [], facing, 0
        for rank, program in enumerate(readings[k]):
            if runs[0] >= budget:
                return None
            runs[0] += 1
            outcome = execute(program, Robot(world, node, facing), step_limit)
            if outcome.status != "success":
                continue
            rest = search(k + 1, outcome.path[-1], outcome.heading)
            if rest is not None:
                paths, final, fallbacks = rest
                return [outcome.path[1:], *paths], final, fallbacks + (rank > 0)
        return None

    found = search(0, start, heading)
    if found is None:
        return greedy
    paths, final, fallbacks = found
    return Followed([start, *[n for p in paths for n in p]], final, True, fallbacks)


def _follow_greedy(world: Map, start: str, heading: str, readings: typing.Sequence[typing.Sequence[Expr]], recover: bool, step_limit: int) -> Followed:
    path, node, facing = [start], start, heading
    all_ok, fallbacks = True, 0
    for sentence in readings:
        candidates = list(sentence) if recover else list(sentence[:1])
        chosen = None
        for rank, program in enumerate(candidates):
            outcome = execute(program, Robot(world, node, facing), step_limit)
            if outcome.status == "success":
                chosen, fallbacks = outcome, fallbacks + (rank > 0)
                break
            if rank == 0:
                first = outcome
        if chosen is None:
            all_ok = False
            if not candidates:
                continue  # no reading at all: the robot stays where it is
            chosen = first
        path.extend(chosen.path[1:])
        node, facing = chosen.path[-1], chosen.heading
    return Followed(path, facing, all_ok, fallbacks)


def collapse(path: typing.Sequence[str]) -> list[str]:
    """Consecutive repeats collapsed."""
    out: list[str] = []
    for node in path:
        if not out or out[-1] != node:
            out.append(node)
    return out


def maps_of(cases: typing.Iterable[RouteCase]) -> dict[Path, Map]:
    """Each map the cases use, loaded once."""
    return {p: load_map(p) for p in sorted({c.map for c in cases})}
