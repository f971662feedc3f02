"""RCL semantics on small maps, through the direct interpreter and the behaviour-tree compiler alike."""

from __future__ import annotations

import random

import py_trees
import pytest

from groundling.plugins.actuators.navigator.compiler import compile_program, run_compiled
from groundling.plugins.actuators.navigator.generator import generate_map
from groundling.plugins.actuators.navigator.interpreter import execute
from groundling.plugins.actuators.navigator.maps import Map
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import read_program

# A hall north from room r1 to a T junction (j1, hall h4 and room r2 to the west),
# on to a four-way junction j2, ending in room r3.
T_AND_CROSS = """
name: t-and-cross
nodes:
  - {id: r1, type: room, at: [0, 0]}
  - {id: h1, type: hall, at: [0, 1]}
  - {id: h2, type: hall, at: [0, 2]}
  - {id: j1, type: junction, at: [0, 3]}
  - {id: h4, type: hall, at: [-1, 3]}
  - {id: r2, type: room, at: [-2, 3]}
  - {id: h3, type: hall, at: [0, 4]}
  - {id: j2, type: junction, at: [0, 5]}
  - {id: h5, type: hall, at: [0, 6]}
  - {id: r3, type: room, at: [0, 7]}
  - {id: h6, type: hall, at: [1, 5]}
  - {id: h7, type: hall, at: [-1, 5]}
  - {id: r4, type: room, at: [2, 5]}
  - {id: r5, type: room, at: [-2, 5]}
edges:
  - [r1, h1]
  - [h1, h2]
  - [h2, j1]
  - [j1, h4]
  - [h4, r2]
  - [j1, h3]
  - [h3, j2]
  - [j2, h5]
  - [h5, r3]
  - [j2, h6]
  - [j2, h7]
  - [h6, r4]
  - [h7, r5]
"""

# A hall with three junctions, each with a room to one side; a room with two doors at the end.
THREE_JUNCTIONS = """
name: three-junctions
nodes:
  - {id: h0, type: hall, at: [0, 0]}
  - {id: j1, type: junction, at: [0, 1]}
  - {id: r1, type: room, at: [1, 1]}
  - {id: h1, type: hall, at: [0, 2]}
  - {id: j2, type: junction, at: [0, 3]}
  - {id: r2, type: room, at: [-1, 3]}
  - {id: h2, type: hall, at: [0, 4]}
  - {id: j3, type: junction, at: [0, 5]}
  - {id: r3, type: room, at: [1, 5]}
  - {id: h3, type: hall, at: [0, 6]}
  - {id: d2, type: room, at: [0, 7]}
  - {id: h8, type: hall, at: [-1, 7]}
edges:
  - [h0, j1]
  - [j1, r1]
  - [j1, h1]
  - [h1, j2]
  - [j2, r2]
  - [j2, h2]
  - [h2, j3]
  - [j3, r3]
  - [j3, h3]
  - [h3, d2]
  - [d2, h8]
"""

# An L-shaped corner and, beyond it, a T at the end of a hall.
CORNERS = """
name: corners
nodes:
  - {id: a0, type: hall, at: [0, 0]}
  - {id: a1, type: hall, at: [0, 1]}
  - {id: a2, type: hall, at: [0, 2]}
  - {id: a3, type: hall, at: [1, 2]}
  - {id: a4, type: junction, at: [2, 2]}
  - {id: a5, type: hall, at: [2, 3]}
  - {id: a6, type: hall, at: [2, 1]}
edges:
  - [a0, a1]
  - [a1, a2]
  - [a2, a3]
  - [a3, a4]
  - [a4, a5]
  - [a4, a6]
"""

ENGINES = {"direct": execute, "tree": run_compiled}


def world(text: str) -> Map:
    return Map.from_yaml(text, "test.yaml")


@pytest.fixture(params=sorted(ENGINES))
def run(request):
    engine = ENGINES[request.param]

    def _run(map_text: str, start: str, heading: str, program: str, step_limit: int = 200):
        return engine(read_program(program), Robot(world(map_text), start, heading), step_limit)

    return _run


def test_move_to(run):
    ahead = run(T_AND_CROSS, "r1", "N", "(move-to forward-loc)")
    assert (ahead.status, ahead.path, ahead.heading, ahead.steps) == ("success", ["r1", "h1"], "N", 1)
    assert run(T_AND_CROSS, "r1", "N", "(move-to current-loc)").steps == 0
    nowhere = run(T_AND_CROSS, "r1", "N", "(move-to left-loc)")
    assert (nowhere.status, nowhere.path, nowhere.steps) == ("failure", ["r1"], 0)
    turned = run(T_AND_CROSS, "j1", "N", "(move-to left-loc)")
    assert (turned.path, turned.heading, turned.steps) == (["j1", "h4"], "W", 1)


def test_turn_left_moves_forward_until_a_left_exists_then_faces_it(run):
    result = run(T_AND_CROSS, "r1", "N", "(turn-left)")
    assert (result.status, result.path, result.heading, result.steps) == ("success", ["r1", "h1", "h2", "j1"], "W", 4)
    blocked = run(T_AND_CROSS, "h5", "N", "(turn-left)")  # r3 ahead, then no forward and no left
    assert (blocked.status, blocked.path) == ("failure", ["h5", "r3"])


def test_do_until_tests_first(run):
    result = run(T_AND_CROSS, "r1", "N", "(do-until (exists forward-loc) (move-to left-loc))")
    assert (result.status, result.steps) == ("success", 0)  # the failing body never ran
    walked = run(T_AND_CROSS, "r1", "N", "(do-until (junction current-loc) (move-to forward-loc))")
    assert walked.path == ["r1", "h1", "h2", "j1"]
    failing_body = run(T_AND_CROSS, "r1", "N", "(do-until (room forward-loc) (move-to left-loc))")
    assert failing_body.status == "failure"


def test_verify(run):
    assert run(T_AND_CROSS, "h5", "N", "(verify (room forward-loc))").status == "success"
    assert run(T_AND_CROSS, "h1", "N", "(verify (room forward-loc))").status == "failure"


def test_junction3_and_junction4(run):
    assert run(T_AND_CROSS, "h2", "N", "(verify (junction3 forward-loc))").status == "success"
    assert run(T_AND_CROSS, "h2", "N", "(verify (junction4 forward-loc))").status == "failure"
    assert run(T_AND_CROSS, "h3", "N", "(verify (junction4 forward-loc))").status == "success"
    assert run(T_AND_CROSS, "r1", "N", "(do-until (junction4 current-loc) (move-to forward-loc))").path[-1] == "j2"
    assert run(T_AND_CROSS, "r1", "N", "(verify (junction left-loc))").status == "failure"  # nothing there


def test_take_uniq_exit(run):
    out = run(T_AND_CROSS, "r1", "S", "(take-uniq-exit)")  # the door is behind: it turns round and leaves
    assert (out.status, out.path, out.heading, out.steps) == ("success", ["r1", "h1"], "N", 1)
    assert run(THREE_JUNCTIONS, "d2", "N", "(take-uniq-exit)").status == "failure"  # a room with two doors
    assert run(T_AND_CROSS, "h1", "N", "(take-uniq-exit)").status == "failure"  # not a room


def test_turn_uniq_corner(run):
    corner = run(CORNERS, "a0", "N", "(turn-uniq-corner)")
    assert (corner.status, corner.path, corner.heading) == ("success", ["a0", "a1", "a2"], "E")
    tee = run(CORNERS, "a2", "E", "(turn-uniq-corner)")  # at the T both sides are open
    assert (tee.status, tee.path) == ("failure", ["a2", "a3", "a4"])


def test_boolean_logic_short_circuits(run):
    assert run(T_AND_CROSS, "r1", "N", "(or (move-to forward-loc) (move-to forward-loc))").path == ["r1", "h1"]
    assert run(T_AND_CROSS, "r1", "N", "(and (move-to left-loc) (move-to forward-loc))").path == ["r1"]
    assert run(T_AND_CROSS, "r1", "N", "(not (exists left-loc))").status == "success"


def test_do_n_times(run):
    assert run(T_AND_CROSS, "r1", "N", "(do-n-times 2 (move-to forward-loc))").path == ["r1", "h1", "h2"]
    zero = run(T_AND_CROSS, "r1", "N", "(do-n-times 0 (move-to left-loc))")
    assert (zero.status, zero.steps) == ("success", 0)


def test_design_examples(run):
    end_of_hall = "(do-sequentially (turn-left) (do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc)))"
    result = run(T_AND_CROSS, "r1", "N", end_of_hall)
    assert (result.status, result.path, result.heading) == ("success", ["r1", "h1", "h2", "j1", "h4"], "W")
    third_right = (
        "(do-sequentially (do-n-times 3 (do-sequentially (move-to forward-loc) (do-until (junction current-loc) (move-to forward-loc)))) (turn-right))"
    )
    result = run(THREE_JUNCTIONS, "h0", "N", third_right)
    assert (result.status, result.path, result.heading) == ("success", ["h0", "j1", "h1", "j2", "h2", "j3"], "E")
    room_right = "(do-sequentially (do-until (room right-loc) (move-to forward-loc)) (move-to right-loc))"
    assert run(THREE_JUNCTIONS, "h0", "N", room_right).path == ["h0", "j1", "r1"]


def test_the_step_limit_ends_loops_even_ones_that_only_turn(run):
    spin = run(T_AND_CROSS, "j2", "N", "(do-until (room current-loc) (do-sequentially (turn-left) (turn-right)))")
    assert spin.status == "failure" and spin.steps == 201
    assert spin.reason == "step limit exceeded: more than 200 moves and turns"
    short = run(T_AND_CROSS, "r1", "N", "(do-n-times 5 (move-to forward-loc))", step_limit=3)
    assert short.status == "failure" and short.path == ["r1", "h1", "h2", "j1", "h3"]


def test_a_loop_that_makes_no_progress_fails_at_once(run):
    result = run(T_AND_CROSS, "r1", "N", "(do-until (junction current-loc) (move-to current-loc))")
    assert result.status == "failure" and result.steps == 0
    assert result.reason == "the do-until at position 0 made no progress: its body neither moved nor turned"


def test_the_tree_moves_at_most_one_node_or_turn_per_tick():
    robot = Robot(world(T_AND_CROSS), "r1", "N")
    root = compile_program(read_program("(do-sequentially (turn-left) (move-to forward-loc) (move-to forward-loc))"), robot)
    root.setup_with_descendants()
    counts = []
    while root.status != py_trees.common.Status.SUCCESS:
        before = robot.actions
        for _ in root.tick():
            pass
        counts.append(robot.actions - before)
        assert len(counts) < 50
    assert max(counts) == 1 and sum(counts) == 6


def _random_program(rng: random.Random, depth: int = 0) -> str:
    loc = lambda: rng.choice(["current-loc", "forward-loc", "left-loc", "right-loc"])  # noqa: E731
    conditions = [
        lambda: f"(exists {loc()})",
        lambda: f"(room {loc()})",
        lambda: f"(hall {loc()})",
        lambda: f"(junction {loc()})",
        lambda: f"(junction3 {loc()})",
        lambda: f"(junction4 {loc()})",
    ]
    actions = [lambda: f"(move-to {loc()})", lambda: "(turn-left)", lambda: "(turn-right)", lambda: "(turn-uniq-corner)", lambda: "(take-uniq-exit)"]
    if depth > 2:
        return rng.choice(actions + conditions)()
    kind = rng.randrange(9)
    if kind == 0:
        return f"(do-sequentially {_random_program(rng, depth + 1)} {_random_program(rng, depth + 1)})"
    if kind == 1:
        return f"(do-until {rng.choice(conditions)()} {_random_program(rng, depth + 1)})"
    if kind == 2:
        return f"(do-n-times {rng.randrange(4)} {_random_program(rng, depth + 1)})"
    if kind == 3:
        return f"(or {_random_program(rng, depth + 1)} {_random_program(rng, depth + 1)})"
    if kind == 4:
        return f"(and {_random_program(rng, depth + 1)} {_random_program(rng, depth + 1)})"
    if kind == 5:
        return f"(not {_random_program(rng, depth + 1)})"
    if kind == 6:
        return f"(verify {rng.choice(conditions)()})"
    return rng.choice(actions)()


def test_the_tree_and_the_interpreter_agree_on_random_programs():
    rng = random.Random(11)
    generated = generate_map(150, seed=5)
    ids = sorted(generated.nodes)
    for _ in range(300):
        program = read_program(_random_program(rng))
        start, heading = rng.choice(ids), rng.choice("NESW")
        direct = execute(program, Robot(generated, start, heading), 60)
        tree = run_compiled(program, Robot(generated, start, heading), 60)
        assert (tree.status, tree.path, tree.heading, tree.steps) == (direct.status, direct.path, direct.heading, direct.steps), str(program)


def test_the_executors_never_touch_the_map():
    import inspect

    from groundling.plugins.actuators.navigator import compiler, interpreter

    for module in (compiler, interpreter):
        source = inspect.getsource(module)
        assert "maps" not in source and "Map" not in source, module.__name__
