"""The learned RCL parser: ordinals, lexical induction, training, n-best parsing, saving and loading.

A tiny corpus written to docs/formats.md's annotation conventions is learned once per
module; the held-out sentences use a number never seen in training ("fourth"),
a misspelling and an unknown filler word.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from sklearn.base import clone

from groundling.models import read_model, write_model
from groundling.plugins.parsers.rcl import meaning as M
from groundling.plugins.parsers.rcl.language import Expr, check, equal, read_program, to_text
from groundling.plugins.parsers.rcl.lexicon import induce
from groundling.plugins.parsers.rcl.model import RclParser
from groundling.plugins.parsers.rcl.ordinals import PLACEHOLDER, tokenize

TL, TR = "(turn-left)", "(turn-right)"
END = "(do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc))"
EXIT = "(take-uniq-exit)"
CORNER = "(turn-uniq-corner)"
STOP4 = "(do-until (junction4 current-loc) (move-to forward-loc))"


def seq(*clauses: str) -> str:
    return "(do-sequentially " + " ".join(clauses) + ")"


def junction(n: int) -> str:
    return f"(do-n-times {n} (do-sequentially (move-to forward-loc) (do-until (junction current-loc) (move-to forward-loc))))"


def nth(n: int, side: str) -> str:
    return seq(f"(do-n-times {n} (do-sequentially (move-to forward-loc) (do-until (exists {side}-loc) (move-to forward-loc))))", TL if side == "left" else TR)


def steps(n: int) -> str:
    return f"(do-n-times {n} (move-to forward-loc))"


def room(side: str) -> str:
    return seq(f"(do-until (room {side}-loc) (move-to forward-loc))", f"(move-to {side}-loc)")


PAIRS = [
    ("turn left", TL),
    ("turn right", TR),
    ("take a left", TL),
    ("take a right", TR),
    ("go left", TL),
    ("go right", TR),
    ("go to the end of the hall", END),
    ("walk to the end of the hall", END),
    ("go left to the end of the hall", seq(TL, END)),
    ("turn right and go to the end of the hall", seq(TR, END)),
    ("take the second left", nth(2, "left")),
    ("take the third right", nth(3, "right")),
    ("take the second right", nth(2, "right")),
    ("take the third left", nth(3, "left")),
    ("go to the second junction", junction(2)),
    ("go to the third junction and take a right", seq(junction(3), TR)),
    ("go to the second junction and turn left", seq(junction(2), TL)),
    ("leave the room", EXIT),
    ("exit the room", EXIT),
    ("exit the room and turn left", seq(EXIT, TL)),
    ("leave the room then take the second right", seq(EXIT, nth(2, "right"))),
    ("go forward two steps", steps(2)),
    ("go forward three steps", steps(3)),
    ("go into the room on your right", room("right")),
    ("go into the room on your left", room("left")),
    ("follow the hall around the corner", CORNER),
    ("follow the hallway around the corner and turn right", seq(CORNER, TR)),
    ("stop at the four-way intersection", STOP4),
    ("go to the end of the hall and turn left", seq(END, TL)),
    ("turn left then go forward two steps", seq(TL, steps(2))),
]


def xy(pairs: list[tuple[str, str]]) -> tuple[list[str], list[str]]:
    """(sentence, program) pairs as scikit-learn's X and y."""
    return [text for text, _ in pairs], [rcl for _, rcl in pairs]


def rewrite(path, header=None, arrays=None) -> None:
    """Write the model file at ``path`` again with its header and arrays passed through the given functions."""
    h, a = read_model(path)
    write_model(path, header(h) if header else h, arrays(a) if arrays else a)


@pytest.fixture(scope="module")
def parser() -> RclParser:
    return RclParser(beam=12, epochs=4, seed=0).fit(*xy(PAIRS))


def best(parser: RclParser, text: str) -> Expr | None:
    out = parser.parse(text, nbest=1)
    return out[0][0] if out else None


# -- tokenisation ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "word, value", [("3", 3), ("3rd", 3), ("third", 3), ("three", 3), ("thrice", 3), ("fourth", 4), ("4th", 4), ("second", 2), ("2nd", 2), ("once", 1)]
)
def test_numbers_and_ordinals_become_one_placeholder_with_their_value(word, value):
    assert tokenize(f"Take the {word} left.") == (["take", "the", PLACEHOLDER, "left"], [None, None, value, None])


def test_tokenisation_lowercases_drops_punctuation_and_keeps_hyphenated_words():
    assert tokenize("Stop at the Four-Way intersection!")[0] == ["stop", "at", "the", "four-way", "intersection"]
    assert tokenize("  ,;!  ") == ([], [])


# -- meanings and splits --------------------------------------------------------------


def test_meanings_print_and_read_back_and_apply_recomposes_the_program():
    program = M.from_expr(read_program(nth(3, "left")))
    pieces = M.pieces(program)
    assert ((), program) in pieces
    for piece in pieces:
        assert M.read(M.to_text(piece)) == piece
        assert M.fits(piece, program)
    function = next(p for p in pieces if p[0] == ("n",) and M.constants(p[1]) >= {"turn-left", "do-n-times"})
    assert M.apply(function, ("int", 3)) == ((), program)


def test_sequence_and_application_flatten_do_sequentially():
    clause = M.from_expr(read_program(seq(TL, END)))
    joined = M.sequence(clause, ("turn-right",))
    assert M.to_expr(joined) == read_program(seq(TL, END, TR))


def test_induced_lexicon_pairs_the_number_placeholder_with_the_number():
    examples = [(*tokenize(text), M.from_expr(read_program(rcl))) for text, rcl in PAIRS]
    lexicon = induce(examples)
    assert ((PLACEHOLDER,), ((), M.NUM)) in lexicon
    assert ((("left",), ((), ("turn-left",)))) in lexicon


# -- learning and parsing -------------------------------------------------------------


def test_the_training_sentences_are_learned(parser):
    wrong = [text for text, rcl in PAIRS if not (best(parser, text) and equal(best(parser, text), read_program(rcl)))]
    assert len(wrong) <= 3, wrong


@pytest.mark.parametrize(
    "text, rcl",
    [
        ("take the fourth left", nth(4, "left")),  # an ordinal never seen in training
        ("take the 4th right", nth(4, "right")),
        ("go forward five steps", steps(5)),
        ("go to the fourth junction and turn right", seq(junction(4), TR)),
        ("tunr left", TL),  # a misspelling: substituted by spelling
        ("take the fourth left please", nth(4, "left")),  # an unknown word: skipped
    ],
)
def test_held_out_sentences_parse_to_the_right_program(parser, text, rcl):
    assert equal(best(parser, text), read_program(rcl))


def test_nbest_is_sorted_type_checked_and_probabilities_are_a_distribution(parser):
    out = parser.parse("exit the room and go to the end of the hall", nbest=5)
    assert 1 < len(out) <= 5
    probabilities = [p for _, p in out]
    assert probabilities == sorted(probabilities, reverse=True)
    assert all(0.0 < p <= 1.0 for p in probabilities)
    assert sum(probabilities) <= 1.0 + 1e-9
    for program, _ in out:
        assert isinstance(program, Expr) and check(program) == "t" and equal(program, program)
    assert len({str(program) for program, _ in out}) == len(out)


@pytest.mark.parametrize("text", ["", "   ", "?!", "le chat est noir", "日本語の文"])
def test_empty_or_foreign_text_gives_no_parse(parser, text):
    assert parser.parse(text) == []


def test_training_is_deterministic():
    a = RclParser(beam=8, epochs=1, seed=3).fit(*xy(PAIRS[:12]))
    b = RclParser(beam=8, epochs=1, seed=3).fit(*xy(PAIRS[:12]))
    assert a.features_ == b.features_ and np.array_equal(a.weights_, b.weights_)


def test_parameters_live_in_init_and_learned_state_has_trailing_underscores(parser):
    assert parser.get_params()["beam"] == 12
    assert not hasattr(RclParser(), "weights_")
    with pytest.raises(ValueError, match="not fitted"):
        RclParser().parse("turn left")
    assert len(parser.weights_) == len(parser.features_) and parser.lexicon_
    copy = clone(parser)  # scikit-learn's contract: the parameters, none of the learned state
    assert copy.get_params() == parser.get_params() and not hasattr(copy, "weights_")
    assert copy.set_params(beam=3) is copy and copy.beam == 3


def test_predict_and_score_mean_what_scikit_learn_means(parser):
    X, y = xy(PAIRS[:6])
    assert parser.predict(X + ["le chat est noir"]) == [to_text(read_program(r)) for r in y] + [None]
    assert parser.score(X, y) == 1.0 and parser.score(["le chat est noir"], ["(turn-left)"]) == 0.0


def test_progress_is_reported_fit_steps_times():
    class Count:
        n = 0

        def advance(self, n: int = 1, note: str = "") -> None:
            Count.n += n

    model = RclParser(beam=8, epochs=2, seed=0)
    model.fit(*xy(PAIRS[:10]), progress=Count())
    assert Count.n == model.fit_steps(10) == 20


def test_bad_training_rcl_is_refused():
    with pytest.raises(ValueError):
        RclParser().fit(["turn left"], ["(turn-left forward-loc)"])


# -- saving and loading ---------------------------------------------------------------


SENTENCES = ["take the fourth left", "exit the room and go to the end of the hall", "tunr left", "go forward five steps", "le chat est noir"]


def test_save_and_load_give_identical_parses(parser, tmp_path):
    parser.save(tmp_path / "model.npz")
    assert os.listdir(tmp_path) == ["model.npz"]
    header, arrays = read_model(tmp_path / "model.npz")
    assert header["format"] == "groundling-rcl-pccg" and header["version"] == 2
    assert header["params"] == parser.get_params() and set(arrays) == {"weights"} and arrays["weights"].dtype == np.float64
    assert all(isinstance(e["words"], str) and isinstance(e["meaning"], str) for e in header["state"]["lexicon"])
    loaded = RclParser.load(tmp_path / "model.npz")
    for text in SENTENCES:
        a, b = parser.parse(text, nbest=5), loaded.parse(text, nbest=5)
        assert [str(e) for e, _ in a] == [str(e) for e, _ in b]
        assert all(math.isclose(p, q, rel_tol=1e-12) for (_, p), (_, q) in zip(a, b))


def _lexicon_damaged(header: dict) -> dict:
    header["state"]["lexicon"][0]["meaning"] = "(fly-to moon)"
    return header


DAMAGE = {
    "format": lambda path: rewrite(path, header=lambda h: {**h, "format": "something-else"}),
    "version": lambda path: rewrite(path, header=lambda h: {**h, "version": 99}),
    "params": lambda path: rewrite(path, header=lambda h: {**h, "params": {**h["params"], "colour": 1}}),
    "lexicon": lambda path: rewrite(path, header=_lexicon_damaged),
    "weights": lambda path: rewrite(path, arrays=lambda a: {"weights": np.zeros(3)}),
    "npz": lambda path: path.write_bytes(b"garbage"),
    "missing": lambda path: path.unlink(),
    "folder": lambda path: (path.unlink(), path.mkdir()),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_corrupt_or_incompatible_model_is_refused_in_one_line(parser, tmp_path, damage):
    path = tmp_path / "model.npz"
    parser.save(path)
    DAMAGE[damage](path)
    with pytest.raises(ValueError) as error:
        RclParser.load(path)
    assert "\n" not in str(error.value) and str(error.value).startswith(f"cannot load RCL parser model from {path}: ")
