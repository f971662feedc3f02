"""How a pick, place or transfer ended (:class:`ManipulationOutcome`), and the failure that carries a cause up to it.

Failures are outcomes, never exceptions, to the manipulator's callers: inside
the package a step that cannot go on raises :class:`ManipulationFailure` with
one of :data:`CAUSES`, and the public motion turns it into an outcome.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["CAUSES", "ManipulationFailure", "ManipulationOutcome"]

CAUSES = ("", "grasp", "dropped", "unreachable", "timeout", "arm")


@dataclasses.dataclass
class ManipulationOutcome:
    """How a pick, place or transfer ended.

    ``cause``: ``""`` (success), ``"grasp"`` (nothing between the fingers),
    ``"dropped"`` (lost on the way), ``"unreachable"`` (no grasp or place the
    arm can reach without touching a neighbour), ``"timeout"`` (no joint
    states) or ``"arm"`` (the arm did not arrive where it was sent).
    ``sim_seconds`` is measured on the joint states' clock; ``width_m`` is the
    gripper's opening on the piece. ``stage`` says which half of a transfer
    failed: ``"pick"`` or ``"place"`` (``""`` for a success or a lone pick or place).
    """

    ok: bool
    cause: str = ""
    detail: str = ""
    sim_seconds: float = 0.0
    width_m: float = math.nan
    stage: str = ""

    def __post_init__(self) -> None:
        if self.cause not in CAUSES:
            raise ValueError(f"cause must be one of {CAUSES}, not {self.cause!r}")


class ManipulationFailure(Exception):
    """A step of a pick or place could not be done: ``cause`` (one of :data:`CAUSES`) and why."""

    def __init__(self, cause: str, detail: str) -> None:
        super().__init__(detail)
        self.cause, self.detail = cause, detail
