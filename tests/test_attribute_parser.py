"""The attribute description parser: logical forms, the corpus, the learned parser and its plugin."""

from __future__ import annotations

import json
import random

import pytest

from groundling.plugins.parsers.attributes.corpus import HELD_OUT_COMBINATIONS, describe, generate
from groundling.plugins.parsers.attributes.logical_forms import Description, Group, lf_text, read_lf
from groundling.plugins.parsers.attributes.parser import AttributeParser, description_of, statements_of

RED_CUBE = Group.of(color="red", shape="cube")
BLUE_BALL = Group.of(color="blue", shape="ball")
GREEN = Group.of(color="green")


# -- logical forms -------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "lambda x. color(x, red) & shape(x, cube)",
        "lambda x. shape(x, ball)",
        "(lambda x. color(x, red) & shape(x, cube)) | (lambda x. color(x, blue) & shape(x, ball))",
        "all - (lambda x. color(x, green))",
        "all - ((lambda x. color(x, green)) | (lambda x. shape(x, ball)))",
        "all",
    ],
)
def test_logical_forms_read_and_print_back(text: str) -> None:
    assert lf_text(read_lf(text)) == text
    assert read_lf(lf_text(read_lf(text))) == read_lf(text)


def test_equal_meanings_are_equal_descriptions() -> None:
    a = read_lf("(lambda x. shape(x, cube) & color(x, red)) | (lambda x. color(x, blue) & shape(x, ball))")
    b = read_lf("(lambda x. color(x, blue) & shape(x, ball)) | (lambda x. color(x, red) & shape(x, cube))")
    assert a == b == Description((BLUE_BALL, RED_CUBE)) == Description((RED_CUBE, BLUE_BALL, RED_CUBE))
    assert hash(a) == hash(b)
    assert read_lf("all - (lambda x. color(x, green))") == Description((GREEN,), exclude=True)
    assert read_lf("all - (lambda x. color(x, green))") != Description((GREEN,))


@pytest.mark.parametrize(
    "text",
    [
        "",
        "lambda x. color(x, mauve)",
        "lambda x. size(x, big)",
        "lambda x. color(x, red) & color(x, blue)",
        "lambda x. color(x, red) extra",
        "(lambda x. color(x, red)",
        "all - (lambda x. color(x, red)) | (lambda x. shape(x, ball))",
        "all -",
    ],
)
def test_bad_logical_forms_are_one_line_value_errors(text: str) -> None:
    with pytest.raises(ValueError) as error:
        read_lf(text)
    assert "\n" not in str(error.value)


def test_statement_orders_read_back_to_the_description() -> None:
    d = Description((RED_CUBE, BLUE_BALL), exclude=True)
    orders = statements_of(d)
    assert len(orders) == len(set(orders)) == 2 * 2 * 2 * 2  # group order, literal orders, where "all but" goes
    assert {description_of(o) for o in orders} == {d}


# -- the corpus ----------------------------------------------------------------------


def test_the_corpus_is_seeded_sized_and_holds_out_phrasings_and_combinations() -> None:
    pairs = generate(600, seed=4)
    assert pairs == generate(600, seed=4)
    assert pairs != generate(600, seed=5)
    assert len(pairs) == 600 and len({p["text"] for p in pairs}) == 600
    train = [p for p in pairs if p["split"] == "train"]
    test = [p for p in pairs if p["split"] == "test"]
    assert len(test) > 100 and len(train) > 300
    for p in train:
        for g in read_lf(p["lf"]).groups:
            assert (g.get("color"), g.get("shape")) not in HELD_OUT_COMBINATIONS, p
    assert {p["text"] for p in train}.isdisjoint(p["text"] for p in test)


def test_the_shipped_corpus_has_at_least_500_readable_pairs() -> None:
    from groundling.resources import shipped_data_dir

    with open(shipped_data_dir() / "tabletop" / "descriptions.jsonl", encoding="utf-8") as f:
        rows = [json.loads(line) for line in f]
    assert len(rows) >= 500
    assert {r["split"] for r in rows} == {"train", "test"}
    for r in rows:
        read_lf(r["lf"])


def test_describe_phrases_any_target() -> None:
    rng = random.Random(0)
    text = describe(RED_CUBE, rng, split="train", plural=True)
    assert "red" in text
    text = describe(Description((GREEN,), exclude=True), rng)
    assert "green" in text
    with pytest.raises(ValueError):
        describe(RED_CUBE, rng, split="dev")


# -- the learned parser --------------------------------------------------------------


@pytest.fixture(scope="module")
def trained() -> tuple[AttributeParser, list[dict[str, str]]]:
    pairs = generate(700, seed=11)
    train = [(p["text"], p["lf"]) for p in pairs if p["split"] == "train"][:320]
    test = [p for p in pairs if p["split"] == "test"][:120]
    return AttributeParser(epochs=3).fit([text for text, _ in train], [lf for _, lf in train]), test


def test_held_out_sentences_are_parsed_at_a_measured_rate(trained) -> None:
    parser, test = trained
    correct = 0
    for p in test:
        found = parser.parse(p["text"], 1)
        correct += bool(found) and found[0][0] == read_lf(p["lf"])
    # measured 0.942 (113/120) with 320 training pairs, 3 epochs; the full corpus gives 0.993 on 289
    assert correct / len(test) >= 0.85


def test_unions_exclusions_plurals_and_unknown_words(trained) -> None:
    parser, _ = trained
    assert parser.parse("the red cube and the blue ball")[0][0] == Description((RED_CUBE, BLUE_BALL))
    assert parser.parse("all but the green ones")[0][0] == Description((GREEN,), exclude=True)
    assert parser.parse("pick up the red cubes")[0][0] == parser.parse("pick up the red cube")[0][0] == Description((RED_CUBE,))
    assert parser.parse("the purple one")[0][0] == Description((Group.of(color="purple"),))
    assert parser.parse("the mauve one") == []  # no attribute invented for an unknown word
    assert parser.parse("zorp quux") == []  # ("blick" would be read as a typo of "brick")
    assert parser.parse("") == []


def test_save_and_load_give_identical_parses(trained, tmp_path) -> None:
    parser, test = trained
    parser.save(tmp_path / "parser.npz")
    loaded = AttributeParser.load(tmp_path / "parser.npz")
    for p in test[:30]:
        assert loaded.parse(p["text"], 3) == parser.parse(p["text"], 3)
    assert loaded.get_params() == parser.get_params() and "min_something" in parser.get_params()
    (tmp_path / "parser.npz").write_bytes(b"damaged")
    with pytest.raises(ValueError, match="cannot load attribute parser model"):
        AttributeParser.load(tmp_path / "parser.npz")


def test_predict_and_score_read_logical_forms(trained) -> None:
    parser, test = trained
    texts, forms = [p["text"] for p in test[:20]], [p["lf"] for p in test[:20]]
    predicted = parser.predict(texts + ["zorp quux"])
    assert predicted[-1] is None and all(p is None or read_lf(p) is not None for p in predicted)
    assert parser.score(texts, forms) == sum(p is not None and read_lf(p) == read_lf(f) for p, f in zip(predicted, forms)) / 20


def test_the_plugin_answers_for_attributes_only() -> None:
    from groundling.plugins.parsers.attributes import plugin

    assert plugin.groundling_parse("the balls", "rcl", 3) is None
    results = plugin.groundling_parse("put the balls in the bin", "attributes", 3)
    assert read_lf(results[0].program) == Description((Group.of(shape="ball"),))
    assert 0 < results[0].probability <= 1


# -- colour coordination, "all of the ...", doubled quantifiers ------------------------


def _shipped_best(text: str) -> Description:
    from groundling.plugins.parsers.attributes.plugin import load_model

    found = load_model().parse(text, 1)
    assert found, text
    return found[0][0]


@pytest.mark.parametrize("text", ["the red and blue cubes", "pick up the red and blue cubes", "all but the red and blue cubes"])
def test_colours_coordinated_before_a_noun_share_it(text: str) -> None:
    red_and_blue_cubes = (RED_CUBE, Group.of(color="blue", shape="cube"))
    assert _shipped_best(text) == Description(red_and_blue_cubes, exclude=text.startswith("all but"))


def test_colour_coordination_is_written_with_share_and_reads_back() -> None:
    shared = description_of(["(color red)", "(share)", "(color blue)", "(shape cube)"])
    assert shared == Description((RED_CUBE, Group.of(color="blue", shape="cube")))
    assert ("(color red)", "(share)", "(color blue)", "(shape cube)") in statements_of(shared)
    # a part with the last part's attributes shares nothing; a shape before (share) is no coordination
    assert description_of(["(color red)", "(shape cube)", "(share)", "(color blue)", "(shape ball)"]) == Description((RED_CUBE, BLUE_BALL))
    with pytest.raises(ValueError):
        description_of(["(shape ball)", "(share)", "(color red)", "(shape cube)"])
    assert _shipped_best("the red and blue ones") == Description((Group.of(color="red"), Group.of(color="blue")))
    assert _shipped_best("the red cube and the blue ball") == Description((RED_CUBE, BLUE_BALL))


@pytest.mark.xfail(
    strict=True,
    reason="known gap: the corpus's universe phrasings ('take all the toys', 'all the toys "
    "except ...') teach 'all the toys' to evoke (all-but); see the attribute parser's notes",
)
def test_all_of_the_toys_that_are_a_colour_is_no_exclusion() -> None:
    assert _shipped_best("all of the toys which are orange") == Description((Group.of(color="orange"),))


def test_exclusions_and_everything_still_parse() -> None:
    assert _shipped_best("take all the toys") == Description((), exclude=True)
    assert _shipped_best("all the toys except the orange ones") == Description((Group.of(color="orange"),), exclude=True)
    assert _shipped_best("everything but the red cube") == Description((RED_CUBE,), exclude=True)


def test_the_corpus_coordinates_colours_and_never_doubles_a_quantifier() -> None:
    pairs = generate(1500, seed=0)
    assert not [p["text"] for p in pairs if "both both" in p["text"]]
    coordinated = [p for p in pairs if " and blue " in p["text"] or " red and " in p["text"]]
    shared = [p for p in coordinated if len(read_lf(p["lf"]).groups) > 1 and len({g.get("shape") for g in read_lf(p["lf"]).groups}) == 1]
    assert {p["split"] for p in shared} == {"train", "test"}
    rng = random.Random(0)
    two = Description((RED_CUBE, BLUE_BALL))
    for _ in range(400):  # "both {a} and {b}" never takes a "both of the ..." inside
        assert "both both" not in describe(two, rng, split="test")
