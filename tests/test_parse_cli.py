"""`groundling parse`, `train parser` and `eval parser` as a user meets them (small data, so fast)."""

from __future__ import annotations

import json

import pytest
from conftest import run_cli

TINY = [
    ("turn left", "(turn-left)"),
    ("turn right", "(turn-right)"),
    ("take a left", "(turn-left)"),
    ("take a right", "(turn-right)"),
    ("go forward two steps", "(do-n-times 2 (move-to forward-loc))"),
    ("go forward three steps", "(do-n-times 3 (move-to forward-loc))"),
    ("leave the room", "(take-uniq-exit)"),
    ("exit the room", "(take-uniq-exit)"),
    ("turn left and leave the room", "(do-sequentially (turn-left) (take-uniq-exit))"),
    ("leave the room and turn right", "(do-sequentially (take-uniq-exit) (turn-right))"),
]


def _corpus(tmp_path, pairs=TINY):
    path = tmp_path / "tiny.jsonl"
    path.write_text("".join(json.dumps({"text": t, "rcl": r, "author": f"a{i % 2}"}) + "\n" for i, (t, r) in enumerate(pairs)))
    return path


def test_parse_with_the_shipped_model():
    result = run_cli("parse", "take the third right", "--json", "--nbest", "3")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert set(report) == {"rcl", "probability", "nbest"} and 1 <= len(report["nbest"]) <= 3
    probabilities = [r["probability"] for r in report["nbest"]]
    assert probabilities == sorted(probabilities, reverse=True) and report["rcl"] == report["nbest"][0]["rcl"]


def test_no_parse_is_exit_1_and_never_a_crash():
    for text in ("", "¿dónde está la biblioteca?"):
        result = run_cli("parse", text, "--json")
        assert result.returncode in (0, 1), result.stderr
        report = json.loads(result.stdout.splitlines()[-1])
        if result.returncode == 1:
            partial = report.pop("partial")
            assert report == {"rcl": None, "probability": 0.0, "nbest": []}
            assert partial is None or set(partial) == {"rcl", "probability"}
            assert "no parse" in result.stderr and ("closest partial parse" in result.stderr or "nothing in it was understood" in result.stderr)


def test_train_then_parse_and_evaluate_with_that_model(tmp_path):
    corpus = _corpus(tmp_path)
    model = tmp_path / "model.npz"
    trained = run_cli("train", "parser", "--data", str(corpus), "--out", str(model))
    assert trained.returncode == 0, trained.stderr
    parsed = run_cli("parse", "turn left", "--model", str(model), "--json")
    assert json.loads(parsed.stdout.splitlines()[-1])["rcl"] == "(turn-left)"
    scored = run_cli("eval", "parser", "--data", str(corpus), "--model", str(model), "--json")
    report = json.loads(scored.stdout.splitlines()[-1])
    assert report["n"] == len(TINY) and 0.0 <= report["precision"] <= 1.0 and report["f1"] > 0.5  # seen data


@pytest.mark.parametrize("learner", ["segmental", "ccg"])
def test_cross_validation_on_a_tiny_corpus(tmp_path, learner):
    result = run_cli("eval", "parser", "--data", str(_corpus(tmp_path)), "--cv", "2", "--learner", learner, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["n"] == len(TINY) and len(report["folds"]) == 2 and report["learner"] == learner


def test_a_partial_parse_is_shown_when_there_is_no_parse(tmp_path):
    model = tmp_path / "model.npz"
    assert run_cli("train", "parser", "--data", str(_corpus(tmp_path)), "--out", str(model)).returncode == 0
    result = run_cli("parse", "", "--model", str(model))
    assert result.returncode == 1 and "nothing in it was understood" in result.stderr


@pytest.mark.parametrize("damage", ["garbage", "folder"])
def test_a_corrupt_model_is_refused_in_one_line(tmp_path, damage):
    bad = tmp_path / "bad.npz"
    if damage == "folder":  # a model folder of an older groundling
        bad.mkdir()
        (bad / "model.json").write_text("{}")
    else:
        bad.write_bytes(b"PK not a zip")
    result = run_cli("parse", "turn left", "--model", str(bad))
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("groundling: error:")
    assert f"cannot load RCL parser model from {bad}" in result.stderr


def test_a_bad_corpus_line_is_named(tmp_path):
    corpus = tmp_path / "bad.jsonl"
    corpus.write_text('{"text": "turn left", "rcl": "(turn-left)"}\n{"text": "oops", "rcl": "(turn-lef)"}\n')
    result = run_cli("eval", "parser", "--data", str(corpus), "--cv", "2")
    assert result.returncode == 2 and f"{corpus}:2:" in result.stderr
