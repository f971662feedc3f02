"""One pick-and-place request: look at the table, work out which objects are meant, put them in the bin, check.

The tree (``trees/pick_and_place.yaml``) says when; this module says what,
as plain blocking methods the behaviours run on the task's worker thread
(:mod:`.behaviours`):

* :meth:`PickPlaceTask.look` — one shoulder frame: the table's objects as
  segments, each with P(colour) and P(shape) from the attribute classifiers;
* :meth:`PickPlaceTask.understand` — the description parsed (n-best logical
  forms with their probabilities, through the runtime's parser plugins) and
  grounded: the set maximising P(G | x, O) (:mod:`.grounding`); when it is
  empty the robot says what it could not find and moves nothing;
* :meth:`PickPlaceTask.put_next` — the next chosen object into the bin
  (:mod:`.picking`);
* :meth:`PickPlaceTask.check` — a fresh look: the chosen objects must be gone
  from the table and the others still there.

The robot knows the objects only from the camera: ids of a scene file, when
a caller wants them (an evaluation), are matched to segments by the caller.
"""

from __future__ import annotations

import dataclasses
import logging
import typing

import numpy as np

from groundling.plugins.actuators.pickplace.closer_look import CloserLook, outline_height
from groundling.plugins.actuators.pickplace.grounding import Grounding, ground
from groundling.plugins.actuators.pickplace.picking import PickOutcome, PickSettings, put_in_bin

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["PickPlaceTask", "SeenObject", "TaskSettings", "describe_beliefs"]

log = logging.getLogger("groundling.tabletop")

# Where in the bin successive objects are let go, as fractions of the half inner side from its centre
# (in the bin's own frame): a toy dropped on another may topple out over the wall, one beside it stays
# in. A 3 x 3 grid, corners first; in a 16 cm bin the spots are 5 cm apart, room for toys up to 6 cm.
DROP_SPOTS = ((0.6, 0.6), (-0.6, -0.6), (0.6, -0.6), (-0.6, 0.6), (0.0, 0.6), (0.0, -0.6), (0.6, 0.0), (-0.6, 0.0), (0.0, 0.0))
RIM_CLEARANCE_M = 0.02  # an object is let go with its bottom this far over the rim
DEFAULT_RIM_M = 0.05  # the rim's height over the table when the bin is given, not seen


@dataclasses.dataclass
class SeenObject:
    """An object on the table as the robot sees it: its segment and what it believes it is."""

    segment: typing.Any
    beliefs: dict[str, dict[str, float]]
    colour: np.ndarray | None = None  # Lab of its top, as the palm camera's closer look matches it

    def likeliest(self) -> dict[str, str]:
        return {a: max(d, key=d.get) for a, d in self.beliefs.items()}


def describe_beliefs(beliefs: typing.Mapping[str, typing.Mapping[str, float]]) -> str:
    """'red cube' from the likeliest colour and shape."""
    colour = max(beliefs["color"], key=beliefs["color"].get) if "color" in beliefs else ""
    shape = max(beliefs["shape"], key=beliefs["shape"].get) if "shape" in beliefs else "object"
    return f"{colour} {shape}".strip()


@dataclasses.dataclass
class TaskSettings:
    """The attribute model (a file; default: the shipped one), parses kept, the bin's floor centre (base frame), the pick."""

    model_path: str | None = None
    nbest: int = 5
    bin_xyz: tuple[float, float, float] | None = None
    pick: PickSettings = dataclasses.field(default_factory=PickSettings)
    closer_look: bool = True  # the palm camera above each object before its grasp


class PickPlaceTask:
    """The robot's side of one request. ``parse(text, nbest)`` gives ``[(description, probability)]``."""

    def __init__(self, arm: Arm, *, say: typing.Callable[[str], None],
                 parse: typing.Callable[[str, int], list[tuple[typing.Any, float]]],
                 settings: TaskSettings | None = None) -> None:
        self.arm = arm
        self.say = say
        self.parse = parse
        self.settings = settings or TaskSettings()
        self.seen: list[SeenObject] = []
        self.bin_xyz: np.ndarray | None = None if self.settings.bin_xyz is None else np.asarray(self.settings.bin_xyz, float)
        self.grounding: Grounding | None = None
        self.queue: list[int] = []
        self.outcomes: dict[int, PickOutcome] = {}
        self.problem = ""
        self._model: typing.Any = None
        self._closer: CloserLook | None = None
        self._bin: typing.Any = None  # the bin as last seen (rim height, inner size), when seen

    # -- perception ----------------------------------------------------------------------

    def _attribute_model(self) -> typing.Any:
        if self._model is None:
            from groundling.plugins.perception.tabletop.training import load_model

            self._model = load_model(self.settings.model_path)
        return self._model

    def perceive(self, frame: typing.Any) -> list[SeenObject]:
        """Segments of one shoulder frame, with their attribute beliefs; the bin too, if seen."""
        from groundling.plugins.perception.tabletop.features import feature_vector, top_pixels
        from groundling.plugins.perception.tabletop.segmentation import segment_frame
        from groundling.plugins.perception.tabletop.top_view import object_lab

        result = segment_frame(frame)
        if result.status != "ok":
            self.problem = f"I can't see the table: {result.reason}"
            return []
        if self.bin_xyz is None and result.bin is not None:
            self.bin_xyz = np.asarray(result.bin.centre, dtype=float)
            self._bin = result.bin
        if result.bin is None and self._bin is not None:
            # a full bin, toys leaning on its walls, may not segment as a bin: it has not moved since it was seen
            for s in result.segments:
                s.in_bin = bool(self._bin.contains(np.asarray(s.centroid, dtype=float)[None, :2])[0])
        on_table = [s for s in result.segments if not s.in_bin]  # what is in the bin already is not on offer
        if not on_table:
            return []
        X = np.vstack([feature_vector(frame, s) for s in on_table])
        beliefs = self._attribute_model().predict_proba(X)
        return [SeenObject(s, b, object_lab(frame, top_pixels(s))) for s, b in zip(on_table, beliefs)]

    def look(self) -> bool:
        """Fold the arm out of view and take the table in."""
        self.arm.open_gripper()
        if not self.arm.tuck(timeout=60):
            self.problem = "the arm did not get out of the camera's view"
            return False
        self.seen = self.perceive(self.arm.request_frame("shoulder"))
        log.info("seen: %s", ", ".join(describe_beliefs(o.beliefs) for o in self.seen) or "nothing")
        return not self.problem

    # -- language --------------------------------------------------------------------------

    def understand(self, text: str) -> bool:
        """Parse and ground ``text``; False (having said why) when it names nothing on the table."""
        parses = self.parse(text, self.settings.nbest)
        self.grounding = ground(parses, [o.beliefs for o in self.seen])
        self.queue = list(self.grounding.selected)
        if not parses:
            self.problem = f"I don't understand \"{text}\"."
        elif not self.queue:
            self.problem = f"I can't find {_what(text)} on the table."
        if self.problem:
            self.say(self.problem)
            return False
        names = [describe_beliefs(self.seen[i].beliefs) for i in self.queue]
        self.say(f"I'll put the {_and(names)} in the bin.")
        return True

    # -- acting -------------------------------------------------------------------------------

    def has_next(self) -> bool:
        return bool(self.queue)

    def put_next(self) -> bool:
        """The next chosen object into the bin; False (with ``problem``) when it did not go."""
        if self.bin_xyz is None:
            self.problem = "I don't know where the bin is."
            return False
        index = self.queue.pop(0)
        drop = self._drop_point(len(self.outcomes))
        outcome = put_in_bin(self.arm, self.seen[index].segment, drop, self.settings.pick, look=self._look_for(self.seen[index]))
        if outcome.cause == "grasp" and self.settings.closer_look:
            # the jaws closed on nothing or lost it on the lift: the object is still near, look again and try once more
            log.info("object %d (%s): %s; trying once more", index, describe_beliefs(self.seen[index].beliefs), outcome.detail)
            outcome = put_in_bin(self.arm, self.seen[index].segment, drop, self.settings.pick, look=self._look_for(self.seen[index]))
        self.outcomes[index] = outcome
        log.info("object %d (%s): %s", index, describe_beliefs(self.seen[index].beliefs),
                 "in the bin" if outcome.ok else f"{outcome.cause}: {outcome.detail}")
        if not outcome.ok:
            self.problem = f"I couldn't put the {describe_beliefs(self.seen[index].beliefs)} in the bin: {outcome.detail}."
            self.say(self.problem)
        return True  # one object failing does not stop the others; check() reports it

    def _drop_point(self, k: int) -> np.ndarray:
        """Where the ``k``-th object's bottom is let go: spot ``k`` of :data:`DROP_SPOTS`, just over the rim."""
        fx, fy = DROP_SPOTS[k % len(DROP_SPOTS)]
        assert self.bin_xyz is not None
        if self._bin is None:  # given, not seen: a 16 cm bin with a 5 cm wall, as the world side builds it
            half, yaw, rim = (0.08, 0.08), 0.0, float(self.bin_xyz[2]) + DEFAULT_RIM_M
        else:
            half, yaw, rim = (self._bin.inner[0] / 2, self._bin.inner[1] / 2), self._bin.yaw, float(self._bin.rim_z)
        local = np.array([fx * half[0], fy * half[1]])
        c, s = np.cos(yaw), np.sin(yaw)
        xy = self.bin_xyz[:2] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
        return np.array([xy[0], xy[1], rim + RIM_CLEARANCE_M])

    def _look_for(self, obj: SeenObject) -> typing.Callable[[typing.Any], typing.Any] | None:
        """The palm camera's closer look at ``obj``, for :func:`~.picking.put_in_bin`; None when it is switched off."""
        if not self.settings.closer_look or obj.colour is None:
            return None
        if self._closer is None:
            self._closer = CloserLook(self.arm, speed=self.settings.pick.speed, timeout=self.settings.pick.timeout_s)
        closer, colour, shape = self._closer, obj.colour, obj.likeliest().get("shape", "")

        def look(segment: typing.Any) -> typing.Any:
            table_z = 2.0 * float(segment.centroid[2]) - float(segment.top_z)
            outline_z = outline_height(shape, table_z, float(segment.top_z))
            view = closer.look(segment.centroid[:2], table_z, outline_z, float(segment.yaw), segment.extent, colour)
            log.info("closer look: %s", view if view is not None else "nothing plain, keeping the shoulder's estimate")
            return view

        return look

    def check(self) -> bool:
        """Look again: every chosen object gone from the table, every other one still on it, nothing new there.

        Objects are followed from the first look to this one by colour and
        place (:func:`_follow`): a neighbour nudged a few centimetres by a
        grasp is still the same object, and is no failure.
        """
        if self.grounding is None:
            return False
        before = self.seen
        self.arm.tuck(timeout=60)
        after = self.perceive(self.arm.request_frame("shoulder"))
        followed = _follow(before, after)
        chosen = set(self.grounding.selected)
        left = [i for i in sorted(chosen) if i in followed]
        gone = [i for i in range(len(before)) if i not in chosen and i not in followed]
        strays = [o for j, o in enumerate(after) if j not in followed.values()]  # where nothing was: dropped there
        self.seen = after
        if left or gone or strays:
            parts = []
            if strays:
                parts.append(_and([_a(describe_beliefs(o.beliefs)) for o in strays]) + " on the table that was not there before")
            if left:
                parts.append("the " + _and([describe_beliefs(before[i].beliefs) for i in left]) + " still on the table")
            if gone:
                parts.append("the " + _and([describe_beliefs(before[i].beliefs) for i in gone]) + " gone from the table")
            self.problem = "I see " + " and ".join(parts) + "."
            self.say(self.problem)
            return False
        self.say("Done.")
        return True


FOLLOW_RADIUS_M = 0.08  # how far a grasp may push a neighbour and it is still surely the same object


def _follow(before: typing.Sequence[SeenObject], after: typing.Sequence[SeenObject]) -> dict[int, int]:
    """Which object of ``after`` each of ``before`` became: the same likeliest colour, nearest first.

    Colour, not shape: the classifiers read colour without error but a toy
    knocked onto its side changes shape. Pairs within :data:`FOLLOW_RADIUS_M`
    are taken first, closest first, so an object that stayed put keeps its own
    match; then what is left pairs at any distance (a toy knocked far off, a
    chosen one dropped on the way).
    """
    pairs = []
    for i, b in enumerate(before):
        for j, a in enumerate(after):
            if b.likeliest().get("color") != a.likeliest().get("color"):
                continue
            d = float(np.linalg.norm(np.asarray(b.segment.centroid, float)[:2] - np.asarray(a.segment.centroid, float)[:2]))
            pairs.append((d > FOLLOW_RADIUS_M, d, i, j))
    followed: dict[int, int] = {}
    taken: set[int] = set()
    for _, _, i, j in sorted(pairs):
        if i not in followed and j not in taken:
            followed[i] = j
            taken.add(j)
    return followed


def _a(name: str) -> str:
    """'a red cube', 'an orange ball'."""
    return ("an " if name[:1].lower() in "aeiou" else "a ") + name


def _and(names: typing.Sequence[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _what(text: str) -> str:
    """The description as the person said it, for "I can't find ..." ("put the purple one in the bin" -> "the purple one")."""
    words = text.strip().rstrip(".!").split()
    for i, w in enumerate(words):
        if w.lower() in ("the", "a", "an", "all", "every", "any"):
            tail = [x for x in words[i:] if x.lower() not in ("in", "into", "bin")]
            cut = next((k for k, x in enumerate(words[i:]) if x.lower() in ("in", "into", "to", "on")), None)
            return " ".join(words[i:i + cut] if cut else tail)
    return f"\"{text.strip()}\""
