"""RCL with landmarks: symbols, back-loc, face, the hall and item tests and the node shapes, through both executors.

The maze is tests/data/sail/landmark-maze.xml (ours, in the SAIL corpus's map format; its comment draws it);
buildings without landmarks are built in code. Node ids are SAIL cells "x,y"; heading N is SAIL's y - 1.
"""

from __future__ import annotations

import collections
import functools
import random
from pathlib import Path

import py_trees
import pytest

from groundling.plugins.actuators.navigator.compiler import compile_program, run_compiled
from groundling.plugins.actuators.navigator.generator import generate_map
from groundling.plugins.actuators.navigator.interpreter import Outcome, execute
from groundling.plugins.actuators.navigator.maps import Map, MapNode
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.actuators.navigator.sail.maps import read_sail_map
from groundling.plugins.parsers.rcl.language import (
    SYM,
    TERMS,
    Expr,
    RCLSyntaxError,
    RCLTypeError,
    canonical,
    check,
    parse,
    read_program,
    size,
    to_text,
    walk,
)

MAZE_FILE = Path(__file__).parent / "data" / "sail" / "landmark-maze.xml"
ENGINES = {"direct": execute, "tree": run_compiled}


@functools.cache
def maze() -> Map:
    return read_sail_map(MAZE_FILE).map


def ell() -> Map:
    """A building without landmarks or free turns: hall h1, east to hall h2, north from there into room r1."""
    nodes = [MapNode("h1", "hall", (0, 0)), MapNode("h2", "hall", (1, 0)), MapNode("r1", "room", (1, 1))]
    return Map("ell", nodes, [("h1", "h2"), ("h2", "r1")])


@pytest.fixture(params=sorted(ENGINES))
def run(request):
    engine = ENGINES[request.param]

    def _run(start: str, heading: str, program: str, world: Map | None = None, step_limit: int = 200) -> Outcome:
        return engine(read_program(program), Robot(world or maze(), start, heading), step_limit)

    return _run


@pytest.fixture
def holds(run):
    """Whether a test program succeeds from ``start`` facing ``heading``, having taken no step."""

    def _holds(start: str, heading: str, program: str, world: Map | None = None) -> bool:
        outcome = run(start, heading, program, world)
        assert (outcome.path, outcome.heading, outcome.steps) == ([start], heading, 0), program
        return outcome.status == "success"

    return _holds


def test_the_fixture_is_the_maze_its_comment_draws() -> None:
    world = maze()
    assert world.free_turns and world.landmarks
    shapes = collections.defaultdict(set)
    for node_id in world.nodes:
        shapes[world.shape(node_id)].add(node_id)
    assert dict(shapes) == {
        "dead-end": {"0,0", "3,0", "0,1", "2,2", "3,2"},
        "straight": {"2,0", "2,1"},
        "corner": {"3,1", "1,2"},
        "t": {"1,0"},
        "four": {"1,1"},
    }
    assert world.neighbour("1,1", "N") == "1,0" and world.neighbour("1,1", "E") == "2,1"


# -- symbols: reading, printing, the value type ------------------------------------


SYMBOL_PROGRAMS = [
    "(floor forward-loc :brick)",
    "(painting current-loc :butterfly)",
    "(item back-loc :hatrack)",
    "(sees left-loc :bar-stool-2)",
    "(do-until (or (item current-loc :chair) (not (exists forward-loc))) (move-to forward-loc))",
    "(do-sequentially (face back-loc) (verify (and (floor current-loc :x) (dead-end forward-loc))))",
]


@pytest.mark.parametrize("text", SYMBOL_PROGRAMS)
def test_symbols_read_and_print_symmetrically(text: str) -> None:
    expr = parse(text)
    assert check(expr) == "t"
    assert to_text(expr) == str(expr) == text
    assert parse(to_text(expr)) == expr == read_program(text)
    for node in walk(expr):
        assert text[node.start : node.end] == to_text(node)


def test_a_symbol_is_a_sym_node_holding_its_word() -> None:
    expr = parse("(item forward-loc :hatrack)")
    symbol = expr.args[1]
    assert (symbol.op, symbol.symbol, symbol.value, symbol.args) == (SYM, "hatrack", None, ())
    assert (symbol.start, symbol.end) == (18, 26)
    assert symbol == Expr(SYM, symbol="hatrack") != Expr(SYM, symbol="sofa")
    assert hash(symbol) == hash(Expr(SYM, symbol="hatrack"))
    assert repr(symbol) == "Expr(':hatrack')" and check(symbol, None) == "s"
    assert [node.op for node in walk(expr)] == ["item", "forward-loc", SYM] and size(expr) == 3
    assert str(TERMS["floor"]) == "(floor loc s) : t" and str(TERMS["back-loc"]) == "back-loc : loc"


def test_canonical_keeps_symbols() -> None:
    nested = parse("(do-sequentially (face left-loc) (do-sequentially (verify (floor forward-loc :wood))))")
    assert to_text(canonical(nested)) == "(do-sequentially (face left-loc) (verify (floor forward-loc :wood)))"


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"op": SYM}, "needs a lowercase word"),
        ({"op": SYM, "symbol": "Brick"}, "needs a lowercase word"),
        ({"op": SYM, "symbol": ":brick"}, "needs a lowercase word"),
        ({"op": SYM, "symbol": ""}, "needs a lowercase word"),
        ({"op": SYM, "symbol": "brick", "args": (Expr("turn-left"),)}, "a symbol Expr takes no arguments"),
        ({"op": SYM, "symbol": "brick", "value": 3}, "only an integer Expr has a value"),
        ({"op": "item", "symbol": "brick"}, "only a symbol Expr has a symbol"),
        ({"op": "int", "value": 3, "symbol": "brick"}, "only a symbol Expr has a symbol"),
    ],
)
def test_expr_refuses_symbols_no_text_could_produce(kwargs: dict[str, object], words: str) -> None:
    with pytest.raises(ValueError, match=words):
        Expr(**kwargs)  # type: ignore[arg-type]


SYMBOL_ERRORS = [
    (
        "(item current-loc :Brick)",
        RCLSyntaxError,
        "position 18: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got ':Brick'; write :brick",
    ),
    ("(item current-loc :)", RCLSyntaxError, "position 18: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got ':'"),
    (
        "(floor left-loc :wood_floor)",
        RCLSyntaxError,
        "position 16: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got ':wood_floor'",
    ),
    ("(floor left-loc :2nd)", RCLSyntaxError, "position 16: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got ':2nd'"),
    ("(floor left-loc :brôck)", RCLSyntaxError, "position 16: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got ':brôck'"),
    ("(floor left-loc ::brick)", RCLSyntaxError, "position 16: a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got '::brick'"),
    ("(floor left-loc brick:)", RCLSyntaxError, "position 21: unexpected character ':'"),
    ("(:brick)", RCLSyntaxError, "position 1: expected a term name after '(', got ':brick'"),
    ("(sym)", RCLSyntaxError, "position 0: unknown term 'sym'; write a symbol as ':' and a word, such as :brick"),
    ("(turn-left) :brick", RCLSyntaxError, "position 12: expected the end of the program, got ':brick'; write several steps as one (do-sequentially ...)"),
    (":brick", RCLTypeError, "position 0: a program must be of type t (an action or a test), got s :brick"),
    ("(floor :brick forward-loc)", RCLTypeError, "position 7: floor expects a loc, got s :brick"),
    ("(item forward-loc left-loc)", RCLTypeError, "position 18: item expects an s, got loc left-loc"),
    ("(move-to :sofa)", RCLTypeError, "position 9: move-to expects a loc, got s :sofa"),
    ("(do-n-times :two (turn-left))", RCLTypeError, "position 12: do-n-times expects an n, got s :two"),
    ("(sees forward-loc)", RCLTypeError, "position 0: sees takes 2 arguments, got 1"),
    ("(face)", RCLTypeError, "position 0: face takes 1 argument, got 0"),
    ("(corner forward-loc :x)", RCLTypeError, "position 0: corner takes 1 argument, got 2"),
]


@pytest.mark.parametrize(("text", "kind", "message"), SYMBOL_ERRORS)
def test_symbol_errors_are_one_line_with_the_position(text: str, kind: type[Exception], message: str) -> None:
    with pytest.raises(kind) as caught:
        read_program(text)
    assert str(caught.value) == message
    assert "\n" not in str(caught.value)


# -- back-loc and face ------------------------------------------------------------


def test_back_loc_is_the_neighbour_behind(run, holds) -> None:
    back = run("2,0", "E", "(move-to back-loc)")
    assert (back.status, back.path, back.heading, back.steps) == ("success", ["2,0", "1,0"], "W", 1)
    assert holds("2,0", "E", "(exists back-loc)")
    assert not holds("0,0", "E", "(exists back-loc)")  # a dead end: nothing behind
    blocked = run("0,0", "E", "(move-to back-loc)")
    assert (blocked.status, blocked.path, blocked.steps) == ("failure", ["0,0"], 0)
    assert holds("h2", "E", "(hall back-loc)", ell()) and not holds("h2", "E", "(room back-loc)", ell())
    assert holds("r1", "N", "(hall back-loc)", ell())


def test_face_turns_in_place_one_step(run) -> None:
    left = run("2,1", "E", "(face left-loc)")  # a wall to the north: a person may face it
    assert (left.status, left.path, left.heading, left.steps) == ("success", ["2,1"], "N", 1)
    assert run("2,1", "E", "(face right-loc)").heading == "S"
    assert (run("2,1", "E", "(face back-loc)").heading, run("2,1", "E", "(face back-loc)").steps) == ("W", 1)
    round_ = run("1,1", "N", "(do-n-times 4 (face left-loc))")
    assert (round_.status, round_.heading, round_.steps) == ("success", "N", 4)


def test_face_forward_or_current_succeeds_without_acting(run) -> None:
    for program in ("(face forward-loc)", "(face current-loc)"):
        outcome = run("3,0", "E", program)  # no way forward either: there is nothing to do
        assert (outcome.status, outcome.heading, outcome.steps) == ("success", "E", 0)


def test_face_fails_where_the_building_allows_no_turn(run) -> None:
    wall = run("h1", "E", "(face left-loc)", ell())  # no free turns and nothing to the north
    assert (wall.status, wall.heading, wall.steps) == ("failure", "E", 0)
    door = run("h2", "E", "(face left-loc)", ell())  # r1 is north of h2
    assert (door.status, door.heading, door.steps) == ("success", "N", 1)
    late = run("h1", "E", "(do-sequentially (move-to forward-loc) (face right-loc))", ell())  # the refusal comes after a move
    assert (late.status, late.path, late.heading, late.steps) == ("failure", ["h1", "h2"], "E", 1)


def test_face_counts_against_the_step_limit(run) -> None:
    spin = run("1,1", "N", "(do-until (floor forward-loc :marble) (face left-loc))")
    assert (spin.status, spin.steps, spin.reason) == ("failure", 201, "step limit exceeded: more than 200 moves and turns")


def test_the_tree_makes_at_most_one_turn_per_tick() -> None:
    robot = Robot(maze(), "1,1", "N")
    root = compile_program(read_program("(do-sequentially (face left-loc) (face back-loc) (move-to forward-loc))"), robot)
    root.setup_with_descendants()
    counts = []
    while root.status != py_trees.common.Status.SUCCESS:
        before = robot.actions
        for _ in root.tick():
            pass
        counts.append(robot.actions - before)
        assert len(counts) < 20
    assert counts == [1, 1, 1] and robot.node == "2,1" and robot.heading == "E"


# -- the hall tests: floor and painting ------------------------------------------------


def test_floor_of_the_hall_towards_a_neighbour(holds) -> None:
    assert holds("1,0", "E", "(floor forward-loc :brick)")
    assert holds("1,0", "E", "(floor back-loc :brick)")
    assert holds("1,0", "E", "(floor right-loc :wood)")
    assert not holds("1,0", "E", "(floor forward-loc :wood)")  # another floor
    assert not holds("1,0", "E", "(floor left-loc :brick)")  # no hall that way


def test_floor_of_current_loc_is_the_hall_ahead_else_the_one_behind(holds) -> None:
    assert holds("2,1", "E", "(floor current-loc :grass)")
    assert holds("2,1", "W", "(floor current-loc :blue)")
    assert holds("3,0", "E", "(floor current-loc :brick)")  # at the end of the hall: the one behind
    assert holds("3,2", "S", "(floor current-loc :flower)")
    assert not holds("2,1", "E", "(floor current-loc :blue)")  # ahead wins over behind
    assert not holds("2,1", "N", "(floor current-loc :grass)")  # facing a wall, with a wall behind


def test_painting_of_the_hall(holds) -> None:
    assert holds("1,0", "E", "(painting forward-loc :fish)")
    assert holds("1,0", "E", "(painting right-loc :tower)")
    assert holds("2,1", "W", "(painting current-loc :butterfly)")
    assert holds("3,0", "W", "(painting back-loc :fish)") is False  # no hall behind a dead end
    assert not holds("2,0", "E", "(painting forward-loc :fish)")  # that hall has no painting
    assert not holds("1,0", "E", "(painting forward-loc :tower)")


def test_hall_tests_are_false_in_a_building_without_landmarks(holds) -> None:
    assert not holds("h1", "E", "(floor forward-loc :brick)", ell())
    assert not holds("h1", "E", "(painting current-loc :fish)", ell())


# -- items ------------------------------------------------------------------------


def test_item_at_a_node(holds) -> None:
    assert holds("1,1", "N", "(item current-loc :easel)")
    assert holds("2,1", "E", "(item forward-loc :chair)")
    assert holds("2,1", "E", "(item back-loc :easel)")
    assert not holds("2,1", "E", "(item forward-loc :lamp)")  # another item
    assert not holds("2,1", "E", "(item current-loc :chair)")  # nothing here
    assert not holds("2,1", "E", "(item left-loc :chair)")  # no node there


def test_sees_down_the_hall(holds) -> None:
    assert holds("0,1", "E", "(sees forward-loc :easel)")
    assert holds("0,1", "E", "(sees forward-loc :chair)")  # three nodes on, past the intersection
    assert holds("2,1", "E", "(sees back-loc :easel)")
    assert holds("1,1", "W", "(sees right-loc :lamp)") is False  # right of west is north: 1,0 and a wall beyond
    assert holds("1,0", "S", "(sees back-loc :lamp)") is False
    assert holds("1,0", "N", "(sees right-loc :hatrack)")
    assert not holds("0,1", "E", "(sees forward-loc :sofa)")  # not in that line
    assert not holds("2,1", "N", "(sees forward-loc :lamp)")  # a wall that way


def test_sees_from_current_loc_is_at_the_node_or_down_the_hall_ahead(holds) -> None:
    assert holds("1,1", "E", "(sees current-loc :easel)")  # here
    assert holds("1,1", "E", "(sees current-loc :chair)")  # ahead
    assert not holds("1,1", "E", "(sees current-loc :sofa)")
    assert not holds("2,1", "E", "(sees current-loc :easel)")  # behind does not count


def test_item_tests_are_false_in_a_building_without_landmarks(holds) -> None:
    assert not holds("h1", "E", "(item current-loc :sofa)", ell())
    assert not holds("h1", "E", "(sees forward-loc :sofa)", ell())


# -- shapes -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "heading", "test", "expected"),
    [
        ("0,0", "E", "(dead-end current-loc)", True),
        ("2,0", "E", "(dead-end forward-loc)", True),
        ("2,0", "E", "(dead-end back-loc)", False),  # a t
        ("2,1", "E", "(corner forward-loc)", True),
        ("2,1", "E", "(corner current-loc)", False),  # straight
        ("2,0", "E", "(t-junction back-loc)", True),
        ("0,1", "E", "(t-junction forward-loc)", False),  # four ways
        ("0,1", "E", "(intersection forward-loc)", True),
        ("1,0", "W", "(intersection left-loc)", True),
        ("0,1", "E", "(intersection current-loc)", False),
        ("2,1", "E", "(corner left-loc)", False),  # no node there
        ("2,1", "E", "(dead-end left-loc)", False),
    ],
)
def test_shapes(holds, start: str, heading: str, test: str, expected: bool) -> None:
    assert holds(start, heading, test) is expected


def test_shapes_in_a_building_without_landmarks(holds) -> None:
    assert holds("h1", "E", "(dead-end current-loc)", ell())
    assert holds("h1", "E", "(corner forward-loc)", ell())
    assert not holds("h2", "N", "(t-junction current-loc)", ell())


# -- programs of route directions -----------------------------------------------------


COUNT_TWO_SEGMENTS = (
    "(do-n-times 2 (do-sequentially (move-to forward-loc) (do-until (or (junction current-loc) (not (exists forward-loc))) (move-to forward-loc))))"
)


def test_counting_segments_needs_no_new_term(run) -> None:
    two = run("0,1", "E", COUNT_TWO_SEGMENTS)  # to the intersection, then on to the end of the hall
    assert (two.status, two.path, two.heading, two.steps) == ("success", ["0,1", "1,1", "2,1", "3,1"], "E", 3)


def test_docs_examples(run) -> None:
    to_the_chair = run("0,1", "E", "(do-until (item current-loc :chair) (move-to forward-loc))")
    assert (to_the_chair.status, to_the_chair.path) == ("success", ["0,1", "1,1", "2,1", "3,1"])
    brick_to_hatrack = "(do-sequentially (do-until (floor forward-loc :brick) (face left-loc)) (do-until (item current-loc :hatrack) (move-to forward-loc)))"
    walked = run("1,0", "S", brick_to_hatrack)
    assert (walked.status, walked.path, walked.heading, walked.steps) == ("success", ["1,0", "2,0", "3,0"], "E", 3)
    turn_at_the_easel = (
        "(do-sequentially (do-until (intersection current-loc) (move-to forward-loc)) (face right-loc) (verify (painting forward-loc :butterfly)))"
    )
    turned = run("1,2", "N", turn_at_the_easel)
    assert (turned.status, turned.path, turned.heading) == ("success", ["1,2", "1,1"], "E")


# -- the two executors agree on random programs with landmarks ---------------------------


LOCS = ["current-loc", "forward-loc", "left-loc", "right-loc", "back-loc"]
FLOORS = ["brick", "wood", "blue", "grass", "flower", "concrete", "gravel", "marble"]
PAINTINGS = ["fish", "tower", "butterfly", "none"]
ITEMS = ["sofa", "lamp", "hatrack", "easel", "chair", "barstool", "piano"]


def _condition(rng: random.Random) -> str:
    loc = rng.choice(LOCS)
    kind = rng.randrange(8)
    if kind == 0:
        return f"(floor {loc} :{rng.choice(FLOORS)})"
    if kind == 1:
        return f"(painting {loc} :{rng.choice(PAINTINGS)})"
    if kind == 2:
        return f"(item {loc} :{rng.choice(ITEMS)})"
    if kind == 3:
        return f"(sees {loc} :{rng.choice(ITEMS)})"
    if kind == 4:
        return f"({rng.choice(['dead-end', 'corner', 't-junction', 'intersection'])} {loc})"
    return f"({rng.choice(['exists', 'junction', 'hall', 'room', 'junction3', 'junction4'])} {loc})"


def _action(rng: random.Random) -> str:
    kind = rng.randrange(6)
    if kind < 2:
        return f"(face {rng.choice(LOCS)})"
    if kind < 4:
        return f"(move-to {rng.choice(LOCS)})"
    return rng.choice(["(turn-left)", "(turn-right)", "(turn-uniq-corner)", "(take-uniq-exit)"])


def _random_program(rng: random.Random, depth: int = 0) -> str:
    if depth > 2:
        return rng.choice([_action, _condition])(rng)
    deeper = functools.partial(_random_program, rng, depth + 1)
    kind = rng.randrange(9)
    if kind == 0:
        return f"(do-sequentially {deeper()} {deeper()} {deeper()})"
    if kind == 1:
        return f"(do-until {_condition(rng)} {deeper()})"
    if kind == 2:
        return f"(do-n-times {rng.randrange(4)} {deeper()})"
    if kind == 3:
        return f"(or {deeper()} {deeper()})"
    if kind == 4:
        return f"(and {deeper()} {deeper()})"
    if kind == 5:
        return f"(not {deeper()})"
    if kind == 6:
        return f"(verify {_condition(rng)})"
    return _action(rng)


def _agree(world: Map, seed: int, count: int) -> collections.Counter[str]:
    rng = random.Random(seed)
    ids = sorted(world.nodes)
    seen: collections.Counter[str] = collections.Counter()
    for _ in range(count):
        program = read_program(_random_program(rng))
        start, heading = rng.choice(ids), rng.choice("NESW")
        direct = execute(program, Robot(world, start, heading), 60)
        tree = run_compiled(program, Robot(world, start, heading), 60)
        assert (tree.status, tree.path, tree.heading, tree.steps) == (direct.status, direct.path, direct.heading, direct.steps), str(program)
        seen[direct.status] += 1
        seen["moved" if len(direct.path) > 1 else "stayed"] += 1
    return seen


def test_the_tree_and_the_interpreter_agree_on_random_landmark_programs() -> None:
    seen = _agree(maze(), seed=7, count=400)
    assert min(seen.values()) >= 40, seen  # both outcomes, programs that moved and programs that did not


def test_they_agree_without_landmarks_or_free_turns_too() -> None:
    seen = _agree(generate_map(150, seed=5), seed=8, count=200)
    assert min(seen.values()) >= 20, seen
