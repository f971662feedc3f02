"""Reading a saved parser model's ``model.json`` header the same way for every learner.

A model is a folder with ``model.json`` (format name, version, hyper-parameters
and learned tables as text) and ``weights.npz`` (arrays, no pickle). Whatever
is wrong with it — missing, not JSON, too large, another format or version, other
hyper-parameters, damaged arrays — the user gets one line naming the folder
and the reason, never a traceback. The header's size is checked before it is
parsed (:func:`groundling.array_files.read_json`), the weights archive's before
it is unpacked (:func:`groundling.array_files.read_npz`); the folder is saved
as a whole (:func:`groundling.atomic.atomic_directory`).

The module holds :func:`read_header` and :func:`refusal`.
"""

from __future__ import annotations

import os
import typing
from collections.abc import Collection

from groundling.array_files import read_json

__all__ = ["MODEL_FILES", "read_header", "refusal"]

MODEL_FILES = ("model.json", "weights.npz")
"""The files of a saved parser model folder (and all that saving may replace)."""


def read_header(directory: str | os.PathLike, fmt: str, version: int, params: Collection[str]) -> dict[str, typing.Any]:
    """The header of the model in ``directory``, checked for ``fmt``, ``version`` and exactly ``params``."""
    header = read_json(os.path.join(directory, "model.json"))
    if not isinstance(header, dict) or header.get("format") != fmt:
        raise ValueError(f"not a {fmt} model")
    if header.get("version") != version:
        raise ValueError(f"model version {header.get('version')!r}, this code reads version {version}")
    if not isinstance(header.get("params"), dict) or set(header["params"]) != set(params):
        raise ValueError("hyper-parameters do not match this code")
    return header


def refusal(directory: str | os.PathLike, error: BaseException) -> ValueError:
    """The one-line error for a model that cannot be loaded."""
    known = (OSError, KeyError, TypeError, AttributeError, ValueError, EOFError)
    if isinstance(error, known):
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
    else:  # zipfile.BadZipFile and friends from a damaged weights.npz
        reason = type(error).__name__
    return ValueError(f"cannot load RCL parser model from {os.fspath(directory)}: {reason}")
