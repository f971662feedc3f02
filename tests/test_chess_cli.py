"""`groundling chess perceive` / `eval-occupancy` as a user runs them (each starts its own simulated arm)."""

from __future__ import annotations

import json

import pytest
from conftest import run_cli

OPENING = "rnbqkbnr/pppp1ppp/8/4p3/4P3/5N2/PPPP1PPP/RNBQKB1R b KQkq - 1 2"


@pytest.mark.slow
def test_perceive_a_position_from_the_shoulder_camera():
    result = run_cli("chess", "perceive", "--set", "staunton", "--fen", OPENING, "--json", timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["status"] == "ok" and report["occupancy_accuracy"] == 1.0 and report["color_accuracy"] == 1.0
    assert report["fen"] == "pppppppp/pppp1ppp/8/4p3/4P3/5P2/PPPP1PPP/PPPPPP1P"  # colours only: types need the palm camera


@pytest.mark.parametrize(
    "args, reason",
    [
        (["--set", "staunton", "--fen", "not a fen"], "--fen: not a FEN position"),
        (["--set", "no-such-set", "--fen", OPENING], "no-such-set"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, reason):
    result = run_cli("chess", "perceive", *args)
    assert result.returncode == 2 and reason in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_eval_occupancy_refuses_zero_positions():
    result = run_cli("chess", "eval-occupancy", "--positions", "0")
    assert result.returncode == 2 and "--positions" in result.stderr
