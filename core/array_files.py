"""Learned models as one ``.npz``: a JSON header and plain arrays, checked before a byte is unpacked.

A model that may come from elsewhere must not be a pickle (loading one runs
its code). Classifiers here are arrays — weights, intercepts, class names,
standardisation — plus a little metadata, so one NumPy archive with a
``header`` entry (UTF-8 JSON bytes) holds them. Writing is atomic
(:mod:`groundling.atomic`).

An ``.npz`` is a zip, and a zip can declare gigabytes that a few kilobytes
unpack to, or hold a million members. :func:`read_npz` therefore reads the
archive's end record and directory first and refuses, in one line, before
unpacking anything: too many members, a member or a total larger than the
limits (:class:`ArchiveLimits`), a compression ratio no model has, a
compression method other than stored or deflate, and a member whose ``.npy``
header disagrees with its size or asks for Python objects. Arrays are then read
member by member into buffers of exactly the checked size; ``np.load`` (whose
zip reader allocates what a member's header claims) is not used. JSON headers,
in the archive or beside it (:func:`read_json`), have a size limit checked
before they are parsed.

The module holds :func:`write_arrays`, :func:`read_arrays`, :func:`read_header_and_arrays`, :func:`read_npz`,
:func:`read_json` and :class:`ArchiveLimits`.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import stat
import struct
import typing
import zipfile

import numpy as np

from groundling.atomic import atomic_open

__all__ = ["DEFAULT_LIMITS", "ArchiveError", "ArchiveLimits", "read_arrays", "read_header_and_arrays", "read_json", "read_npz", "write_arrays", "write_npz"]

MiB = 1 << 20
MAX_JSON_BYTES = 8 * MiB
"""The largest JSON header (in an archive or a ``model.json``) read."""

_EOCD = b"PK\x05\x06"
_EOCD_SIZE = 22
_MAX_COMMENT = 0xFFFF
_NPY_HEADER_LIMIT = 10_000  # numpy's own default for a .npy header


@dataclasses.dataclass(frozen=True)
class ArchiveLimits:
    """What an ``.npz`` may hold before it is refused unread.

    ``ratio`` bounds the compression ratio of any member larger than
    ``ratio_from`` bytes (deflate reaches about 1000:1 on zeros; arrays of
    learned numbers, images and text compress far less).
    """

    members: int = 256
    total_bytes: int = 256 * MiB
    member_bytes: int | None = None  # None: the total
    ratio: float = 100.0
    ratio_from: int = 1 * MiB
    directory_bytes: int = 1 * MiB

    def largest_member(self) -> int:
        return self.total_bytes if self.member_bytes is None else min(self.member_bytes, self.total_bytes)


DEFAULT_LIMITS = ArchiveLimits()


class ArchiveError(ValueError):
    """An archive refused unread; ``str()`` is the one-line reason (without the path)."""


def _end_record(f: typing.BinaryIO, size: int) -> tuple[int, int]:
    """(member count, central directory size) from the zip end record; ArchiveError for zip64 or none."""
    tail_size = min(size, _EOCD_SIZE + _MAX_COMMENT)
    f.seek(size - tail_size)
    tail = f.read(tail_size)
    at = tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < _EOCD_SIZE:
        raise ArchiveError("not a zip archive")
    _disk, _cd_disk, _here, entries, cd_size, _cd_offset, _comment = struct.unpack("<HHHHIIH", tail[at + 4 : at + _EOCD_SIZE])
    if entries == 0xFFFF or cd_size == 0xFFFFFFFF:
        raise ArchiveError("a zip64 archive (larger than any model)")
    return entries, cd_size


def _check_members(infos: list[zipfile.ZipInfo], limits: ArchiveLimits, file_size: int, named: typing.Mapping[str, int]) -> None:
    if len(infos) > limits.members:
        raise ArchiveError(f"{len(infos)} members, more than {limits.members}")
    if sum(info.compress_size for info in infos) > file_size:
        raise ArchiveError("members larger than the archive holding them")
    total = 0
    for info in infos:
        if info.filename in named and info.file_size > named[info.filename]:
            raise ArchiveError(f"member {info.filename[:40]!r} of {info.file_size} bytes, more than the limit of {named[info.filename]}")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ArchiveError("a member compressed with a method other than stored or deflate")
        if info.flag_bits & 0x1:
            raise ArchiveError("an encrypted member")
        if info.file_size > limits.largest_member():
            raise ArchiveError(f"a member of {info.file_size} bytes, more than the limit of {limits.largest_member()}")
        total += info.file_size
        if total > limits.total_bytes:
            raise ArchiveError(f"members totalling more than the limit of {limits.total_bytes} bytes")
        if info.file_size > limits.ratio_from and info.file_size > limits.ratio * max(info.compress_size, 1):
            raise ArchiveError(f"a member compressed {info.file_size / max(info.compress_size, 1):.0f}:1, more than {limits.ratio:.0f}:1")


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    """One ``.npy`` member, its header checked against its size before the data is read."""
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f, max_header_size=_NPY_HEADER_LIMIT)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f, max_header_size=_NPY_HEADER_LIMIT)
        else:
            raise ArchiveError(f"member {info.filename[:40]!r}: .npy version {version}")
        if dtype.hasobject:
            raise ArchiveError(f"member {info.filename[:40]!r} holds Python objects")
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        if f.tell() + nbytes != info.file_size:
            raise ArchiveError(f"member {info.filename[:40]!r}: its header does not match its size")
        buffer = bytearray(nbytes)
        if typing.cast(io.BufferedIOBase, f).readinto(memoryview(buffer)) != nbytes:
            raise ArchiveError(f"member {info.filename[:40]!r} is truncated")
    array = np.frombuffer(buffer, dtype=dtype, count=count)
    return array.reshape(shape, order="F" if fortran else "C")


def read_npz(
    path: str | os.PathLike[str], limits: ArchiveLimits = DEFAULT_LIMITS, *, member_bytes: typing.Mapping[str, int] | None = None
) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` (names without ``.npy``), every limit checked before any member is unpacked.

    ``member_bytes`` caps single members by array name (e.g. a JSON header).

    Raises ``FileNotFoundError`` for a missing file and :class:`ArchiveError`
    (a ``ValueError`` whose text is the reason, one line) for anything refused or damaged.
    """
    path = os.fspath(path)
    info = os.stat(path)
    if not stat.S_ISREG(info.st_mode):
        raise ArchiveError("not a regular file")
    if info.st_size > limits.total_bytes + limits.directory_bytes:
        raise ArchiveError(f"{info.st_size} bytes, more than the limit of {limits.total_bytes}")
    try:
        with open(path, "rb") as f:
            entries, cd_size = _end_record(f, info.st_size)
            if entries > limits.members:
                raise ArchiveError(f"{entries} members, more than {limits.members}")
            if cd_size > limits.directory_bytes:
                raise ArchiveError(f"a zip directory of {cd_size} bytes, more than {limits.directory_bytes}")
            with zipfile.ZipFile(f) as archive:
                infos = archive.infolist()
                named = {f"{k}.npy": v for k, v in (member_bytes or {}).items()}
                _check_members(infos, limits, info.st_size, named)
                arrays: dict[str, np.ndarray] = {}
                for member in infos:
                    name = member.filename[:-4] if member.filename.endswith(".npy") else member.filename
                    if name in arrays:
                        raise ArchiveError(f"member {name[:40]!r} twice")
                    arrays[name] = _read_member(archive, member)
    except (ArchiveError, FileNotFoundError, PermissionError):
        raise
    except Exception as exc:  # zlib.error, tokenize.TokenError from a .npy header ...: all one line
        reason = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise ArchiveError(f"damaged archive ({type(exc).__name__}: {reason})") from None
    return arrays


def _parse_json(data: bytes) -> typing.Any:
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError("JSON that is not UTF-8") from None
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON (line {exc.lineno})") from None


def read_json(path: str | os.PathLike[str], max_bytes: int = MAX_JSON_BYTES) -> typing.Any:
    """A JSON file (a model's ``model.json``, a scene), its size checked before it is read; one-line ValueError if refused.

    ``FileNotFoundError`` (an ``OSError``) for a missing file.
    """
    info = os.stat(path)
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"{os.path.basename(path)} is not a regular file")
    if info.st_size > max_bytes:
        raise ValueError(f"{os.path.basename(path)} is {info.st_size} bytes, more than the limit of {max_bytes}")
    with open(path, "rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ValueError(f"{os.path.basename(path)} is more than the limit of {max_bytes} bytes")
    return _parse_json(data)


def write_npz(file: str | os.PathLike[str], arrays: typing.Mapping[str, np.ndarray], *, compressed: bool = False) -> None:
    """Write ``arrays`` to one ``.npz`` at exactly ``file`` (no ``.npz`` appended), atomically.

    Arrays of Python objects are refused (ValueError): they would be pickled, and no reader here unpickles.
    """
    for name, array in arrays.items():
        if np.asarray(array).dtype.hasobject:
            raise ValueError(f"array {name!r} holds Python objects; a model file holds plain arrays only")
    with atomic_open(file, "wb") as f:
        if compressed:
            np.savez_compressed(f, **arrays)  # type: ignore[arg-type]  # numpy's stub types the keyword arrays as its allow_pickle flag
        else:
            np.savez(f, **arrays)  # type: ignore[arg-type]  # the same stub


def write_arrays(
    path: str | os.PathLike[str], header: typing.Mapping[str, typing.Any], arrays: typing.Mapping[str, np.ndarray], *, compressed: bool = False
) -> None:
    """Write ``header`` (JSON-able, with ``format`` and ``version``) and ``arrays`` to one ``.npz``, atomically."""
    entries = {"header": np.frombuffer(json.dumps(dict(header)).encode("utf-8"), dtype=np.uint8), **arrays}
    write_npz(path, entries, compressed=compressed)


def read_header_and_arrays(path: str | os.PathLike[str], limits: ArchiveLimits = DEFAULT_LIMITS) -> tuple[typing.Any, dict[str, np.ndarray]]:
    """The parsed JSON header and the other arrays of a file :func:`write_arrays` wrote, whatever its format.

    Raises ``FileNotFoundError`` / ``OSError`` when it cannot be read and a
    ValueError whose text is the one-line reason (without the path) when it is refused.
    """
    arrays = read_npz(path, limits, member_bytes={"header": MAX_JSON_BYTES + _NPY_HEADER_LIMIT})
    if "header" not in arrays:
        raise ValueError("no header")
    raw = arrays.pop("header")
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ValueError("a header that is not JSON bytes")
    if raw.size > MAX_JSON_BYTES:
        raise ValueError(f"a header of {raw.size} bytes, more than the limit of {MAX_JSON_BYTES}")
    return _parse_json(raw.tobytes()), arrays


def read_arrays(
    path: str | os.PathLike[str], fmt: str, version: int, limits: ArchiveLimits = DEFAULT_LIMITS
) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
    """The header and arrays of a file :func:`write_arrays` wrote; a one-line ValueError saying why not.

    The archive is checked against ``limits`` before anything is unpacked.
    """
    where = os.fspath(path)
    try:
        header, arrays = read_header_and_arrays(path, limits)
    except FileNotFoundError:
        raise ValueError(f"{where}: no such model file") from None
    except OSError as exc:
        raise ValueError(f"{where}: cannot read the model file ({exc.strerror or type(exc).__name__})") from None
    except ValueError as exc:
        raise ValueError(f"{where}: not a model file ({str(exc).splitlines()[0] if str(exc) else 'damaged'})") from None
    if not isinstance(header, dict) or header.get("format") != fmt:
        raise ValueError(f"{where}: not a {fmt} model")
    if header.get("version") != version:
        raise ValueError(f"{where}: model version {str(header.get('version'))[:20]!r}, this groundling reads version {version}")
    return header, arrays
