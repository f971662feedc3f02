"""The generic beliefs about things in front of the robot: object hypotheses, containers, and what is believed of each.

Any perception plugin that finds objects (a table segmenter, a detector, a
person pointing) writes an :class:`ObjectsBelief`; any actuator or dialogue
plugin that acts on objects reads it. The geometry is in the robot's base
frame (metres, radians), as a grasp planner needs it; the attributes are
distributions, not labels, so that a language grounder can weigh "the red
one" against perception's doubt.

Besides its geometry a hypothesis may carry ``pixels``, where it is in the
image of the camera the belief came from, so that another perceiver (an
attribute classifier, say) can look at the same object in the same frame
without knowing which segmenter found it, and ``descriptors``: named vectors a
perceiver measured (a colour to match in a later view, say) for the next one.
An :class:`ObjectsBelief` also lists the *containers* seen (a bin, a box, a
tray): places to put objects in rather than objects to pick.

The module holds :class:`ObjectHypothesis`, :class:`ContainerHypothesis` and
:class:`ObjectsBelief`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.beliefs.base import Belief, register

__all__ = ["ContainerHypothesis", "ObjectHypothesis", "ObjectsBelief"]


@dataclasses.dataclass(frozen=True)
class ObjectHypothesis:
    """One thing believed to be there.

    ``position``: centre of the footprint at the object's mid-height (x, y, z),
    so the object's top is ``position[2] + size[2] / 2``.
    ``yaw``: heading of the footprint's long side (rad, about the base z axis).
    ``size``: length along the heading, width across it, height (m).
    ``footprint``: the outline on the support plane, (N, 2) x-y points.
    ``attributes``: per attribute (``color``, ``shape`` ...: the names of
    :data:`groundling.vocabulary.ATTRIBUTES`) a distribution over its values,
    summing to 1; empty until an attribute perceiver ran.
    ``score``: how sure the perceiver is that this is one object (0..1).
    ``pixels``: (M, 2) integer (row, col) pixels of the object in the belief's
    camera frame, or None when the perceiver does not say.
    ``descriptors``: named measurements other perceivers may match against
    (e.g. ``"tabletop.lab_top"``, the Lab colour of its top).
    """

    id: str
    position: np.ndarray
    yaw: float
    size: np.ndarray
    footprint: np.ndarray
    attributes: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    score: float = 1.0
    pixels: np.ndarray | None = dataclasses.field(default=None, metadata={"dtype": np.int64})
    descriptors: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if np.shape(self.position) != (3,) or np.shape(self.size) != (3,):
            raise ValueError("position and size must each hold 3 numbers")
        if np.ndim(self.footprint) != 2 or np.shape(self.footprint)[1:] != (2,):
            raise ValueError("footprint must be an (N, 2) array")
        if self.pixels is not None and (np.ndim(self.pixels) != 2 or np.shape(self.pixels)[1:] != (2,)):
            raise ValueError("pixels must be an (M, 2) array of (row, col)")

    @property
    def top_z(self) -> float:
        """The height of its top (base frame z)."""
        return float(self.position[2]) + float(self.size[2]) / 2

    @property
    def bottom_z(self) -> float:
        """The height of the surface it stands on, under it (base frame z)."""
        return float(self.position[2]) - float(self.size[2]) / 2

    def most_probable(self, attribute: str) -> str | None:
        """The likeliest value of ``attribute``, or None when it was not perceived."""
        distribution = self.attributes.get(attribute)
        return max(distribution, key=distribution.__getitem__) if distribution else None

    def with_attributes(self, attributes: dict[str, dict[str, float]]) -> ObjectHypothesis:
        """This hypothesis with ``attributes`` merged in (beliefs are immutable)."""
        return dataclasses.replace(self, attributes={**self.attributes, **attributes})

    def with_descriptors(self, descriptors: dict[str, np.ndarray]) -> ObjectHypothesis:
        """This hypothesis with ``descriptors`` merged in."""
        return dataclasses.replace(self, descriptors={**self.descriptors, **descriptors})


@dataclasses.dataclass(frozen=True)
class ContainerHypothesis:
    """A place to put objects in (a bin, a box): its floor's centre, heading, inside size and rim height.

    ``position``: centre of its floor (x, y, z, base frame); ``yaw``: heading of
    its first inside side; ``inner``: inside length along ``yaw`` and width
    across it (m); ``rim_z``: the height of the top of its walls (base frame z).
    """

    id: str
    position: np.ndarray
    yaw: float
    inner: np.ndarray
    rim_z: float
    score: float = 1.0

    def __post_init__(self) -> None:
        if np.shape(self.position) != (3,) or np.shape(self.inner) != (2,):
            raise ValueError("position must hold 3 numbers and inner 2")

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which base-frame points (N, 2) lie inside its walls (shrunk by ``margin``)."""
        d = np.atleast_2d(np.asarray(xy, dtype=float))[:, :2] - np.asarray(self.position, dtype=float)[:2]
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        u, v = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
        return (np.abs(u) <= self.inner[0] / 2 - margin) & (np.abs(v) <= self.inner[1] / 2 - margin)


@register
@dataclasses.dataclass(frozen=True)
class ObjectsBelief(Belief):
    """The objects believed to be on a support surface, seen from ``camera`` at ``stamp`` (robot clock).

    ``containers`` are what objects may be put in; an object standing inside
    one is not listed among ``objects``.
    """

    KIND = "core.objects"
    VERSION = 2  # 2: pixels, descriptors and containers

    stamp: float
    camera: str
    objects: tuple[ObjectHypothesis, ...] = ()
    plane: np.ndarray | None = None  # the support plane a, b, c, d (ax + by + cz + d = 0, base frame)
    frame_id: str = "base"
    containers: tuple[ContainerHypothesis, ...] = ()

    def by_id(self, object_id: str) -> ObjectHypothesis | None:
        return next((o for o in self.objects if o.id == object_id), None)

    def replace_objects(self, objects: tuple[ObjectHypothesis, ...]) -> ObjectsBelief:
        """This belief with other hypotheses (e.g. with attributes filled in)."""
        return dataclasses.replace(self, objects=tuple(objects))
