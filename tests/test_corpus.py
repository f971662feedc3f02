"""The parser corpus (data/corpus/directions.jsonl), its validation split, the route cases (data/routes/*.jsonl), and that each regenerates.

The corpus: well-formed canonical RCL, enough pairs and authors, the variety of non-expert
directions. The route cases: every stored program replays, through the direct interpreter,
to exactly the stored path (see docs/formats.md "Data formats").
"""

from __future__ import annotations

import collections
import functools
import json
import re
import typing
from pathlib import Path

import pytest

from groundling.plugins.actuators.navigator.interpreter import execute
from groundling.plugins.actuators.navigator.maps import load_map
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import read_program, to_text

DATA = Path(__file__).resolve().parents[1] / "data"
CORPUS = DATA / "corpus" / "directions.jsonl"
ROUTES = DATA / "routes"


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


@functools.cache
def corpus() -> list[dict]:
    return lines(CORPUS)


@functools.cache
def routes(name: str) -> list[dict]:
    return lines(ROUTES / f"{name}.jsonl")


@functools.cache
def world(path: str) -> typing.Any:  # a Map
    return load_map((ROUTES / path).resolve())


# -- corpus ---------------------------------------------------------------------------------


def test_every_pair_has_text_rcl_and_author() -> None:
    for row in corpus():
        assert isinstance(row.get("text"), str) and row["text"].strip(), row
        assert isinstance(row.get("rcl"), str), row
        assert isinstance(row.get("author"), str) and row["author"], row


def test_every_program_reads_and_is_canonical_text() -> None:
    for row in corpus():
        assert to_text(read_program(row["rcl"])) == row["rcl"], row["text"]


def test_clauses_make_the_program() -> None:
    for row in corpus():
        clauses = row["clauses"]
        joined = clauses[0] if len(clauses) == 1 else "(do-sequentially " + " ".join(clauses) + ")"
        assert to_text(read_program(joined)) == row["rcl"], row["text"]


def test_one_text_one_program() -> None:
    programs: dict[str, set[str]] = collections.defaultdict(set)
    for row in corpus():
        programs[" ".join(row["text"].lower().split())].add(row["rcl"])
    assert all(len(p) == 1 for p in programs.values())


def test_a_text_is_one_sentence() -> None:
    # route instructions are sentences joined by ". ", so a text may end in a period but holds none
    # of . ! ? ; followed by a space (where a sentence splitter would cut it)
    for row in corpus():
        assert not re.search(r"[.!?;]\s", row["text"].strip()), row["text"]


def test_size_and_authors() -> None:
    rows = corpus()
    assert len(rows) >= 400
    by_author = collections.Counter(row["author"] for row in rows)
    assert len(by_author) >= 8, by_author
    assert min(by_author.values()) >= 30, by_author


def test_numbers_one_to_five_appear() -> None:
    programs = " ".join(row["rcl"] for row in corpus())
    texts = " ".join(row["text"].lower() for row in corpus())
    for n, (word, ordinal, short) in enumerate(
        [("one", "first", "1st"), ("two", "second", "2nd"), ("three", "third", "3rd"), ("four", "fourth", "4th"), ("five", "fifth", "5th")], start=1
    ):
        assert f"(do-n-times {n} " in programs
        assert re.search(rf"\b{word}\b", texts) and re.search(rf"\b{ordinal}\b", texts), n
        assert short in texts and re.search(rf"\b{n}\b", texts), n


@pytest.mark.parametrize(
    "words",
    [
        ["until"],
        ["past"],
        ["end of the hall"],
        ["left"],
        ["right"],
        ["room"],
        ["junction", "intersection"],
        ["corner"],
        ["leave", "exit"],
        ["and then"],
    ],
)
def test_variety_keywords_appear(words: list[str]) -> None:
    texts = [row["text"].lower() for row in corpus()]
    assert sum(any(w in t for w in words) for t in texts) >= 10, words


def test_every_term_of_the_conventions_is_used() -> None:
    programs = " ".join(row["rcl"] for row in corpus())
    for term in [
        "turn-left",
        "turn-right",
        "take-uniq-exit",
        "turn-uniq-corner",
        "do-until",
        "do-n-times",
        "junction4 current-loc",
        "junction3 current-loc",
        "room right-loc",
        "room left-loc",
        "hall left-loc",
        "hall right-loc",
        "room forward-loc",
        "exists left-loc",
        "exists right-loc",
    ]:
        assert term in programs, term


def test_long_sentences_and_misspellings() -> None:
    rows = corpus()
    assert sum(len(row["text"].split()) >= 25 for row in rows) >= 20
    texts = " ".join(row["text"].lower() for row in rows)
    assert all(typo in texts for typo in ("hte", "rigth"))


# -- route cases ----------------------------------------------------------------------------


def replay(case: dict) -> tuple[bool, list[str]]:
    world_map = world(case["map"])
    node, heading, path = case["start"], case["heading"], [case["start"]]
    for program in case["programs"]:
        outcome = execute(read_program(program), Robot(world_map, node, heading))
        if outcome.status != "success":
            return False, path
        path += outcome.path[1:]
        node, heading = outcome.path[-1], outcome.heading
    return True, path


@pytest.mark.parametrize("name, count", [("short", 1000), ("long", 200)])
def test_route_cases_replay(name: str, count: int) -> None:
    cases = routes(name)
    assert len(cases) == count
    for case in cases:
        assert case["map"].startswith("../maps/") and (ROUTES / case["map"]).is_file()
        assert set(case) >= {"map", "start", "heading", "instruction", "path", "authors", "programs"}
        assert len(case["authors"]) == len(case["programs"]) == len(case["sentences"])
        ok, path = replay(case)
        assert ok and path == case["path"], case["instruction"]
        assert len(path) >= 3


def test_route_sentences_come_from_the_corpus() -> None:
    pairs = {(row["text"], row["rcl"], row["author"]) for row in corpus()}
    for case in routes("short") + routes("long"):
        for triple in zip(case["sentences"], case["programs"], case["authors"]):
            assert triple in pairs, triple
        assert case["instruction"].endswith(".")
        sentences = [s for s in re.split(r"(?<=[.!?;])\s+", case["instruction"].strip()) if s]
        assert len(sentences) == len(case["programs"]), case["instruction"]
        assert all(s.endswith(".") for s in sentences)


def test_short_cases_have_one_sentence_and_long_ones_four_to_six() -> None:
    assert all(len(case["programs"]) == 1 for case in routes("short"))
    lengths = collections.Counter(len(case["programs"]) for case in routes("long"))
    assert set(lengths) <= {4, 5, 6} and lengths[5] >= 100, lengths


def test_route_cases_cover_the_four_maps_and_all_authors() -> None:
    authors = {row["author"] for row in corpus()}
    for name in ("short", "long"):
        cases = routes(name)
        assert len({case["map"] for case in cases}) == 4
        assert {a for case in cases for a in case["authors"]} == authors


# -- data honesty: every generated corpus regenerates to the shipped file ---------------------


def _builder(path: Path) -> typing.Any:  # the builder module
    """A data/ builder script as a module (data/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"_builder_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_corpus_and_its_validation_split_regenerate_to_the_shipped_files() -> None:
    build = _builder(DATA / "corpus" / "build_corpus.py")
    assert build.build() == corpus()
    validation = build.build_validation()
    assert validation == lines(DATA / "corpus" / "validation.jsonl")
    texts = {" ".join(row["text"].lower().split()) for row in corpus()}
    assert validation and not any(" ".join(row["text"].lower().split()) in texts for row in validation)
    assert {row["author"] for row in validation} == {row["author"] for row in corpus()}


@pytest.mark.slow
def test_the_route_cases_regenerate_to_the_shipped_files() -> None:
    short, long = _builder(ROUTES / "build_routes.py").build()
    assert short == routes("short") and long == routes("long")


def test_the_attribute_descriptions_and_their_validation_split_regenerate_to_the_shipped_files() -> None:
    from groundling.plugins.parsers.attributes.corpus import generate, validation_pairs

    shipped = lines(DATA / "tabletop" / "descriptions.jsonl")
    assert generate() == shipped
    validation = validation_pairs()
    assert validation == lines(DATA / "corpus" / "attributes_validation.jsonl")
    assert {row["split"] for row in validation} == {"validation"} and not {row["text"] for row in validation} & {row["text"] for row in shipped}
