"""The pick-and-place plugin: the behaviours of trees/pick_and_place.yaml (and, as they land, `groundling tabletop run` and `groundling eval selection`)."""

from __future__ import annotations

import typing

from groundling import hookimpl


@hookimpl
def groundling_behaviours() -> dict[str, typing.Any]:
    from groundling.plugins.actuators.pickplace.behaviours import BEHAVIOURS

    return dict(BEHAVIOURS)
