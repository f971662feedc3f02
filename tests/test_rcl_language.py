"""The RCL language: reading, printing, type checking and canonical forms, with every error's exact text."""

from __future__ import annotations

import pickle
import random

import pytest

from groundling.plugins.parsers.rcl.language import (
    CONSTANTS,
    INT,
    MAX_DEPTH,
    SYM,
    TERMS,
    Expr,
    RCLError,
    RCLSyntaxError,
    RCLTypeError,
    canonical,
    check,
    equal,
    parse,
    read_program,
    size,
    to_text,
    walk,
)

# docs/formats.md, "Annotation conventions", copied as written. N stands for the number in the sentence.
ANNOTATIONS = [
    ("Go left to the end of the hall.", "(do-sequentially (turn-left) (do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc)))"),
    (
        "Go to the third junction and take a right.",
        "(do-sequentially (do-n-times 3 (do-sequentially (move-to forward-loc) (do-until (junction current-loc) (move-to forward-loc)))) (turn-right))",
    ),
    (
        "Go straight down the hallway past a bunch of rooms until you reach an intersection with a hallway on your left.",
        "(do-sequentially (do-until (and (exists left-loc) (hall left-loc)) (move-to forward-loc)) (turn-left))",
    ),
    ("turn / go / take a left", "(turn-left)"),
    ("leave / exit the room", "(take-uniq-exit)"),
    ("to the end of the hall", "(do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc))"),
    (
        "take the Nth left",
        "(do-sequentially (do-n-times N (do-sequentially (move-to forward-loc) (do-until (exists left-loc) (move-to forward-loc)))) (turn-left))",
    ),
    ("go into the room on your right", "(do-sequentially (do-until (room right-loc) (move-to forward-loc)) (move-to right-loc))"),
    ("go into the room ahead / at the end", "(do-sequentially (do-until (room forward-loc) (move-to forward-loc)) (move-to forward-loc))"),
    ("follow the hall around the corner", "(turn-uniq-corner)"),
    ("go forward N steps / nodes", "(do-n-times N (move-to forward-loc))"),
    ("stop at the four-way intersection", "(do-until (junction4 current-loc) (move-to forward-loc))"),
    # "go through / past N intersections": go to the Nth junction as above, then (move-to forward-loc).
    (
        "go through / past N intersections",
        "(do-sequentially (do-n-times N (do-sequentially (move-to forward-loc) (do-until (junction current-loc) "
        "(move-to forward-loc)))) (move-to forward-loc))",
    ),
]

PROGRAMS = [rcl.replace(" N ", f" {n} ") for _, rcl in ANNOTATIONS for n in ((0, 1, 3) if " N " in rcl else (None,))]


def error(kind: type[RCLError], call: object, *args: object) -> RCLError:
    with pytest.raises(kind) as caught:
        call(*args)  # type: ignore[operator]
    return caught.value


# -- the annotation table round-trips ------------------------------------------------


@pytest.mark.parametrize("text", PROGRAMS)
def test_annotation_programs_read_check_and_print_back(text: str) -> None:
    expr = parse(text)
    assert check(expr) == "t"
    assert to_text(expr) == str(expr) == text
    assert read_program(text) == expr  # the conventions are already canonical
    assert (expr.start, expr.end) == (0, len(text))
    for node in walk(expr):
        assert text[node.start : node.end] == to_text(node)


def test_a_number_placeholder_left_in_is_a_bare_word() -> None:
    text = dict(ANNOTATIONS)["go forward N steps / nodes"]
    assert str(error(RCLSyntaxError, parse, text)) == "position 12: expected a term, got the bare word 'N'"


def test_reading_ignores_layout() -> None:
    text = "\n(do-sequentially\t(turn-left)\n   (move-to   forward-loc) )  \n"
    expr = parse(text)
    assert to_text(expr) == "(do-sequentially (turn-left) (move-to forward-loc))"
    assert (expr.start, expr.end) == (1, len(text.rstrip()))
    assert text[expr.args[1].start : expr.args[1].end] == "(move-to   forward-loc)"


# -- the value type ----------------------------------------------------------------


def test_expr_repr_str_and_equality_ignore_positions() -> None:
    parsed = parse("  (move-to forward-loc)")
    built = Expr("move-to", (Expr("forward-loc"),))
    assert parsed == built and hash(parsed) == hash(built)
    assert parsed.start == 2 and built.start == 0
    assert repr(parsed) == "Expr('(move-to forward-loc)')"
    assert repr(Expr("turn-left")) == "Expr('(turn-left)')"
    assert repr(Expr(INT, value=3)) == "Expr('3')"
    assert str(Expr("current-loc")) == "current-loc"
    assert Expr("and", [Expr("turn-left"), Expr("turn-right")]).args == (Expr("turn-left"), Expr("turn-right"))
    with pytest.raises(AttributeError):
        parsed.op = "turn-left"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"op": "move to"}, "op must be a word"),
        ({"op": ""}, "op must be a word"),
        ({"op": INT}, "needs an int value"),
        ({"op": INT, "value": True}, "needs an int value"),
        ({"op": INT, "value": 3, "args": (Expr("turn-left"),)}, "takes no arguments"),
        ({"op": "turn-left", "value": 3}, "only an integer Expr has a value"),
    ],
)
def test_expr_refuses_what_no_text_could_produce(kwargs: dict[str, object], words: str) -> None:
    with pytest.raises(ValueError, match=words):
        Expr(**kwargs)  # type: ignore[arg-type]


def test_expr_arguments_are_nodes_not_text() -> None:
    with pytest.raises(TypeError, match="args must be Expr nodes"):
        Expr("not", ("(turn-left)",))  # type: ignore[arg-type]


def test_walk_is_in_reading_order_and_size_counts_every_node() -> None:
    expr = parse("(do-n-times 2 (and (exists left-loc) (turn-left)))")
    assert [node.op for node in walk(expr)] == ["do-n-times", INT, "and", "exists", "left-loc", "turn-left"]
    assert [node.start for node in walk(expr)] == sorted(node.start for node in walk(expr))
    assert size(expr) == 6
    assert size(parse("(turn-left)")) == 1


def test_errors_are_value_errors_with_position_and_message() -> None:
    caught = error(RCLSyntaxError, parse, "(turn-left")
    assert isinstance(caught, ValueError) and isinstance(caught, RCLError)
    assert (caught.position, caught.message) == (10, "expected ')' to close '(' at position 0")
    copy = pickle.loads(pickle.dumps(caught))
    assert type(copy) is RCLSyntaxError and str(copy) == str(caught) and copy.position == 10


# -- the term table and the checker ---------------------------------------------------


def test_the_table_has_every_design_term() -> None:
    assert set(TERMS) == {
        "current-loc",
        "forward-loc",
        "left-loc",
        "right-loc",
        "exists",
        "move-to",
        "turn-left",
        "turn-right",
        "and",
        "or",
        "not",
        "do-until",
        "do-n-times",
        "room",
        "hall",
        "junction",
        "junction3",
        "junction4",
        "turn-uniq-corner",
        "take-uniq-exit",
        "do-sequentially",
        "verify",
        # landmarks
        "back-loc",
        "face",
        "floor",
        "painting",
        "item",
        "sees",
        "dead-end",
        "corner",
        "t-junction",
        "intersection",
    }
    assert {"current-loc", "forward-loc", "left-loc", "right-loc", "back-loc"} == CONSTANTS
    assert str(TERMS["do-n-times"]) == "(do-n-times n t) : t"
    assert str(TERMS["do-sequentially"]) == "(do-sequentially t+) : t"
    assert str(TERMS["turn-left"]) == "(turn-left) : t"
    assert str(TERMS["left-loc"]) == "left-loc : loc"
    assert all(term.result == "t" for term in TERMS.values() if not term.constant)


SAMPLE = {"t": "(turn-left)", "n": "2", "loc": "forward-loc", "s": ":brick"}
WRONG = {"t": "left-loc", "n": "(turn-right)", "loc": "(turn-right)", "s": "(turn-right)"}


def written(name: str, args: list[str]) -> str:
    return name if TERMS[name].constant else "(" + " ".join([name, *args]) + ")"


@pytest.mark.parametrize("name", sorted(TERMS))
def test_every_term_accepts_its_argument_types(name: str) -> None:
    term = TERMS[name]
    counts = (1, 2, 3) if term.repeats else (len(term.params),)
    for count in counts:
        text = written(name, [SAMPLE[term.param(i)] for i in range(count)])
        expr = parse(text)
        assert to_text(expr) == text
        assert check(expr, None) == term.result
        assert check(expr, term.result) == term.result


@pytest.mark.parametrize("name", sorted(set(TERMS) - CONSTANTS))
def test_every_term_refuses_the_wrong_number_of_arguments(name: str) -> None:
    term = TERMS[name]
    wrong = [0] if term.repeats else [n for n in (len(term.params) - 1, len(term.params) + 1) if n >= 0]
    for count in wrong:
        text = written(name, [SAMPLE[term.params[0] if term.params else "t"]] * count)
        caught = error(RCLTypeError, check, parse(text))
        assert caught.position == 0
        assert caught.message == f"{name} takes {term.arity()}, got {count}"


@pytest.mark.parametrize("name", sorted(set(TERMS) - CONSTANTS))
def test_every_term_refuses_the_wrong_argument_types(name: str) -> None:
    term = TERMS[name]
    for index in range(len(term.params)):
        args = [SAMPLE[p] for p in term.params]
        args[index] = WRONG[term.params[index]]
        text = written(name, args)
        bad = parse(text).args[index]
        got = check(bad, None)
        caught = error(RCLTypeError, check, parse(text))
        assert caught.position == bad.start == text.index(WRONG[term.params[index]], len(name) + 1)
        article = "an" if term.params[index] in ("n", "s") else "a"
        assert caught.message == f"{name} expects {article} {term.params[index]}, got {got} {to_text(bad)}"


def test_arity_words() -> None:
    assert [TERMS[name].arity() for name in ("turn-left", "verify", "do-until", "do-sequentially")] == [
        "no arguments",
        "1 argument",
        "2 arguments",
        "1 or more arguments",
    ]


def test_zero_is_a_count_and_integers_are_typed_n() -> None:
    assert check(parse("(do-n-times 0 (turn-left))")) == "t"
    assert check(parse("0"), "n") == "n"
    assert check(parse("forward-loc"), "loc") == "loc"
    with pytest.raises(ValueError, match="expected must be one of t, n, loc, s or None"):
        check(parse("(turn-left)"), "e")


def test_a_constant_built_with_arguments_is_refused() -> None:
    expr = Expr("move-to", (Expr("current-loc", (Expr("turn-left"),), start=9),))
    assert str(error(RCLTypeError, check, expr)) == "position 9: current-loc is a constant and takes no arguments, got 1"


TYPE_ERRORS = [
    ("(move-too forward-loc)", "position 0: unknown term 'move-too'; did you mean 'move-to'?"),
    ("(do-sequentially (Turn_Left))", "position 17: unknown term 'Turn_Left'; did you mean 'turn-left'?"),
    ("(verify (junction5 current-loc))", "position 8: unknown term 'junction5'; did you mean 'junction'?"),
    ("(fly)", "position 0: unknown term 'fly'"),
    ("(do-until (junction current-loc))", "position 0: do-until takes 2 arguments, got 1"),
    ("(do-sequentially)", "position 0: do-sequentially takes 1 or more arguments, got 0"),
    ("(turn-left forward-loc)", "position 0: turn-left takes no arguments, got 1"),
    ("(move-to forward-loc left-loc)", "position 0: move-to takes 1 argument, got 2"),
    ("(not (move-to (turn-left)))", "position 14: move-to expects a loc, got t (turn-left)"),
    ("(do-until forward-loc (turn-left))", "position 10: do-until expects a t, got loc forward-loc"),
    ("(do-n-times left-loc (turn-left))", "position 12: do-n-times expects an n, got loc left-loc"),
    ("(move-to 3)", "position 9: move-to expects a loc, got n 3"),
    ("(do-sequentially (turn-left) 2)", "position 29: do-sequentially expects a t, got n 2"),
    ("(do-n-times -2 (move-to forward-loc))", "position 12: integers are non-negative, got -2"),
    ("(move-to -1)", "position 9: integers are non-negative, got -1"),
    ("forward-loc", "position 0: a program must be of type t (an action or a test), got loc forward-loc"),
    ("  7", "position 2: a program must be of type t (an action or a test), got n 7"),
    # long arguments are cut to 60 characters in the message
    (
        "(do-until (exists forward-loc) (move-to (do-sequentially (turn-left) (turn-left) (turn-left) (turn-left))))",
        "position 40: move-to expects a loc, got t (do-sequentially (turn-left) (turn-left) (turn-left) (tur...",
    ),
    # the first problem in reading order: a term's own name and arity before its arguments
    ("(and (fly) (junction 3))", "position 5: unknown term 'fly'"),
    ("(and (junction 3 4) (fly))", "position 5: junction takes 1 argument, got 2"),
    ("(do-until (fly))", "position 0: do-until takes 2 arguments, got 1"),
]


@pytest.mark.parametrize(("text", "message"), TYPE_ERRORS)
def test_type_errors_say_where_and_what_was_expected(text: str, message: str) -> None:
    caught = error(RCLTypeError, read_program, text)
    assert str(caught) == message
    assert "\n" not in str(caught)


# -- syntax errors ---------------------------------------------------------------


SYNTAX_ERRORS = [
    ("", "position 0: expected a program, got the end of the text"),
    ("  \n ", "position 4: expected a program, got the end of the text"),
    ("(move-to left-loc", "position 17: expected ')' to close '(' at position 0"),
    ("(do-sequentially (turn-left", "position 27: expected ')' to close '(' at position 17"),
    ("(do-sequentially (turn-left) ", "position 29: expected ')' to close '(' at position 0"),
    ("(", "position 1: expected a term name after '(', got the end of the text"),
    ("()", "position 1: expected a term name after '(', got ')'"),
    ("((turn-left))", "position 1: expected a term name after '(', got '('"),
    ("(3 (turn-left))", "position 1: expected a term name after '(', got the integer 3"),
    ("(1x)", "position 1: expected a term name after '(', got '1x'"),
    ("(int)", "position 0: unknown term 'int'; write an integer as digits, such as 3"),
    (")", "position 0: expected a program, got ')'"),
    ("(turn-left))", "position 11: expected the end of the program, got ')' with no '(' open"),
    ("(turn-left) (turn-right)", "position 12: expected the end of the program, got '('; write several steps as one (do-sequentially ...)"),
    ("(turn-left) left-loc", "position 12: expected the end of the program, got 'left-loc'; write several steps as one (do-sequentially ...)"),
    ("(current-loc)", "position 0: current-loc is a constant; write it without parentheses"),
    ("(move-to (forward-loc))", "position 9: forward-loc is a constant; write it without parentheses"),
    ("turn-left", "position 0: expected a term, got the bare word 'turn-left'; write (turn-left)"),
    ("(do-sequentially take-uniq-exit)", "position 17: expected a term, got the bare word 'take-uniq-exit'; write (take-uniq-exit)"),
    ("(move-to move-to)", "position 9: expected a term, got the bare word 'move-to'; write (move-to ...)"),
    ("(move-to forwrd-loc)", "position 9: expected a term, got the bare word 'forwrd-loc'; did you mean 'forward-loc'?"),
    ("(move-to Left_Loc)", "position 9: expected a term, got the bare word 'Left_Loc'; did you mean 'left-loc'?"),
    ("(do-sequentially turn-lft)", "position 17: expected a term, got the bare word 'turn-lft'; did you mean '(turn-left)'?"),
    ("(move-to there)", "position 9: expected a term, got the bare word 'there'"),
    ("(move-to forward-loc]", "position 20: unexpected character ']'"),
    ('(move-to "forward-loc")', "position 9: unexpected character '\"'"),
    ("(turn-left) ; comment", "position 12: unexpected character ';'"),
    ("(move-to forward-lôc)", "position 18: unexpected character 'ô'"),
    ("(do-n-times 3x (turn-left))", "position 12: expected a term or an integer, got '3x'"),
    ("(do-n-times - (turn-left))", "position 12: expected a term or an integer, got '-'"),
    ("(do-n-times 03 (turn-left))", "position 12: write the integer 03 as 3"),
    ("(do-n-times -0 (turn-left))", "position 12: write the integer -0 as 0"),
]


@pytest.mark.parametrize(("text", "message"), SYNTAX_ERRORS)
def test_syntax_errors_say_where_and_what_was_expected(text: str, message: str) -> None:
    caught = error(RCLSyntaxError, parse, text)
    assert str(caught) == message
    assert str(error(RCLSyntaxError, read_program, text)) == message


def test_the_first_problem_in_the_text_is_reported() -> None:
    assert str(error(RCLSyntaxError, parse, "(turn-left]) )")) == "position 10: unexpected character ']'"
    assert str(error(RCLSyntaxError, parse, "(turn-left)) ]")) == ("position 11: expected the end of the program, got ')' with no '(' open")


def test_nesting_is_limited() -> None:
    deep = "(not " * MAX_DEPTH + "(turn-left)" + ")" * MAX_DEPTH
    assert str(error(RCLSyntaxError, parse, deep)) == f"position {5 * MAX_DEPTH}: terms nest more than {MAX_DEPTH} deep"
    ok = "(not " * (MAX_DEPTH - 1) + "(turn-left)" + ")" * (MAX_DEPTH - 1)
    assert size(read_program(ok)) == MAX_DEPTH


# -- canonical forms ---------------------------------------------------------------


def seq(*steps: str) -> str:
    return "(do-sequentially " + " ".join(steps) + ")"


L, R, F = "(turn-left)", "(turn-right)", "(move-to forward-loc)"

FLATTENING = [
    (seq(L, seq(R, F)), seq(L, R, F)),
    (seq(seq(L, R), F), seq(L, R, F)),
    (seq(seq(seq(seq(L)))), seq(L)),
    (seq(L, seq(R, seq(F, seq(L, seq(R))))), seq(L, R, F, L, R)),
    (seq(seq(L), seq(R), seq(seq(F), L)), seq(L, R, F, L)),
    # inside other terms, at any depth, and only do-sequentially in do-sequentially
    (f"(do-n-times 2 {seq(L, seq(R, F))})", f"(do-n-times 2 {seq(L, R, F)})"),
    (f"(do-until (exists left-loc) {seq(F, seq(seq(L), R))})", f"(do-until (exists left-loc) {seq(F, L, R)})"),
    (seq(L, f"(do-n-times 3 {seq(seq(F))})"), seq(L, f"(do-n-times 3 {seq(F)})")),
    (seq(L), seq(L)),
    (f"(verify (and (exists forward-loc) {seq(seq(L), R)}))", f"(verify (and (exists forward-loc) {seq(L, R)}))"),
]


@pytest.mark.parametrize(("nested", "flat"), FLATTENING)
def test_canonical_flattens_nested_do_sequentially(nested: str, flat: str) -> None:
    assert to_text(canonical(parse(nested))) == flat
    assert to_text(read_program(nested)) == flat
    assert equal(parse(nested), parse(flat))
    assert canonical(parse(flat)) == parse(flat)
    assert to_text(parse(nested)) == nested  # printing alone does not flatten


def test_equal_ignores_positions_and_nesting_but_not_order_or_content() -> None:
    assert equal(parse("   " + seq(L, seq(R))), parse(seq(seq(L), R)))
    assert not equal(parse(seq(L, R)), parse(seq(R, L)))
    assert not equal(parse(seq(L)), parse(L))  # nothing else is simplified
    assert not equal(parse("(do-n-times 2 (turn-left))"), parse(seq(L, L)))


def test_canonical_keeps_source_spans() -> None:
    text = seq(L, seq(R, F))
    flat = canonical(parse(text))
    assert [(a.start, a.end) for a in flat.args] == [(17, 28), (46, 58), (59, 80)]
    assert all(text[a.start : a.end] == to_text(a) for a in flat.args)
    assert (flat.start, flat.end) == (0, len(text))


# -- properties over random programs (seeded, so the same every run) -------------------


def random_expr(rng: random.Random, type_: str, depth: int) -> Expr:
    if type_ == "n":
        return Expr(INT, value=rng.randrange(0, 12))
    if type_ == "s":
        return Expr(SYM, symbol=rng.choice(["brick", "hatrack", "x", "blue-2"]))
    names = [name for name, term in TERMS.items() if term.result == type_ and (depth > 0 or not term.params)]
    term = TERMS[rng.choice(names)]
    count = rng.randint(1, 4) if term.repeats else len(term.params)
    return Expr(term.name, tuple(random_expr(rng, term.param(i), depth - 1) for i in range(count)))


def spaced(rng: random.Random, expr: Expr) -> str:
    """The program with random layout, to check that reading ignores it."""
    if not expr.args and (expr.op in (INT, SYM) or expr.op in CONSTANTS):
        return to_text(expr)
    gaps = ["", " ", "  ", "\n", "\t "]
    words = [expr.op, *(spaced(rng, a) for a in expr.args)]
    return "(" + rng.choice(gaps) + (" " + rng.choice(gaps)).join(words) + rng.choice(gaps) + ")"


def test_random_programs_round_trip_and_canonical_is_idempotent() -> None:
    rng = random.Random(20240611)
    for _ in range(300):
        expr = random_expr(rng, "t", rng.randint(0, 5))
        text = spaced(rng, expr)
        parsed = parse(text)
        assert parsed == expr
        assert check(parsed) == "t"
        assert parse(to_text(expr)) == expr
        for node in walk(parsed):
            assert parse(text[node.start : node.end]) == node
        flat = canonical(expr)
        assert canonical(flat) == flat
        assert equal(expr, flat) and read_program(text) == flat
        assert not any(a.op == "do-sequentially" for n in walk(flat) if n.op == "do-sequentially" for a in n.args)
        assert size(flat) <= size(expr)
