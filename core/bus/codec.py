"""Binary framing for bus messages: a JSON header and raw array buffers.

A frame is::

    b"GLNG"  magic
    u32      header length (little endian)
    header   UTF-8 JSON: {"type", "schema", "fields", "arrays": [{"field", "dtype", "shape"}]}
    buffers  each array's bytes, C order, in the order listed

Small values travel in the JSON header; numpy arrays travel as raw buffers
(little endian, C order), so a 640x480 RGB-D frame is copied once when it is
framed and never re-encoded. Decoded arrays are read-only views on the received
frame — zero copies on the way in; ``.copy()`` one to change it. Every
message type is a dataclass registered with :func:`message` under a type name
and a schema version; decoding checks both, so a sender built against another
schema is refused with a clear reason instead of being misread. Nothing is ever
unpickled.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import struct
import typing

import numpy as np

MAGIC = b"GLNG"
_HEAD = struct.Struct("<4sI")
DEFAULT_MAX_BYTES = 64 * 1024 * 1024  # a 640x480 RGB-D frame is ~2.1 MB
_ALLOWED_DTYPES = {"uint8", "uint16", "int16", "int32", "int64", "float32", "float64", "bool"}

T = typing.TypeVar("T")

_REGISTRY: dict[str, type] = {}


@functools.lru_cache(maxsize=None)
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.lru_cache(maxsize=64)
def _dtype(name: str) -> np.dtype | None:
    """The little-endian dtype for an allowed name, or None (cached: dtype lookups are slow)."""
    return np.dtype(name).newbyteorder("<") if name in _ALLOWED_DTYPES else None


class MessageError(ValueError):
    """A frame that cannot be decoded; ``kind`` groups errors for counting and logging once."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind


def message(type_name: str, schema: int) -> typing.Callable[[type[T]], type[T]]:
    """Class decorator: register a dataclass as a bus message type."""

    def register(cls: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__} must be a dataclass to be a message")
        if type_name in _REGISTRY and _REGISTRY[type_name] is not cls:
            raise TypeError(f"message type {type_name!r} is already registered by {_REGISTRY[type_name].__name__}")
        cls.MESSAGE_TYPE = type_name  # type: ignore[attr-defined]
        cls.SCHEMA = schema  # type: ignore[attr-defined]
        _REGISTRY[type_name] = cls
        return cls

    return register


def encode(msg: object) -> bytes:
    """Frame a registered message: JSON for plain fields, raw buffers for arrays."""
    cls = type(msg)
    if not hasattr(cls, "MESSAGE_TYPE"):
        raise TypeError(f"{cls.__name__} is not a registered message type")
    fields: dict[str, typing.Any] = {}
    arrays: list[dict[str, typing.Any]] = []
    buffers: list[memoryview] = []
    for name in _field_names(cls):
        value = getattr(msg, name)
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value, dtype=value.dtype.newbyteorder("<"))
            arrays.append({"field": name, "dtype": array.dtype.name, "shape": list(array.shape)})
            buffers.append(memoryview(array).cast("B") if array.size else memoryview(b""))
        else:
            fields[name] = value
    header = json.dumps(
        {"type": cls.MESSAGE_TYPE, "schema": cls.SCHEMA, "fields": fields, "arrays": arrays},  # type: ignore[attr-defined]
        separators=(",", ":"),
    ).encode("utf-8")
    return b"".join([_HEAD.pack(MAGIC, len(header)), header, *buffers])  # the one copy of each array


def decode(data: bytes | bytearray | memoryview, expected: type[T] | None = None, *, max_bytes: int = DEFAULT_MAX_BYTES) -> T:
    """Decode a frame, checking size, magic, type, schema version and fields."""
    view = memoryview(data)
    if len(view) > max_bytes:
        raise MessageError("oversized", f"{len(view)} bytes exceeds the limit of {max_bytes}")
    if len(view) < _HEAD.size:
        raise MessageError("malformed", f"frame of {len(view)} bytes is shorter than its header")
    magic, header_len = _HEAD.unpack_from(view)
    if magic != MAGIC:
        raise MessageError("malformed", "not a groundling frame (bad magic)")
    body = _HEAD.size + header_len
    if body > len(view):
        raise MessageError("malformed", "header runs past the end of the frame")
    try:
        header = json.loads(bytes(view[_HEAD.size:body]).decode("utf-8"))
        type_name, schema, fields, arrays = header["type"], header["schema"], header["fields"], header["arrays"]
    except (ValueError, KeyError, TypeError) as exc:
        raise MessageError("malformed", f"unreadable header ({exc})") from None
    cls = _REGISTRY.get(type_name)
    if cls is None:
        raise MessageError("unknown-type", f"no message type {type_name!r}")
    if expected is not None and cls is not expected:
        raise MessageError("wrong-type", f"expected {expected.MESSAGE_TYPE!r}, got {type_name!r}")  # type: ignore[attr-defined]
    if schema != cls.SCHEMA:  # type: ignore[attr-defined]
        raise MessageError("wrong-version", f"{type_name} schema {schema!r}, this build reads schema {cls.SCHEMA}")  # type: ignore[attr-defined]
    if not isinstance(fields, dict) or not isinstance(arrays, list):
        raise MessageError("malformed", "header fields/arrays have the wrong shape")
    offset = body
    values = dict(fields)
    for spec in arrays:
        try:
            dtype, shape, name = _dtype(spec["dtype"]), tuple(int(n) for n in spec["shape"]), spec["field"]
        except (KeyError, TypeError, ValueError) as exc:
            raise MessageError("malformed", f"bad array description ({exc})") from None
        if dtype is None or any(n < 0 for n in shape):
            raise MessageError("malformed", f"array {name!r} has unsupported dtype or shape")
        nbytes = math.prod(shape) * dtype.itemsize
        if offset + nbytes > len(view):
            raise MessageError("malformed", f"array {name!r} runs past the end of the frame")
        values[name] = np.frombuffer(view, dtype=dtype, count=nbytes // dtype.itemsize if dtype.itemsize else 0, offset=offset).reshape(shape)
        offset += nbytes
    if offset != len(view):
        raise MessageError("malformed", f"{len(view) - offset} trailing bytes")
    unknown = set(values).difference(_field_names(cls))
    if unknown:
        raise MessageError("malformed", f"{type_name} has no field(s) {', '.join(sorted(unknown))}")
    try:
        return cls(**values)  # type: ignore[return-value]
    except (TypeError, ValueError) as exc:
        raise MessageError("malformed", f"{type_name}: {exc}") from None
