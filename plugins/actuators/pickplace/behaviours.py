"""The pick-and-place tree's behaviours: decide and act on what perception believes.

* ``pickplace.clear_view`` -- open the hand, fold the arm out of the camera's view;
* ``pickplace.select`` -- parse ``text_key`` (through the runtime's parser
  plugins, target ``attributes``) and choose the objects of ``objects_key``
  it means: their ids go to ``selected_key``; FAILURE, having said so, when it
  names nothing on the table;
* ``pickplace.has_next`` -- SUCCESS, with the next chosen object's id at
  ``target_key``, while one is left;
* ``pickplace.look_closer`` -- the palm camera above the target (``again``:
  above where the last closer look found it, only when that was off centre):
  the frame goes to ``frame_key`` for a perception step (``tabletop.top_view``) to read;
* ``pickplace.put_next`` -- the target into the bin (the closer look's view
  at ``view_key`` when it found the object, else the shoulder's estimate);
  FAILURE only for a missed grasp with a try left, so a ``retry`` above it
  looks again and tries once more;
* ``pickplace.check`` -- the fresh belief at ``objects_key`` against the one
  the choice was made on.

The steps run on the task's worker thread (:class:`~groundling.trees.threaded.ThreadedStep`),
so a pick that takes seconds never blocks a tick; only :meth:`publish`, on
the tick, writes the blackboard, and every behaviour declares its keys on its
blackboard client. A step interrupted mid-pick (a timeout, a cancelled task,
SIGTERM) aborts the arm, so the pick's moves fail at once and the arm holds
where it is. The task is one object per runtime (``runtime.shared("pickplace.task")``),
made on first use with the runtime's arm, its dialogue plugins for speech and
its parser plugins for the description; an evaluation may put its own there first.
"""

from __future__ import annotations

import typing

import py_trees
from py_trees.common import Access

from groundling.beliefs import ObjectsBelief
from groundling.beliefs.keys import OBJECTS, TASK_TEXT
from groundling.plugins.actuators.arm.steps import AbortsArm
from groundling.plugins.actuators.pickplace.task import PickPlaceTask, TaskSettings
from groundling.plugins.perception.tabletop import api as tabletop
from groundling.trees.threaded import ThreadedStep

if typing.TYPE_CHECKING:
    from groundling.bus.sensors import RGBDFrame

__all__ = ["BEHAVIOURS", "SELECTED", "TASK_KEY", "parser_of", "task_of"]

TASK_KEY = "pickplace.task"
WORKER_KEY = "pickplace.worker"
SELECTED = "/task/selected"  # list[str]: the ids of the objects chosen, in the order they are put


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

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=name)

    def _declare(self, key: str, *accesses: Access) -> str:
        for access in accesses:
            self.bb.register_key(key=key, access=access)
        return key

    def _read(self, key: str) -> typing.Any:
        return self.bb.get(key) if self.bb.exists(key) else None

    def _objects(self, key: str) -> ObjectsBelief | None:
        belief = self._read(key)
        return belief if isinstance(belief, ObjectsBelief) else None

    def subject(self) -> PickPlaceTask:
        return task_of(self.runtime)

    def work(self, task: PickPlaceTask) -> bool:
        raise NotImplementedError


class ClearView(_Step):
    """Open the hand and fold the arm out of the shoulder camera's view, so a look sees the whole table."""

    def work(self, task: PickPlaceTask) -> bool:
        return task.clear_view()


class Select(_Step):
    """Parse what was said (``text_key``) and choose the objects of ``objects_key`` it means; their ids go to ``selected_key``.

    FAILURE, having said so, when it names nothing on the table or no reading fits.
    """

    def __init__(self, name: str, text_key: str = TASK_TEXT, objects_key: str = OBJECTS, selected_key: str = SELECTED) -> None:
        super().__init__(name)
        self.text_key = self._declare(text_key, Access.READ)
        self.objects_key = self._declare(objects_key, Access.READ)
        self.selected_key = self._declare(selected_key, Access.WRITE)
        self.text = ""
        self.belief: ObjectsBelief | None = None

    def initialise(self) -> None:
        text = self._read(self.text_key)
        self.text = "" if text is None else str(text)
        self.belief = self._objects(self.objects_key)
        super().initialise()

    def work(self, task: PickPlaceTask) -> bool:
        if not self.text.strip():
            task.reset()
            task.problem = f"nothing was said (no text at {self.text_key})"
            return False
        if self.belief is None:
            task.reset()
            task.problem = f"no objects belief at {self.objects_key} (look at the table first)"
            return False
        return task.understand(self.text, self.belief)

    def publish(self, task: PickPlaceTask) -> None:
        self.bb.set(self.selected_key, list(task.selected), overwrite=True)


class HasNext(_Step):
    """SUCCESS while a chosen object (``selected_key``) is left to move; its id goes to ``target_key``."""

    threaded = False

    def __init__(self, name: str, selected_key: str = SELECTED, target_key: str = tabletop.TARGET) -> None:
        super().__init__(name)
        self.selected_key = self._declare(selected_key, Access.READ)
        self.target_key = self._declare(target_key, Access.WRITE)
        self.next: str | None = None

    def work(self, task: PickPlaceTask) -> bool:
        selected = self._read(self.selected_key) or []
        self.next = task.next_id([str(i) for i in selected])
        return self.next is not None

    def publish(self, task: PickPlaceTask) -> None:
        self.bb.set(self.target_key, self.next, overwrite=True)


class LookCloser(_Step):
    """The palm camera straight above the object at ``target_key``; the frame goes to ``frame_key``.

    ``again``: only when the closer look's view (``view_key``) found the object
    off centre, from above where it was found; otherwise nothing moves and no
    frame is taken. Never FAILURE for a view the arm cannot reach: the pick
    then keeps the shoulder's estimate.
    """

    def __init__(
        self,
        name: str,
        again: bool = False,
        objects_key: str = OBJECTS,
        target_key: str = tabletop.TARGET,
        frame_key: str = tabletop.PALM_FRAME,
        view_key: str = tabletop.TOP_VIEW,
    ) -> None:
        super().__init__(name)
        self.again = again
        self.objects_key = self._declare(objects_key, Access.READ)
        self.target_key = self._declare(target_key, Access.READ)
        self.view_key = self._declare(view_key, Access.READ)
        self.frame_key = self._declare(frame_key, Access.WRITE)
        self.inputs: tuple[typing.Any, typing.Any] = (None, None)
        self.frame: RGBDFrame | None = None
        self.took = False

    def initialise(self) -> None:
        belief, target = self._objects(self.objects_key), self._read(self.target_key)
        view = self._read(self.view_key)
        obj = belief.by_id(str(target)) if belief is not None and target is not None else None
        self.inputs = (obj, view if isinstance(view, tabletop.TopViewBelief) and obj is not None and view.object_id == obj.id else None)
        self.frame, self.took = None, False
        super().initialise()

    def work(self, task: PickPlaceTask) -> bool:
        obj, view = self.inputs
        if obj is None:
            task.problem = f"no chosen object at {self.target_key} among the objects believed"
            return False
        if not task.settings.closer_look or (self.again and not task.needs_second_look(view)):
            return True
        self.frame = task.frame_over(obj, view.xy if self.again and view is not None else None)
        self.took = True
        return True

    def publish(self, task: PickPlaceTask) -> None:
        if self.took:
            self.bb.set(self.frame_key, self.frame, overwrite=True)


class PutNext(_Step):
    """The object at ``target_key`` into the bin (the container of ``objects_key``), with the closer look's view at ``view_key``."""

    def __init__(self, name: str, objects_key: str = OBJECTS, target_key: str = tabletop.TARGET, view_key: str = tabletop.TOP_VIEW) -> None:
        super().__init__(name)
        self.objects_key = self._declare(objects_key, Access.READ)
        self.target_key = self._declare(target_key, Access.READ)
        self.view_key = self._declare(view_key, Access.READ)
        self.inputs: tuple[typing.Any, typing.Any, typing.Any] = (None, None, None)

    def initialise(self) -> None:
        belief, target, view = self._objects(self.objects_key), self._read(self.target_key), self._read(self.view_key)
        obj = belief.by_id(str(target)) if belief is not None and target is not None else None
        container = belief.containers[0] if belief is not None and belief.containers else None
        self.inputs = (obj, container, view if isinstance(view, tabletop.TopViewBelief) else None)
        super().initialise()

    def work(self, task: PickPlaceTask) -> bool:
        obj, container, view = self.inputs
        if obj is None:
            task.problem = f"no chosen object at {self.target_key} among the objects believed"
            return False
        return task.put(obj, container, view)


class Check(_Step):
    """The fresh belief at ``objects_key`` against the one the choice was made on: the chosen gone, the others where they were."""

    def __init__(self, name: str, objects_key: str = OBJECTS) -> None:
        super().__init__(name)
        self.objects_key = self._declare(objects_key, Access.READ)
        self.belief: ObjectsBelief | None = None

    def initialise(self) -> None:
        self.belief = self._objects(self.objects_key)
        super().initialise()

    def work(self, task: PickPlaceTask) -> bool:
        if self.belief is None:
            task.problem = f"no objects belief at {self.objects_key} to check against"
            return False
        return task.check(self.belief)


BEHAVIOURS: dict[str, type[py_trees.behaviour.Behaviour]] = {
    "clear_view": ClearView,
    "select": Select,
    "has_next": HasNext,
    "look_closer": LookCloser,
    "put_next": PutNext,
    "check": Check,
}
