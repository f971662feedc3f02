"""The pick-and-place tree's behaviours: each step of :class:`~.task.PickPlaceTask` as a py_trees leaf.

Steps run on the task's worker thread (:class:`~groundling.trees.threaded.ThreadedStep`),
so a pick that takes seconds never blocks a tick; a step interrupted mid-pick
(a timeout, a cancelled task, SIGTERM) aborts the arm, so the pick's moves fail
at once and the arm holds where it is. The task is one object per
runtime (``runtime.shared("pickplace.task")``), made on first use with the
runtime's arm, its dialogue plugins for speech and its parser plugins for
the description (target ``attributes``); an evaluation may put its own there
first.
"""

from __future__ import annotations

import typing

import py_trees

from groundling.plugins.actuators.arm.steps import AbortsArm
from groundling.plugins.actuators.pickplace.task import PickPlaceTask, TaskSettings
from groundling.trees.threaded import ThreadedStep

__all__ = ["BEHAVIOURS", "TASK_KEY", "parser_of", "task_of"]

TASK_KEY = "pickplace.task"
WORKER_KEY = "pickplace.worker"


def parser_of(runtime: typing.Any) -> typing.Callable[[str, int], list[tuple[typing.Any, float]]]:
    """The runtime's parser plugins for descriptions, answering ``[(Description, probability)]``."""
    from groundling.plugins.parsers.attributes.logical_forms import read_lf

    def parse(text: str, nbest: int) -> list[tuple[typing.Any, float]]:
        out = []
        for result in runtime.parse(text, target="attributes", nbest=nbest):
            try:
                out.append((read_lf(result.program), float(result.probability)))
            except ValueError:
                continue  # a reading the grounding cannot use is no reading
        return out

    return parse


def task_of(runtime: typing.Any, settings: TaskSettings | None = None) -> PickPlaceTask:
    """The runtime's task, made on first use."""

    def make() -> PickPlaceTask:
        from groundling.plugins.actuators.arm.behaviours import arm_of

        return PickPlaceTask(arm_of(runtime), say=runtime.say, parse=parser_of(runtime), settings=settings)

    return runtime.shared(TASK_KEY, make)


class _Step(AbortsArm, ThreadedStep):
    worker_key = WORKER_KEY
    needs = "the groundling runtime (run pick_and_place with groundling run or groundling tabletop run)"

    def subject(self) -> PickPlaceTask:
        return task_of(self.runtime)

    def work(self, task: PickPlaceTask) -> bool:
        raise NotImplementedError


class Look(_Step):
    """Fold the arm away and see the table: segments, and what each object is likely to be."""

    def work(self, task: PickPlaceTask) -> bool:
        return task.look()


class Understand(_Step):
    """Parse what was said (the blackboard's ``text_key``) and choose the objects it means.

    FAILURE, having said so, when it names nothing on the table; the chosen
    objects' indices go to ``selected_key``.
    """

    def __init__(self, name: str, text_key: str = "/task/text", selected_key: str = "/task/selected") -> None:
        super().__init__(name)
        self.text_key, self.selected_key = text_key, selected_key

    def initialise(self) -> None:
        board = py_trees.blackboard.Blackboard
        self.text = str(board.get(self.text_key)) if board.exists(self.text_key) else ""
        super().initialise()

    def work(self, task: PickPlaceTask) -> bool:
        if not self.text.strip():
            task.problem = f"nothing was said (no text at {self.text_key})"
            return False
        understood = task.understand(self.text)
        py_trees.blackboard.Blackboard.set(self.selected_key, list(task.queue))
        return understood


class HasNext(_Step):
    """SUCCESS while chosen objects are left to move."""

    threaded = False

    def work(self, task: PickPlaceTask) -> bool:
        return task.has_next()


class PutNext(_Step):
    """The next chosen object into the bin."""

    def work(self, task: PickPlaceTask) -> bool:
        return task.put_next()


class Check(_Step):
    """Look again: the chosen objects gone from the table, the others where they were."""

    def work(self, task: PickPlaceTask) -> bool:
        return task.check()


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "look": Look,
    "understand": Understand,
    "has_next": HasNext,
    "put_next": PutNext,
    "check": Check,
}
