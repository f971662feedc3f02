"""The generic beliefs about things in front of the robot: object hypotheses and what is believed of each.

Any perception plugin that finds objects (a table segmenter, a detector, a
person pointing) writes an :class:`ObjectsBelief`; any actuator or dialogue
plugin that acts on objects reads it. The geometry is in the robot's base
frame (metres, radians), as a grasp planner needs it; the attributes are
distributions, not labels, so that a language grounder can weigh "the red
one" against perception's doubt.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.beliefs.base import Belief, register

__all__ = ["ObjectHypothesis", "ObjectsBelief"]


@dataclasses.dataclass(frozen=True)
class ObjectHypothesis:
    """One thing believed to be there.

    ``position``: centre of the footprint at the object's mid-height (x, y, z).
    ``yaw``: heading of the footprint's long side (rad, about the base z axis).
    ``size``: length along the heading, width across it, height (m).
    ``footprint``: the outline on the support plane, (N, 2) x-y points.
    ``attributes``: per attribute (``colour``, ``shape`` ...) a distribution
    over its values, summing to 1; empty until an attribute perceiver ran.
    ``score``: how sure the perceiver is that this is one object (0..1).
    """

    id: str
    position: np.ndarray
    yaw: float
    size: np.ndarray
    footprint: np.ndarray
    attributes: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    score: float = 1.0

    def __post_init__(self) -> None:
        if np.shape(self.position) != (3,) or np.shape(self.size) != (3,):
            raise ValueError("position and size must each hold 3 numbers")
        if np.ndim(self.footprint) != 2 or np.shape(self.footprint)[1:] != (2,):
            raise ValueError("footprint must be an (N, 2) array")

    def most_probable(self, attribute: str) -> str | None:
        """The likeliest value of ``attribute``, or None when it was not perceived."""
        distribution = self.attributes.get(attribute)
        return max(distribution, key=distribution.__getitem__) if distribution else None

    def with_attributes(self, attributes: dict[str, dict[str, float]]) -> ObjectHypothesis:
        """This hypothesis with ``attributes`` merged in (beliefs are immutable)."""
        return dataclasses.replace(self, attributes={**self.attributes, **attributes})


@register
@dataclasses.dataclass(frozen=True)
class ObjectsBelief(Belief):
    """The objects believed to be on a support surface, seen from ``camera`` at ``stamp`` (robot clock)."""

    KIND = "core.objects"
    VERSION = 1

    stamp: float
    camera: str
    objects: tuple[ObjectHypothesis, ...] = ()
    plane: np.ndarray | None = None  # the support plane a, b, c, d (ax + by + cz + d = 0, base frame)
    frame_id: str = "base"

    def by_id(self, object_id: str) -> ObjectHypothesis | None:
        return next((o for o in self.objects if o.id == object_id), None)
