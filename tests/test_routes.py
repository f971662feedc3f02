"""Following multi-sentence directions: next-best readings, going back to an earlier sentence, and eval routes on cases without authors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundling.plugins.actuators.navigator.interpreter import execute
from groundling.plugins.actuators.navigator.maps import load_map
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.actuators.navigator.routes import follow, split_sentences
from groundling.plugins.parsers.rcl.language import read_program
from groundling.resources import shipped_data_dir

EXIT = read_program("(take-uniq-exit)")
STAY = read_program("(verify (room current-loc))")
LEFT = read_program("(turn-left)")


def world():
    return load_map(shipped_data_dir() / "maps" / "cs_building.yaml")


def test_a_failing_best_reading_falls_back_to_the_next_best():
    w = world()
    # facing the wall of a room "(turn-left)" cannot run; the second reading can
    plain = follow(w, "r201", "N", [[LEFT, EXIT]], recover=False)
    rescued = follow(w, "r201", "N", [[LEFT, EXIT]], recover=True)
    assert not plain.succeeded and rescued.succeeded and rescued.fallbacks == 1
    assert rescued.path[0] == "r201" and len(rescued.path) == 2


def test_a_misreading_that_shows_only_in_the_next_sentence_is_undone():
    w = world()
    # reading 1 of the first sentence leaves the room, after which the second sentence ("leave the room")
    # cannot run: the robot goes back and takes the first sentence's second reading
    readings = [[EXIT, STAY], [EXIT]]
    greedy = follow(w, "r201", "N", readings, recover=True, budget=1)
    searched = follow(w, "r201", "N", readings, recover=True)
    assert not greedy.succeeded
    assert searched.succeeded and searched.fallbacks == 1 and len(searched.path) == 2


def test_sentences_split_on_final_punctuation():
    assert split_sentences("Turn left. Then go to the end; stop!") == ["Turn left", "Then go to the end", "stop"]


# -- groundling eval routes on cases that name no authors -----------------------------------


def _case_file(tmp_path, rows: list[dict]) -> Path:
    path = tmp_path / "cases.jsonl"
    path.write_text("".join(json.dumps(row) + "\n" for row in rows), encoding="utf-8")
    return path


def _case(text: str, rcl: str, start: str = "r201", heading: str = "S") -> dict:
    """A case on the shipped cs_building map whose path is the gold program's, and no authors."""
    outcome = execute(read_program(rcl), Robot(world(), start, heading))
    maps = shipped_data_dir() / "maps" / "cs_building.yaml"
    return {"map": str(maps), "start": start, "heading": heading, "instruction": text.rstrip(".") + ".", "path": outcome.path}


def _evaluate(path: Path) -> dict:
    from groundling.plugins.parsers.rcl.evaluation.routes import evaluate_routes

    return evaluate_routes([path], model=None, folds=3, nbest=5, seed=0, corpus=shipped_data_dir() / "corpus" / "directions.jsonl")


def test_cases_without_authors_are_followed_with_the_default_model_when_it_never_saw_them(tmp_path):
    # validation.jsonl holds none of the training corpus's sentences (tests/test_corpus.py)
    rows = [json.loads(line) for line in (shipped_data_dir() / "corpus" / "validation.jsonl").read_text(encoding="utf-8").splitlines()]
    chosen = [r for r in rows if r["rcl"] == "(take-uniq-exit)" or r["rcl"].startswith("(do-sequentially (take-uniq-exit) (turn-")][:3]
    assert chosen
    result = _evaluate(_case_file(tmp_path, [_case(r["text"], r["rcl"]) for r in chosen]))
    assert result["n"] == len(chosen) and result["protocol"] == "default_model" and result["held_out"] is True
    assert result["held_out_authors"] is False and 0.0 <= result["success"] <= 1.0 and result["cases"]["n"] == len(chosen)


def test_cases_without_authors_that_the_default_model_was_trained_on_are_refused_in_one_line(tmp_path):
    trained = json.loads((shipped_data_dir() / "corpus" / "directions.jsonl").read_text(encoding="utf-8").splitlines()[0])
    novel = json.loads((shipped_data_dir() / "corpus" / "validation.jsonl").read_text(encoding="utf-8").splitlines()[0])
    path = _case_file(tmp_path, [_case(novel["text"], novel["rcl"]), _case(trained["text"], trained["rcl"])])
    with pytest.raises(ValueError, match="are in the default model's training corpus") as caught:
        _evaluate(path)
    assert "\n" not in str(caught.value) and str(caught.value).startswith("1 of the 2 sentences")


def test_the_command_refuses_mixing_cases_with_and_without_authors(tmp_path):
    import subprocess
    import sys

    with_authors = {**_case("leave the room.", "(take-uniq-exit)"), "authors": ["terse"]}
    path = _case_file(tmp_path, [with_authors, _case("leave the room.", "(take-uniq-exit)")])
    result = subprocess.run(
        [sys.executable, "-m", "groundling.cli.main", "eval", "routes", "--data", str(path), "--json"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and "1 of the 2 route cases name no authors" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
