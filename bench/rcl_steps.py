"""RCL execution speed on a 10,000-node generated map: the direct executor and the behaviour tree.

A left-hand wall follower — at each step go left if there is a left, else
ahead, else right, else out of a dead-end room — keeps the robot moving over
the map; every move or turn is one step. ``steps_per_second`` is the direct
interpreter (:mod:`groundling.plugins.actuators.navigator.interpreter`),
``tree_steps_per_second`` the same program compiled to py_trees and ticked
one action per tick. Both run from the same starts for about the same number
of steps; ``tree_ratio`` is their quotient. Target: steps_per_second >= 20,000.

Run from the repository root: ``python bench/rcl_steps.py``; the last line of
standard output is one JSON object.
"""

from __future__ import annotations

import json
import random
import sys
import time

from groundling.plugins.actuators.navigator.compiler import run_compiled
from groundling.plugins.actuators.navigator.generator import generate_map
from groundling.plugins.actuators.navigator.interpreter import execute
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.parsers.rcl.language import read_program

NODES = 10_000
WANDER = "(do-n-times {n} (or (move-to left-loc) (or (move-to forward-loc) (or (move-to right-loc) (take-uniq-exit)))))"
TARGET_STEPS = 200_000
PER_RUN = 20_000


def measure(engine, world, program, target_steps: int, seed: int) -> tuple[int, float, int]:
    """Run from seeded random starts until ``target_steps`` steps are done: (steps, seconds, runs).

    The wanderer stops where no way on is left (a dead-end hall), so many
    short runs add up; both engines see the same sequence of starts.
    """
    rng = random.Random(seed)
    ids = sorted(world.nodes)
    steps, seconds, runs = 0, 0.0, 0
    while steps < target_steps:
        robot = Robot(world, rng.choice(ids), rng.choice("NESW"))
        began = time.perf_counter()
        outcome = engine(program, robot, PER_RUN * 4)
        seconds += time.perf_counter() - began
        steps += outcome.steps
        runs += 1
    return steps, seconds, runs


def main() -> int:
    began = time.perf_counter()
    world = generate_map(NODES, seed=1)
    print(f"generated a {NODES}-node map in {time.perf_counter() - began:.2f} s", file=sys.stderr)
    program = read_program(WANDER.format(n=PER_RUN))
    direct_steps, direct_s, runs = measure(execute, world, program, TARGET_STEPS, seed=3)
    print(f"direct: {direct_steps} steps in {direct_s:.2f} s over {runs} runs", file=sys.stderr)
    tree_steps, tree_s, tree_runs = measure(run_compiled, world, program, TARGET_STEPS // 4, seed=3)
    print(f"tree: {tree_steps} steps in {tree_s:.2f} s over {tree_runs} runs", file=sys.stderr)
    direct_rate = direct_steps / direct_s
    tree_rate = tree_steps / tree_s
    print(
        json.dumps(
            {
                "steps_per_second": round(direct_rate),
                "tree_steps_per_second": round(tree_rate),
                "tree_ratio": round(tree_rate / direct_rate, 3),
                "steps": direct_steps,
                "tree_steps": tree_steps,
                "nodes": NODES,
                "target_met": direct_rate >= 20_000,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
