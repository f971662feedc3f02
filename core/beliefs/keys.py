"""Blackboard keys of the generic beliefs and inputs (a plugin documents its own in its ``api`` module).

Keys are absolute py_trees blackboard paths. A tree may rename any of them
through a behaviour's ``*_key`` parameter; these are the defaults.
"""

from __future__ import annotations

__all__ = ["OBJECTS", "TASK_TEXT", "frame_key"]

OBJECTS = "/beliefs/objects"  # ObjectsBelief: what is on the table
TASK_TEXT = "/task/text"  # str: the request a person made


def frame_key(camera: str) -> str:
    """Where the latest RGB-D frame of ``camera`` is kept (an :class:`groundling.bus.sensors.RGBDFrame`)."""
    return f"/frames/{camera}"
