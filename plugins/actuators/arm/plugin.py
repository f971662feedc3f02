"""The arm plugin: tree behaviours over the learner's :class:`~.client.Arm` (filled in below)."""

from __future__ import annotations

from groundling import hookimpl


@hookimpl
def groundling_behaviours() -> dict[str, type]:
    from groundling.plugins.actuators.arm.behaviours import BEHAVIOURS

    return dict(BEHAVIOURS)
