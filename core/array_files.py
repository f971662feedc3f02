"""Learned models as one ``.npz``: a JSON header and plain arrays, read back without running any code.

A model that may come from elsewhere must not be a pickle (loading one runs
its code). Classifiers here are arrays — weights, intercepts, class names,
standardisation — plus a little metadata, so one NumPy archive with a
``header`` entry (UTF-8 JSON bytes) holds them, loaded with
``allow_pickle=False``. Reading checks the header's ``format`` and
``version``; every way a file can be wrong (missing, not a zip, no header, a
foreign format) is one ``ValueError`` line for the caller to show.

The module holds :func:`write_arrays` and :func:`read_arrays`.
"""

from __future__ import annotations

import json
import os
import typing
import zipfile

import numpy as np

__all__ = ["read_arrays", "write_arrays"]


def write_arrays(path: str | os.PathLike[str], header: typing.Mapping[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
    """Write ``header`` (JSON-able, with ``format`` and ``version``) and ``arrays`` to one ``.npz``, atomically."""
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    entries = {"header": np.frombuffer(json.dumps(dict(header)).encode("utf-8"), dtype=np.uint8), **arrays}
    tmp = f"{path}.tmp"
    with open(tmp, "wb") as f:
        np.savez(f, **entries)
    os.replace(tmp, path)


def read_arrays(path: str | os.PathLike[str], fmt: str, version: int) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
    """The header and arrays of a file :func:`write_arrays` wrote; a one-line ValueError saying why not."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{os.fspath(path)}: no such model file") from None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{os.fspath(path)}: not a model file ({reason})") from None
    if not isinstance(header, dict) or header.get("format") != fmt:
        raise ValueError(f"{os.fspath(path)}: not a {fmt} model")
    if header.get("version") != version:
        raise ValueError(f"{os.fspath(path)}: model version {header.get('version')!r}, this groundling reads version {version}")
    return header, arrays
