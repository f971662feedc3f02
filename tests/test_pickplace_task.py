"""The pick-and-place task's choices and words (no simulator), the selection corpus, and one run end to end (slow)."""

from __future__ import annotations

import json
import random
import types
from pathlib import Path

import numpy as np
import pytest

from groundling.plugins.actuators.pickplace.evaluation.selection_corpus import cases_for, target_of
from groundling.plugins.actuators.pickplace.task import PickPlaceTask, SeenObject
from groundling.plugins.actuators.simarm.tabletop_scenes import Scene, SceneObject, generate_scene
from groundling.plugins.parsers.attributes.logical_forms import read_lf
from groundling.vocabulary import COLORS, SHAPES

REPO = Path(__file__).resolve().parents[1]


def believed(color: str, shape: str, xy: tuple[float, float]) -> SeenObject:
    def peaked(names, value):
        return {n: 0.93 if n == value else 0.07 / (len(names) - 1) for n in names}

    segment = types.SimpleNamespace(centroid=np.array([xy[0], xy[1], 0.02]), top_z=0.04, yaw=0.0, extent=(0.04, 0.04))
    return SeenObject(segment, {"color": peaked(COLORS, color), "shape": peaked(SHAPES, shape)})


def task_seeing(*objects: SeenObject, readings: dict[str, str]) -> tuple[PickPlaceTask, list[str]]:
    said: list[str] = []
    parse = lambda text, nbest: [(read_lf(readings[text]), 1.0)] if text in readings else []  # noqa: E731
    task = PickPlaceTask(types.SimpleNamespace(), say=said.append, parse=parse)  # type: ignore[arg-type]
    task.seen = list(objects)
    return task, said


def test_the_red_cubes_are_chosen_and_said():
    task, said = task_seeing(believed("red", "cube", (0.4, 0.0)), believed("blue", "cube", (0.5, 0.0)), believed("red", "cube", (0.45, 0.1)),
                             readings={"put the red cubes in the bin": "lambda x. color(x, red) & shape(x, cube)"})
    assert task.understand("put the red cubes in the bin")
    assert task.queue == [0, 2] and said == ["I'll put the red cube and red cube in the bin."]


def test_a_description_of_nothing_present_moves_nothing_and_says_so():
    task, said = task_seeing(believed("red", "cube", (0.4, 0.0)), readings={"put the purple one in the bin": "lambda x. color(x, purple)"})
    assert not task.understand("put the purple one in the bin")
    assert task.queue == [] and said == ["I can't find the purple one on the table."]
    assert not task.put_next() or task.queue == []  # nothing to move


def test_a_sentence_with_no_reading_is_said_to_be_not_understood():
    task, said = task_seeing(believed("red", "cube", (0.4, 0.0)), readings={})
    assert not task.understand("flibber the wug")
    assert said == ['I don\'t understand "flibber the wug".']


class _LookingAgain(PickPlaceTask):
    """A task whose second look sees ``after`` (the camera and the segmenter are tested elsewhere)."""

    after: list[SeenObject] = []

    def perceive(self, frame):
        return list(self.after)


def checked(before: list[SeenObject], chosen_text: str, lf: str, after: list[SeenObject]) -> tuple[bool, list[str]]:
    said: list[str] = []
    arm = types.SimpleNamespace(tuck=lambda **k: True, request_frame=lambda *a, **k: None)
    task = _LookingAgain(arm, say=said.append, parse=lambda text, nbest: [(read_lf(lf), 1.0)])  # type: ignore[arg-type]
    task.after = after
    task.seen = before
    assert task.understand(chosen_text)
    return task.check(), said[1:]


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
    assert said == ["I see a green ball on the table that was not there before and the red cube still on the table and "
                    "the blue cube gone from the table."]


def test_targets_follow_the_words_of_the_scene():
    scene = Scene([SceneObject("o1", "cube", "red", (0.0, 0.0)), SceneObject("o2", "ball", "red", (0.1, 0.0)),
                   SceneObject("o3", "cube", "blue", (0.0, 0.1))])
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


@pytest.mark.slow
def test_tabletop_run_puts_the_named_objects_in_the_bin_and_nothing_else(tmp_path: Path):
    from groundling.plugins.actuators.pickplace.evaluation.runs import run_tabletop
    from groundling.plugins.actuators.simarm.tabletop_scenes import save_scene

    scene = Scene([SceneObject("o1", "cube", "red", (0.02, 0.05)), SceneObject("o2", "cylinder", "blue", (0.10, -0.05)),
                   SceneObject("o3", "cube", "red", (-0.06, 0.12)), SceneObject("o4", "ball", "green", (0.08, 0.15))])
    save_scene(scene, tmp_path / "red_cubes.json")
    report = run_tabletop(tmp_path / "red_cubes.json", "put the red cubes in the bin")
    assert sorted(report["selected"]) == ["o1", "o3"]
    assert sorted(report["in_bin"]) == ["o1", "o3"], report
