"""`groundling rcl run` and the follow_directions tree, as a user runs them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import run_cli

EAST_TO_THE_END = "(do-sequentially (take-uniq-exit) (turn-left) (do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc)))"


def test_rcl_run_json(tmp_path):
    png = tmp_path / "path.png"
    result = run_cli("rcl", "run", "--map", "cs_building", "--start", "r201", "--heading", "S", "--program", EAST_TO_THE_END, "--json", "--show", str(png))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["status"] == "success" and report["heading"] == "E"
    assert report["path"][:3] == ["r201", "h1", "h2"] and report["path"][-1] == "h16"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rcl_run_from_a_file_and_a_failing_program(tmp_path):
    program = tmp_path / "p.rcl"
    program.write_text("(move-to forward-loc)\n")  # h1 is the west end of the hall
    result = run_cli("rcl", "run", "--map", "cs_building", "--start", "h1", "--heading", "W", "--file", str(program), "--json")
    assert result.returncode == 1
    assert json.loads(result.stdout.splitlines()[-1]) == {"status": "failure", "path": ["h1"], "heading": "W", "steps": 0, "reason": "the program failed"}


@pytest.mark.parametrize(
    "args, reason",
    [
        (("--program", "(turn-left"), "--program: position 10: expected ')' to close '(' at position 0"),
        (("--program", "(turn-lft)"), "--program: position 0: unknown term 'turn-lft'; did you mean 'turn-left'?"),
        (("--program", "(move-to (turn-left))"), "--program: position 9: move-to expects a loc, got t (turn-left)"),
        (("--program", "(do-until (turn-left))"), "--program: position 0: do-until takes 2 arguments, got 1"),
    ],
)
def test_bad_programs_are_bad_input(args, reason):
    result = run_cli("rcl", "run", "--map", "cs_building", "--start", "h1", "--heading", "E", *args)
    assert result.returncode == 2
    assert result.stderr.strip() == f"groundling: error: {reason}"


def test_bad_start_heading_and_maps_are_bad_input(tmp_path):
    base = ("rcl", "run", "--program", "(turn-left)")
    heading = run_cli(*base, "--map", "cs_building", "--start", "h1", "--heading", "up")
    assert heading.returncode == 2 and "heading must be one of N, E, S, W, not 'up'" in heading.stderr
    start = run_cli(*base, "--map", "cs_building", "--start", "h99", "--heading", "N")
    assert start.returncode == 2 and "no start node 'h99'" in start.stderr
    diagonal = tmp_path / "diag.yaml"
    diagonal.write_text("name: d\nnodes:\n  - {id: a, type: hall, at: [0, 0]}\n  - {id: b, type: hall, at: [1, 1]}\nedges:\n  - [a, b]\n")
    bad = run_cli(*base, "--map", str(diagonal), "--start", "a", "--heading", "N")
    assert bad.returncode == 2 and "which are not grid neighbours" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    duplicate = tmp_path / "dup.yaml"
    duplicate.write_text("name: d\nnodes:\n  - {id: a, type: hall, at: [0, 0]}\n  - {id: a, type: hall, at: [0, 1]}\n")
    bad = run_cli(*base, "--map", str(duplicate), "--start", "a", "--heading", "N")
    assert bad.returncode == 2 and f"{duplicate.name}:4:" in bad.stderr
    missing = run_cli(*base, "--map", "no-such-map", "--start", "a", "--heading", "N")
    assert missing.returncode == 2 and "no-such-map: no such map file or shipped map" in missing.stderr


def test_follow_directions_runs_a_program_from_the_blackboard():
    program = "(do-sequentially (take-uniq-exit) (turn-left) (do-until (junction current-loc) (move-to forward-loc)))"
    result = run_cli("run", "follow_directions", "--set", f"/task/program={program}", "--json", "--rate", "0")
    assert result.returncode == 0, result.stderr
    assert "robot: Done. I went ['r201', 'h1'," in result.stdout
    nodes = json.loads(result.stdout.splitlines()[-1])["nodes"]
    assert any(n["name"] == "navigator.follow" and n["status"] == "success" for n in nodes)
    assert any(n["name"] == "rcl program" for n in nodes)  # the program ran as a live subtree


def test_follow_directions_parses_english_with_the_installed_parser():
    result = run_cli("run", "follow_directions", "--set", "/task/instruction=take the third right", "--json", "--rate", "0")
    nodes = {n["name"]: n["status"] for n in json.loads(result.stdout.splitlines()[-1])["nodes"]}
    assert nodes["navigator.parse"] == "success"
    assert "robot: Following: (" in result.stdout  # a parsed program, whatever the robot then made of it


def test_follow_directions_without_a_parser_says_so():
    result = run_cli("run", "follow_directions", "--set", "/task/instruction=go left", "-p", "no:rcl", "--rate", "0")
    assert result.returncode == 1
    assert "no parser plugin for RCL is installed" in result.stderr


def test_navigator_parse_runs_on_the_worker_and_writes_the_blackboard_only_on_the_tick():
    import threading
    import time

    import py_trees
    from py_trees.common import Access, Status

    from groundling.hookspecs import ParseResult
    from groundling.plugins.actuators.navigator.plugin import Follow, Parse

    release, asked = threading.Event(), []

    class Runtime:
        def __init__(self) -> None:
            self.objects: dict = {}

        def shared(self, key, make):
            return self.objects.setdefault(key, make())

        def parse(self, text, target, nbest):
            asked.append((text, target, threading.current_thread().name))
            release.wait(10)
            return [ParseResult("(turn-left)", 0.9)]

    runtime = Runtime()
    writer = py_trees.blackboard.Client(name="test")
    writer.register_key(key="/test/instruction", access=Access.WRITE)
    writer.register_key(key="/test/program", access=Access.READ)
    writer.set("/test/instruction", "turn left")
    step = Parse("parse", text_key="/test/instruction", program_key="/test/program")
    assert step.bb.remappings.keys() == {"/test/instruction", "/test/program"}  # both keys declared on its client
    assert "/test/instruction" in step.bb.read and "/test/program" in step.bb.write
    step.setup(runtime=runtime)
    try:
        step.tick_once()
        assert step.status == Status.RUNNING and not writer.exists("/test/program")
        release.set()
        deadline = time.monotonic() + 10
        while step.status == Status.RUNNING and time.monotonic() < deadline:
            time.sleep(0.01)
            step.tick_once()
        assert step.status == Status.SUCCESS and writer.get("/test/program") == "(turn-left)"
        assert asked[0][:2] == ("turn left", "rcl") and asked[0][2] != threading.current_thread().name  # parsed on the worker
    finally:
        runtime.objects["groundling.worker"].close()
        writer.unregister(clear=True)
        step.bb.unregister(clear=True)
    follow = Follow("follow", program_key="/test/p", map_key="/test/m", start_key="/test/s", heading_key="/test/h", path_key="/test/path")
    assert follow.bb.read == {"/test/p", "/test/m", "/test/s", "/test/h"} and follow.bb.write == {"/test/path"}
    follow.bb.unregister(clear=True)


def test_rcl_run_takes_a_sail_maze_and_its_landmark_terms():
    maze = str(Path(__file__).parent / "data" / "sail" / "landmark-maze.xml")
    program = "(do-sequentially (face left-loc) (do-until (item current-loc :sofa) (move-to forward-loc)))"
    result = run_cli("rcl", "run", "--map", maze, "--start", "1,1", "--heading", "N", "--program", program, "--json")
    assert result.returncode == 1  # heading W from 1,1 the hall ends at 0,1: no sofa there, the walk fails at the wall
    assert json.loads(result.stdout.splitlines()[-1])["path"] == ["1,1", "0,1"]
    program = "(do-until (item current-loc :sofa) (move-to forward-loc))"
    result = run_cli("rcl", "run", "--map", maze, "--start", "2,0", "--heading", "W", "--program", program, "--json")
    assert result.returncode == 0 and json.loads(result.stdout.splitlines()[-1])["path"] == ["2,0", "1,0", "0,0"]
