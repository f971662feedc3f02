"""The SAIL corpus's world and the parser learned from demonstrations, on a small corpus of ours (tests/sail_corpus.py).

The real corpus (GPL-2.0) is never read here: its figures come from ``groundling eval sail --data DIR`` (docs/sail.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sail_corpus import MAPS, write_corpus

from groundling.plugins.actuators.navigator.maps import MapError
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.actuators.navigator.sail.corpus import CorpusError, load_corpus, read_examples, sentences
from groundling.plugins.actuators.navigator.sail.maps import parse_sail_map, read_sail_map
from groundling.plugins.parsers.rcl.demonstrations.evaluation import calibration, development_split, fit_maps, instructor, leave_one_map_out, pose_spec
from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser, Instruction
from groundling.plugins.parsers.rcl.language import to_text

MAZE = Path(__file__).parent / "data" / "sail" / "landmark-maze.xml"


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_corpus(tmp_path_factory.mktemp("sail"), n_per_map=60, seed=0)


@pytest.fixture(scope="module")
def trained(corpus_dir: Path) -> tuple[object, DemonstrationParser]:
    corpus = load_corpus(corpus_dir)
    return corpus, fit_maps(corpus, ["Grid", "Jelly"], {"epochs": 6})


# -- the world ------------------------------------------------------------------------------


def test_a_sail_map_reads_with_its_landmarks_and_the_corpus_headings():
    sail = read_sail_map(MAZE)
    m = sail.map
    assert sail.name == "Landmarks" and len(m) == 11 and m.free_turns
    assert m.nodes["0,0"].item == "sofa" and sail.places["2"] == "1,1"
    assert m.nodes["1,1"].type == "junction" and m.shape("1,1") == "four" and m.shape("3,1") == "corner" and m.shape("0,0") == "dead-end"
    assert sail.cell("3,2") == (3, 2)
    # heading 90 moves x + 1; at heading 180 (y + 1) a person's left is 90, as the corpus's own moves say
    robot = Robot(m, "0,0", sail.compass(90))
    assert robot.move("forward") and sail.cell(robot.node) == (1, 0)
    robot = Robot(m, "1,0", sail.compass(180))
    assert robot.face("left") and sail.degrees(robot.heading) == 90
    view = Robot(m, "1,1", sail.compass(270)).view()
    hall = view.hall("forward")
    assert hall is not None and (hall.floor, hall.wall) == ("blue", "butterfly")
    assert view.current.item == "easel" and view.hall("right") is not None and view.hall("right").floor == "wood"  # type: ignore[union-attr]
    # facing a wall is allowed in the maze; the items down a hall are seen
    robot = Robot(m, "0,0", sail.compass(0))
    assert robot.face("left") and Robot(m, "0,0", sail.compass(90)).view().down_hall["forward"] == ("lamp", "hatrack")


def test_a_misspelt_axis_is_inferred_and_bad_maps_are_refused_in_one_line(tmp_path: Path):
    text = MAZE.read_text().replace('yminus="0"', 'yminux="0"')
    assert parse_sail_map(text).compass(0) == "N"
    bad = {
        "<map": "not well-formed XML",
        '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]><map name="x">&b;</map>': "refused",
        MAZE.read_text().replace('node1="0,0"', 'node1="9,9"', 1): "names no node at 9,9",
        MAZE.read_text().replace('x="0" y="0"', 'x="zero" y="0"', 1): "x must be an integer",
        MAZE.read_text().replace('xplus="90"', 'xplus="45"'): "each axis needs its own heading",
        MAZE.read_text().replace('<node x="3" y="2" item="" />', '<node x="3" y="2" item="" /><node x="3" y="2" item="" />'): "duplicate node",
        "<examples/>": "root element is <map>",
    }
    for text, message in bad.items():
        with pytest.raises(MapError, match=message) as caught:
            parse_sail_map(text, "m.xml")
        assert "\n" not in str(caught.value)
    big = tmp_path / "big.xml"
    big.write_bytes(b" " * (2 << 20))
    with pytest.raises(MapError, match="at most"):
        read_sail_map(big)


def test_examples_read_with_their_paths_and_mistakes_are_one_line(corpus_dir: Path, tmp_path: Path):
    singles = read_examples(corpus_dir / "SingleSentence.xml")
    assert singles and all(e.map in MAPS and e.text and e.path for e in singles)
    first = singles[0]
    assert first.start[2] == -1 and first.paragraph == first.id.split("-")[0]
    assert sentences("Turn left. Go forward two!  then stop.\n at the sofa") == ["Turn left.", "Go forward two!", "then stop.", "at the sofa"]
    for path, message in (("[(1, 2)]", "a pose is"), ("[(1, 2, 45)]", "heading 45"), ("__import__('os')", "a path is"), ("[]", "non-empty")):
        bad = tmp_path / "bad.xml"
        bad.write_text(f'<examples><example id="1" map="Grid"><instruction>go</instruction><path>{path}</path></example></examples>')
        with pytest.raises(CorpusError, match=message) as caught:
            read_examples(bad)
        assert "\n" not in str(caught.value)
    with pytest.raises(CorpusError, match="no such directory"):
        load_corpus(tmp_path / "absent")


# -- learning from demonstrations ------------------------------------------------------------


def test_the_parser_learns_from_paths_alone_and_follows_a_map_it_never_saw(trained: tuple[object, DemonstrationParser]):
    corpus, model = trained
    sail = corpus.maps["L"]  # type: ignore[attr-defined]
    tests = [e for e in corpus.single if e.map == "L" and e.start[2] != -1]  # type: ignore[attr-defined]
    right = 0
    for e in tests:
        best = model.read(Instruction(e.text, sail.map, pose_spec(sail, e.start)), nbest=1)
        right += bool(best) and sail.cell(best[0].end[0]) == e.end[:2] and sail.degrees(best[0].end[1]) == e.end[2]
    assert len(tests) >= 30 and right / len(tests) >= 0.75, (right, len(tests))
    # a sentence it never saw, of words it learned
    start = ("1,1", sail.compass(90))
    best = model.read(Instruction("walk 2 blocks", sail.map, start), nbest=3)
    assert best and sail.cell(best[0].end[0]) == (3, 1) and best[0].end[1] == "E"  # two segments on, the way it faces
    assert 0.0 < best[0].probability <= 1.0 and sum(r.probability for r in best) <= 1.0 + 1e-9
    assert best[0].certain and best[0].ends == (best[0].end,)


def test_the_model_file_reads_back_the_same_readings_and_damage_is_refused(trained: tuple[object, DemonstrationParser], tmp_path: Path):
    corpus, model = trained
    path = tmp_path / "sail.npz"
    model.save(path)
    again = DemonstrationParser.load(path)
    sail = corpus.maps["L"]  # type: ignore[attr-defined]
    x = Instruction("turn left and go forward one", sail.map, ("1,1", "N"))
    assert [to_text(r.program) for r in again.read(x)] == [to_text(r.program) for r in model.read(x)]
    assert again.info_["trained_on"] == ["Grid", "Jelly"]
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="cannot load the model") as caught:
        DemonstrationParser.load(path)
    assert "\n" not in str(caught.value)


def test_the_development_split_holds_out_instructors_and_refuses_an_empty_side(corpus_dir: Path):
    corpus = load_corpus(corpus_dir)
    assert {instructor(e) for e in corpus.single} == {"Grid.txt", "Jelly.txt", "L.txt"}  # our corpus: one "instructor" per map
    result = development_split(corpus, {"epochs": 2}, maps=("Grid", "Jelly"), held_out=("Jelly.txt",))
    assert result["n_single"] == sum(e.map == "Jelly" for e in corpus.single) and result["n_train"] == sum(e.map == "Grid" for e in corpus.single)
    assert 0.0 <= result["single"] <= result["single_position"] <= 1.0
    with pytest.raises(ValueError, match="needs sentences"):
        development_split(corpus, {"epochs": 1}, held_out=("nobody",))


def test_calibration_bins_agree_with_what_they_hold():
    result = calibration([(0.9, True)] * 9 + [(0.9, False)] + [(0.2, False)] * 8 + [(0.2, True)] * 2)
    assert result["ece"] == pytest.approx(0.0, abs=1e-9)
    deciles = result["deciles"]
    assert sum(d["n"] for d in deciles) == 20 and sum(d["accuracy"] * d["n"] for d in deciles) == pytest.approx(11)
    assert [d["confidence"] for d in deciles] == sorted(d["confidence"] for d in deciles)
    assert deciles[0]["accuracy"] <= 0.5 <= deciles[-1]["accuracy"]
    assert calibration([(1.0, False)])["ece"] == pytest.approx(1.0)


@pytest.mark.slow
def test_leave_one_map_out_reports_every_fold(corpus_dir: Path):
    result = leave_one_map_out(load_corpus(corpus_dir), {"epochs": 3})
    assert set(result["per_map"]) == {"Grid", "Jelly", "L"}
    assert result["n_single"] == sum(r["n_single"] for r in result["per_map"].values())
    assert 0.5 <= result["single_position"] <= 1.0 and result["single"] <= result["single_position"]
    assert result["paragraph_heading"] <= result["paragraph"]
    assert np.isfinite(result["calibration"]["ece"])


# -- the commands --------------------------------------------------------------------------


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundling.cli.main", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_train_then_follow_on_the_command_line(corpus_dir: Path, tmp_path: Path):
    model = tmp_path / "m.npz"
    done = _run("train", "sail", "--data", str(corpus_dir), "--maps", "Grid,Jelly", "--out", str(model), "--epochs", "3", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1])["maps"] == ["Grid", "Jelly"]
    png = tmp_path / "path.png"
    done = _run(
        "sail",
        "follow",
        "--data",
        str(corpus_dir),
        "--map",
        "L",
        "--start",
        "1,1,90",
        "--say",
        "go forward one",
        "--model",
        str(model),
        "--show",
        str(png),
        "--json",
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["status"] == "success" and result["path"][0] == [1, 1] and result["end"][:2] == result["path"][-1]
    assert result["rcl"] and result["nbest"][0]["rcl"] == result["rcl"] and 0 < result["probability"] <= 1
    assert png.stat().st_size > 0
    bad = _run("sail", "follow", "--data", str(corpus_dir), "--map", "L", "--start", "9,9,90", "--say", "go", "--model", str(model))
    assert bad.returncode == 2 and "not a node of map L" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    bad = _run("eval", "sail", "--data", str(tmp_path / "nothing"))
    assert bad.returncode == 2 and "no such directory" in bad.stderr
