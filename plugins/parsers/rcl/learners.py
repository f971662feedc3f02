"""The RCL learners by name, and loading a saved model whichever learner wrote it.

Two learners sit side by side and answer the same interface (scikit-learn's:
``fit(X, y)``, ``predict``, ``score``, ``get_params``; plus ``parse`` for the
n-best list and ``save`` / ``load``), so every command and figure is available
for both (``--learner``):

- ``segmental`` (:mod:`.segmental`, the default): sentences read as sequences
  of clause segments evoking statement templates; it does better on held-out
  data (docs/parser.md has the figures and the commands);
- ``ccg`` (:mod:`.model`): the PCCG with a CKY chart closest to the reference
  method, kept for comparison.

A model file's header names its format, so :func:`load` needs no hint.
"""

from __future__ import annotations

import importlib
import os
import typing

from groundling.models import ModelFileError, read_model

if typing.TYPE_CHECKING:
    from groundling.models import Estimator

__all__ = ["DEFAULT", "LEARNERS", "learner", "load"]

LEARNERS: dict[str, tuple[str, str]] = {
    "segmental": ("groundling.plugins.parsers.rcl.segmental", "SegmentalParser"),
    "ccg": ("groundling.plugins.parsers.rcl.model", "RclParser"),
}
DEFAULT = "segmental"


def learner(name: str = DEFAULT) -> type[Estimator]:
    """The parser class of learner ``name``; ValueError naming the choices for an unknown one."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r} (choose from {', '.join(sorted(LEARNERS))})")
    module, cls = LEARNERS[name]
    return typing.cast("type[Estimator]", getattr(importlib.import_module(module), cls))


def load(path: str | os.PathLike[str]) -> typing.Any:
    """The parser saved at ``path`` by any learner; ValueError (one line) when it cannot be read."""
    try:
        header, arrays = read_model(path)
    except ModelFileError as error:
        raise ValueError(f"cannot load RCL parser model from {os.fspath(path)}: {error}") from None
    for name in LEARNERS:
        cls = learner(name)
        if header.get("format") == cls.FORMAT:
            return cls.from_model_file(path, header, arrays)
    raise ValueError(f"cannot load RCL parser model from {os.fspath(path)}: unknown format {str(header.get('format'))[:60]!r}")
