"""The RCL learners by name, and loading a saved model whichever learner wrote it.

Two learners sit side by side and answer the same interface (``fit``,
``parse``, ``save``, ``load``, ``get_params``), so every command and figure is
available for both (``--learner``):

- ``segmental`` (:mod:`.segmental`, the default): sentences read as sequences
  of clause segments evoking statement templates; it does better on held-out
  data (docs/parser.md has the figures and the commands);
- ``ccg`` (:mod:`.model`): the PCCG with a CKY chart closest to the reference
  method, kept for comparison.

A model folder's ``model.json`` names its format, so :func:`load` needs no
hint.
"""

from __future__ import annotations

import importlib
import os
import typing

from groundling.array_files import read_json

__all__ = ["DEFAULT", "LEARNERS", "learner", "load"]

LEARNERS: dict[str, tuple[str, str]] = {
    "segmental": ("groundling.plugins.parsers.rcl.segmental", "SegmentalParser"),
    "ccg": ("groundling.plugins.parsers.rcl.model", "RclParser"),
}
DEFAULT = "segmental"


def learner(name: str = DEFAULT) -> type:
    """The parser class of learner ``name``; ValueError naming the choices for an unknown one."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r} (choose from {', '.join(sorted(LEARNERS))})")
    module, cls = LEARNERS[name]
    return typing.cast(type, getattr(importlib.import_module(module), cls))


def load(directory: str | os.PathLike) -> typing.Any:
    """The parser saved in ``directory`` by any learner; ValueError (one line) when it cannot be read."""
    path = os.path.join(directory, "model.json")
    try:
        header = read_json(path)
        fmt = header.get("format") if isinstance(header, dict) else None
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error).splitlines()[0]
        raise ValueError(f"cannot load RCL parser model from {os.fspath(directory)}: {reason}") from None
    for name in LEARNERS:
        cls = learner(name)
        if fmt == importlib.import_module(cls.__module__).FORMAT:
            return cls.load(directory)
    raise ValueError(f"cannot load RCL parser model from {os.fspath(directory)}: unknown format {fmt!r}")
