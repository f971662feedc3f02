"""The pick-and-place task's choices and words from beliefs (no simulator), its behaviours on a blackboard, the selection corpus, and one run end to end (slow)."""

from __future__ import annotations

import json
import random
import types
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from groundling.beliefs import ObjectHypothesis, ObjectsBelief
from groundling.plugins.actuators.pickplace.behaviours import Select
from groundling.plugins.actuators.pickplace.evaluation.selection_corpus import SPLITS, HeldOut, cases_for, target_of
from groundling.plugins.actuators.pickplace.task import PickPlaceTask
from groundling.plugins.actuators.simarm.tabletop_scenes import Scene, SceneObject, generate_scene
from groundling.plugins.parsers.attributes.corpus import SHAPE_NOUNS
from groundling.plugins.parsers.attributes.logical_forms import read_lf
from groundling.vocabulary import COLORS, SHAPES

REPO = Path(__file__).resolve().parents[1]


def believed(color: str, shape: str, xy: tuple[float, float], object_id: str = "") -> ObjectHypothesis:
    def peaked(names, value):
        return {n: 0.93 if n == value else 0.07 / (len(names) - 1) for n in names}

    return ObjectHypothesis(
        object_id or f"{color}-{shape}-{xy}",
        np.array([xy[0], xy[1], 0.02]),
        0.0,
        np.array([0.04, 0.04, 0.04]),
        np.zeros((4, 2)),
        {"color": peaked(COLORS, color), "shape": peaked(SHAPES, shape)},
    )


def table(*objects: ObjectHypothesis) -> ObjectsBelief:
    return ObjectsBelief(stamp=1.0, camera="shoulder", objects=tuple(objects))


def task_reading(readings: dict[str, str]) -> tuple[PickPlaceTask, list[str]]:
    said: list[str] = []
    parse = lambda text, nbest: [(read_lf(readings[text]), 1.0)] if text in readings else []  # noqa: E731
    return PickPlaceTask(types.SimpleNamespace(), say=said.append, parse=parse), said


def test_the_red_cubes_are_chosen_and_said():
    task, said = task_reading({"put the red cubes in the bin": "lambda x. color(x, red) & shape(x, cube)"})
    belief = table(believed("red", "cube", (0.4, 0.0), "a"), believed("blue", "cube", (0.5, 0.0), "b"), believed("red", "cube", (0.45, 0.1), "c"))
    assert task.understand("put the red cubes in the bin", belief)
    assert task.selected == ("a", "c") and said == ["I'll put the red cube and red cube in the bin."]
    assert task.next_id(task.selected) == "a"


def test_a_description_of_nothing_present_moves_nothing_and_says_so():
    task, said = task_reading({"put the purple one in the bin": "lambda x. color(x, purple)"})
    assert not task.understand("put the purple one in the bin", table(believed("red", "cube", (0.4, 0.0))))
    assert task.selected == () and said == ["I can't find the purple one on the table."]
    assert task.next_id(task.selected) is None  # nothing to move


def test_a_sentence_with_no_reading_is_said_to_be_not_understood():
    task, said = task_reading({})
    assert not task.understand("flibber the wug", table(believed("red", "cube", (0.4, 0.0))))
    assert said == ['I don\'t understand "flibber the wug".']


def checked(before: list[ObjectHypothesis], chosen_text: str, lf: str, after: list[ObjectHypothesis]) -> tuple[bool, list[str]]:
    task, said = task_reading({chosen_text: lf})
    assert task.understand(chosen_text, table(*before))
    return task.check(table(*after)), said[1:]


def test_check_passes_when_the_chosen_are_gone_and_a_nudged_neighbour_is_still_there():
    before = [believed("red", "cube", (0.40, 0.0)), believed("orange", "ball", (0.45, 0.0))]
    ok, said = checked(before, "the red cube", "lambda x. color(x, red) & shape(x, cube)", [believed("orange", "ball", (0.47, 0.03))])
    assert ok and said == ["Done."]


def test_check_names_what_is_left_gone_or_new():
    before = [believed("red", "cube", (0.40, 0.0)), believed("orange", "ball", (0.45, 0.1)), believed("blue", "cube", (0.5, -0.1))]
    after = [believed("red", "cube", (0.41, 0.0)), believed("orange", "ball", (0.30, -0.2)), believed("green", "ball", (0.5, 0.2))]
    ok, said = checked(before, "the red cube", "lambda x. color(x, red) & shape(x, cube)", after)
    assert not ok
    # the orange ball knocked 34 cm away is still the orange ball; nothing green was there before
    assert said == ["I see a green ball on the table that was not there before and the red cube still on the table and the blue cube gone from the table."]


class _Runtime:
    """What a behaviour asks of the runtime: one shared object per key."""

    def __init__(self, **shared: object) -> None:
        self.objects = dict(shared)

    def shared(self, key, factory):
        if key not in self.objects:
            self.objects[key] = factory()
        return self.objects[key]


def test_select_reads_beliefs_declares_its_keys_and_writes_only_on_the_tick():
    py_trees.blackboard.Blackboard.clear()
    task, _ = task_reading({"the red ones": "lambda x. color(x, red)"})
    step = Select("select")
    assert {"/task/text", "/beliefs/objects"} <= set(step.bb.read) and set(step.bb.write) == {"/task/selected"}
    writer = py_trees.blackboard.Client(name="test")
    for key in ("/task/text", "/beliefs/objects"):
        writer.register_key(key=key, access=py_trees.common.Access.WRITE)
    writer.set("/task/text", "the red ones")
    writer.set(
        "/beliefs/objects",
        table(believed("red", "cube", (0.4, 0.0), "a"), believed("blue", "ball", (0.5, 0.0), "b"), believed("red", "ball", (0.45, 0.1), "c")),
    )
    step.setup(runtime=_Runtime(**{"pickplace.task": task, "pickplace.worker": _Inline()}))
    step.initialise()
    assert not py_trees.blackboard.Blackboard.exists("/task/selected")  # the work ran; the tick has not published yet
    assert step.update() == Status.SUCCESS
    assert py_trees.blackboard.Blackboard.get("/task/selected") == ["a", "c"]
    py_trees.blackboard.Blackboard.clear()


class _Inline:
    """A worker that runs the work at once (the threading is tested with the core's ThreadedStep)."""

    def submit(self, fn, *args):
        import concurrent.futures

        future: concurrent.futures.Future = concurrent.futures.Future()
        future.set_result(fn(*args))
        return future

    def close(self) -> None:
        pass


def test_targets_follow_the_words_of_the_scene():
    scene = Scene([SceneObject("o1", "cube", "red", (0.0, 0.0)), SceneObject("o2", "ball", "red", (0.1, 0.0)), SceneObject("o3", "cube", "blue", (0.0, 0.1))])
    assert target_of(read_lf("lambda x. color(x, red)"), scene.objects) == ["o1", "o2"]
    assert target_of(read_lf("all - (lambda x. shape(x, cube))"), scene.objects) == ["o2"]
    assert target_of(read_lf("(lambda x. color(x, blue)) | (lambda x. shape(x, ball))"), scene.objects) == ["o2", "o3"]


def test_cases_are_seeded_and_mostly_name_something_present():
    scene = generate_scene(7003)
    first, again = cases_for(scene, random.Random(1)), cases_for(scene, random.Random(1))
    assert first == again and len(first) == 6
    ids = {o.id for o in scene.objects}
    assert all(set(c["target"]) <= ids for c in first)


def test_the_shipped_selection_corpus_has_at_least_500_cases_on_existing_scenes():
    path = REPO / "data" / "tabletop" / "selection" / "cases.jsonl"
    cases = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    assert len(cases) >= 500
    assert len({c["text"] for c in cases}) > 0.8 * len(cases)  # varied phrasing
    assert all((path.parent / c["scene"]).exists() for c in cases)
    assert 0 < sum(not c["target"] for c in cases) < 0.2 * len(cases)


def test_every_shipped_selection_sentence_is_held_out_from_the_parsers_training():
    held_out = HeldOut.shipped()
    for file in SPLITS:
        for line in (REPO / "data" / "tabletop" / "selection" / file).read_text(encoding="utf-8").splitlines():
            case = json.loads(line)
            words = set(case["text"].replace(",", " ").split())
            # when the phrasing is not new, the sentence names a held-out pair's colour and one of its shape's nouns
            assert held_out.phrasing(case["text"]) or any(
                colour in words and words & {w for forms in SHAPE_NOUNS[shape] for w in forms} for colour, shape in held_out.combinations
            ), case


def test_validation_and_test_splits_are_on_different_scenes():
    scenes = {file: {json.loads(line)["scene"] for line in (REPO / "data" / "tabletop" / "selection" / file).read_text().splitlines()} for file in SPLITS}
    assert len(scenes) == 2 and not set.intersection(*scenes.values())


def test_the_generator_writes_the_shipped_selection_corpus_again_byte_for_byte(tmp_path: Path):
    from groundling.plugins.actuators.pickplace.evaluation.selection_corpus import lines_for
    from groundling.plugins.actuators.simarm.tabletop_scenes import save_scene

    shipped = REPO / "data" / "tabletop" / "selection"
    held_out = HeldOut.shipped()
    for file, (seeds, seed) in SPLITS.items():
        scenes, lines = lines_for(seeds, seed, held_out=held_out)
        assert "\n".join(lines) + "\n" == (shipped / file).read_text(encoding="utf-8"), file
        for name, scene in scenes.items():
            save_scene(scene, tmp_path / "s.json")
            assert (tmp_path / "s.json").read_bytes() == (shipped / name).read_bytes(), name


@pytest.mark.slow
def test_tabletop_run_puts_the_named_objects_in_the_bin_and_nothing_else(tmp_path: Path):
    from groundling.plugins.actuators.pickplace.evaluation.runs import run_tabletop
    from groundling.plugins.actuators.simarm.tabletop_scenes import save_scene

    scene = Scene(
        [
            SceneObject("o1", "cube", "red", (0.02, 0.05)),
            SceneObject("o2", "cylinder", "blue", (0.10, -0.05)),
            SceneObject("o3", "cube", "red", (-0.06, 0.12)),
            SceneObject("o4", "ball", "green", (0.08, 0.15)),
        ]
    )
    save_scene(scene, tmp_path / "red_cubes.json")
    report = run_tabletop(tmp_path / "red_cubes.json", "put the red cubes in the bin")
    assert sorted(report["selected"]) == ["o1", "o3"]
    assert sorted(report["in_bin"]) == ["o1", "o3"], report
