"""The segmental RCL learner (the default): generalisation, n-best, partial parses, saving and loading.

Learned once per module from the tiny corpus of test_parser_learning (docs/formats.md's
annotation conventions); the held-out sentences use numbers never seen in
training ("fourth", "5"), a misspelling, unknown words and an unseen verb.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from test_parser_learning import END, PAIRS, TL, TR, junction, nth, rewrite, room, seq, steps, xy

from groundling.models import read_model
from groundling.plugins.parsers.rcl.language import Expr, check, equal, read_program, to_text
from groundling.plugins.parsers.rcl.learners import LEARNERS, learner, load
from groundling.plugins.parsers.rcl.segmental import SegmentalParser
from groundling.plugins.parsers.rcl.templates import Template, abstract, statements


@pytest.fixture(scope="module")
def parser() -> SegmentalParser:
    return SegmentalParser(seed=0).fit(*xy(PAIRS))


def best(parser: SegmentalParser, text: str) -> Expr | None:
    out = parser.parse(text, nbest=1)
    return out[0][0] if out else None


def test_templates_abstract_the_side_and_the_count_and_refill_them():
    run = statements(read_program(nth(3, "left")))
    template, side, count = abstract(run)
    assert (side, count) == ("left", 3) and template.has_side and template.has_count
    assert equal(read_program(seq(*template.fill("right", 5))), read_program(nth(5, "right")))
    assert Template.read(str(template)) == template
    assert abstract(statements(read_program(seq(TL, TR)))) is None  # two sides: two functions, not one


def test_the_training_sentences_are_learned(parser):
    wrong = [text for text, rcl in PAIRS if not equal(best(parser, text), read_program(rcl))]
    assert wrong == []


@pytest.mark.parametrize(
    "text, rcl",
    [
        ("take the fourth left", nth(4, "left")),  # an ordinal never seen in training
        ("take the 4th right", nth(4, "right")),
        ("go forward 5 steps", steps(5)),
        ("go to the fourth junction and turn right", seq(junction(4), TR)),
        ("tunr left", TL),  # a misspelling: substituted by spelling
        ("please take the fourth left", nth(4, "left")),  # an unknown word: skipped
        ("stroll to the end of the hall", END),  # an unseen verb
        ("exit the room, go into the room on your left", seq("(take-uniq-exit)", room("left"))),  # a new combination
    ],
)
def test_held_out_sentences_parse_to_the_right_program(parser, text, rcl):
    assert equal(best(parser, text), read_program(rcl))


def test_nbest_is_ordered_by_probability_and_type_checked(parser):
    out = parser.parse("exit the room and go to the end of the hall", nbest=5)
    assert 1 < len(out) <= 5
    probabilities = [p for _, p in out]
    assert probabilities == sorted(probabilities, reverse=True)
    assert all(0.0 < p <= 1.0 for p in probabilities) and sum(probabilities) <= 1.0 + 1e-9
    assert all(check(program) == "t" for program, _ in out)
    assert len({str(program) for program, _ in out}) == len(out)


@pytest.mark.parametrize("text", ["", "   ", "?!", "le chat est noir", "日本語の文"])
def test_empty_or_foreign_text_gives_no_parse(parser, text):
    assert parser.parse(text) == []


def test_no_parse_still_shows_the_closest_partial_reading(parser):
    assert parser.partial("") is None
    found = parser.partial("le chat est noir")
    assert found is None or (isinstance(found[0], Expr) and 0.0 <= found[1] < 0.5)


def test_training_is_deterministic_and_unfitted_use_is_refused():
    a = SegmentalParser(epochs=2, seed=3).fit(*xy(PAIRS[:12]))
    b = SegmentalParser(epochs=2, seed=3).fit(*xy(PAIRS[:12]))
    assert all(np.array_equal(a.weights_[k], b.weights_[k]) for k in a.weights_)
    with pytest.raises(ValueError, match="not fitted"):
        SegmentalParser().parse("turn left")
    with pytest.raises(ValueError):
        SegmentalParser().fit(["turn left"], ["(turn-left forward-loc)"])
    with pytest.raises(ValueError, match="2 sentences and 1 programs"):
        SegmentalParser().fit(["turn left", "turn right"], ["(turn-left)"])


SENTENCES = ["take the fourth left", "exit the room and go to the end of the hall", "tunr left", "go forward five steps", "le chat est noir"]


def test_save_and_load_give_identical_parses(parser, tmp_path):
    parser.save(tmp_path / "model.npz")
    assert os.listdir(tmp_path) == ["model.npz"]
    header, arrays = read_model(tmp_path / "model.npz")
    assert header["format"] == "groundling-rcl-segmental" and header["version"] == 2
    assert header["params"] == parser.get_params() and set(arrays) == set(parser.weights_)
    loaded = load(tmp_path / "model.npz")  # the learner is read from the file
    assert isinstance(loaded, SegmentalParser)
    for text in SENTENCES:
        a, b = parser.parse(text, nbest=5), loaded.parse(text, nbest=5)
        assert [str(e) for e, _ in a] == [str(e) for e, _ in b]
        assert all(math.isclose(p, q, rel_tol=1e-12) for (_, p), (_, q) in zip(a, b))


def test_predict_score_and_progress_follow_the_one_learner_api(parser):
    X, y = xy(PAIRS[:8])
    assert parser.predict(X) == [to_text(read_program(r)) for r in y]
    assert parser.score(X, y) == 1.0

    class Count:
        n = 0

        def advance(self, n: int = 1, note: str = "") -> None:
            Count.n += n

    model = SegmentalParser(epochs=2, seed=0)
    model.fit(*xy(PAIRS[:10]), progress=Count())
    assert Count.n == model.fit_steps(10) == 20


def _template_damaged(header: dict) -> dict:
    header["state"]["templates"][0] = "(fly-to moon)"
    return header


DAMAGE = {
    "format": lambda path: rewrite(path, header=lambda h: {**h, "format": "something-else"}),
    "version": lambda path: rewrite(path, header=lambda h: {**h, "version": 99}),
    "template": lambda path: rewrite(path, header=_template_damaged),
    "shape": lambda path: rewrite(path, arrays=lambda a: {**a, "word": a["word"][:-1]}),
    "npz": lambda path: path.write_bytes(b"garbage"),
    "missing": lambda path: path.unlink(),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_corrupt_or_incompatible_model_is_refused_in_one_line(parser, tmp_path, damage):
    path = tmp_path / "model.npz"
    parser.save(path)
    DAMAGE[damage](path)
    with pytest.raises(ValueError) as error:
        load(path)
    assert "\n" not in str(error.value) and "cannot load RCL parser model" in str(error.value)


def test_both_learners_are_available_by_name():
    assert set(LEARNERS) == {"segmental", "ccg"} and learner("segmental") is SegmentalParser
    with pytest.raises(ValueError, match="unknown learner"):
        learner("magic")
