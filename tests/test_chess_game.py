"""Whole moves of the chess game in simulation: the tree, the arm, the camera, the simulated person (slow)."""

from __future__ import annotations

import pytest

from groundling.plugins.actuators.chessplay.evaluation.matches import MatchSettings, pgn_is_legal, run_match

pytestmark = pytest.mark.slow


def test_selfplay_moves_the_pieces_and_sees_them_moved():
    report = run_match(MatchSettings(max_plies=2, engine="builtin", seed=3))  # the built-in engine opens e3 e5 here
    assert report["games"][0]["status"] == "success", report["games"]
    # physics is not bit-for-bit repeatable across runs (the arm streams on the wall clock): a grasp may
    # need a person now and then, so what must hold is that every transfer is accounted for and none
    # went wrong unnoticed
    assert report["manipulations"] >= 2 and report["successes"] + report["interventions"] == report["manipulations"]
    assert report["successes"] >= 1 and report["failures"] == 0 and report["pgn_legal"]
    assert report["pgn"][0].count(".") >= 1 and report["sim_seconds_per_move"] > 0


def test_a_knight_set_down_stays_standing():
    report = run_match(MatchSettings(max_plies=1, engine="builtin", seed=0))  # the built-in engine opens Nf3 here
    assert report["games"][0]["status"] == "success" and report["failures"] == 0 and report["interventions"] == 0


def test_an_illegal_move_by_the_person_is_caught_and_put_back():
    report = run_match(MatchSettings(opponent="simhuman", max_plies=2, engine="builtin", illegal_first=1, seed=2))
    assert report["games"][0]["status"] == "success", report["games"]
    assert report["illegal_made"] == 1 and report["illegal_caught"] == 1
    assert report["games"][0]["plies"] == 2 and report["pgn_legal"]


def test_pgn_legality_check_refuses_an_illegal_game():
    assert pgn_is_legal("1. e4 e5 2. Nf3 *")
    assert not pgn_is_legal("1. e4 e5 2. Ke3 *")
