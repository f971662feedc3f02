"""The model file: one ``.npz`` holding a JSON header and plain arrays, written atomically, read within limits.

A model that may come from elsewhere must not be a pickle (loading one runs
its code), so a model is arrays (weights, vocabularies as text in the header)
plus a header naming its ``format`` and ``version``. :func:`write_model` writes
it atomically (a reader sees the old file or the new one, never half), and
:func:`read_model` checks the archive against :class:`~groundling.array_files.ArchiveLimits`
before a byte is unpacked (:func:`groundling.array_files.read_npz`).

Every failure to read is one :class:`ModelFileError` line without the path
(the caller names the file and the kind of model): missing, a folder, not an
archive, a zip bomb, another format, another version.

The module holds :func:`write_model`, :func:`read_model` and :class:`ModelFileError`.
"""

from __future__ import annotations

import os
import typing

import numpy as np

from groundling.array_files import DEFAULT_LIMITS, ArchiveLimits, read_header_and_arrays, write_arrays

__all__ = ["ModelFileError", "read_model", "write_model"]


class ModelFileError(ValueError):
    """A model file refused; ``str()`` is the one-line reason, without the path."""


def write_model(
    path: str | os.PathLike[str], header: typing.Mapping[str, typing.Any], arrays: typing.Mapping[str, np.ndarray], *, compressed: bool = False
) -> None:
    """Write ``header`` (JSON-able; it must name ``format`` and ``version``) and ``arrays`` to the ``.npz`` at exactly ``path``."""
    if not isinstance(header.get("format"), str) or not isinstance(header.get("version"), int):
        raise ValueError("a model header names its format (text) and version (integer)")
    if os.path.isdir(path):
        raise IsADirectoryError(f"{os.fspath(path)} is a folder; a model is one .npz file")
    write_arrays(path, header, arrays, compressed=compressed)


def read_model(
    path: str | os.PathLike[str], fmt: str | None = None, version: int | None = None, limits: ArchiveLimits = DEFAULT_LIMITS
) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
    """The header and arrays of a model file, checked for ``fmt`` and ``version`` when given; :class:`ModelFileError` if refused."""
    if os.path.isdir(path):
        raise ModelFileError("a folder, not a model file (a model is one .npz file; one saved by an older groundling as a folder must be retrained)")
    try:
        header, arrays = read_header_and_arrays(path, limits)
    except FileNotFoundError:
        raise ModelFileError("no such model file") from None
    except OSError as exc:
        raise ModelFileError(f"cannot read it ({exc.strerror or type(exc).__name__})") from None
    except ValueError as exc:
        raise ModelFileError(f"not a model file ({str(exc).splitlines()[0] if str(exc) else 'damaged'})") from None
    if not isinstance(header, dict) or not isinstance(header.get("format"), str):
        raise ModelFileError("not a model file (its header names no format)")
    if fmt is not None and header["format"] != fmt:
        raise ModelFileError(f"not a {fmt} model (it is {header['format'][:60]!r})")
    if version is not None and header.get("version") != version:
        raise ModelFileError(f"model version {repr(header.get('version'))[:20]}, this groundling reads version {version} (retrain it)")
    return header, arrays
