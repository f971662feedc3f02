"""Following multi-sentence directions: next-best readings, and going back to an earlier sentence."""

from __future__ import annotations

from groundling.plugins.actuators.navigator.maps import load_map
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
