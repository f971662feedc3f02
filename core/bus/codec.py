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

Frames come from the network, so decoding trusts nothing: the header is at most
:data:`MAX_HEADER_BYTES` and its JSON nesting at most :data:`MAX_DEPTH` deep
(counted on the bytes before the parser can recurse), an integer literal longer
than :data:`MAX_INT_DIGITS` is never converted (its field's check refuses it by
name), arrays at most :data:`MAX_NDIM` dimensions and
exactly the bytes the frame holds; then every field is checked against its
declared type and limits (:mod:`groundling.bus.fields`) before the message
type's own ``__post_init__`` runs. :func:`decode` raises only
:class:`MessageError`, whatever the bytes; ``kind`` says which check refused
the frame and, for ``invalid-field``, ``field`` names the field. An unexpected
exception is still turned into ``MessageError("internal", ...)`` as the last line
of defence, and counted (:func:`boundary_escapes`) so the fuzzer
(``bench/fuzz_codec.py``) can show that it is never reached.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import json
import logging
import re
import struct
import sys
import threading
import typing

import numpy as np

from groundling.bus.fields import FieldError, HugeInteger, check_values, spec_of

log = logging.getLogger("groundling.bus")

MAGIC = b"GLNG"
_HEAD = struct.Struct("<4sI")
DEFAULT_MAX_BYTES = 64 * 1024 * 1024  # a 640x480 RGB-D frame is ~2.1 MB
MAX_HEADER_BYTES = 1024 * 1024  # the JSON header; a frame's is a few hundred bytes
MAX_DEPTH = 32  # JSON nesting of the header (the header itself is 1)
MAX_INT_DIGITS = 30  # characters of an integer literal converted (fields hold |x| < 2**53)
MAX_NDIM = 4  # dimensions of an array
_HEADER_KEYS = frozenset({"type", "schema", "fields", "arrays"})
_ARRAY_KEYS = frozenset({"field", "dtype", "shape"})
_ALLOWED_DTYPES = {"uint8", "uint16", "int16", "int32", "int64", "float32", "float64", "bool"}
_JSON_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_BRACKET_STEP = np.zeros(256, dtype=np.int8)
_BRACKET_STEP[[ord("["), ord("{")]] = 1
_BRACKET_STEP[[ord("]"), ord("}")]] = -1

T = typing.TypeVar("T")

_REGISTRY: dict[str, type] = {}
_ESCAPES: collections.Counter[str] = collections.Counter()
_ESCAPES_LOCK = threading.Lock()


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.lru_cache(maxsize=64)
def _dtype(name: str) -> np.dtype | None:
    """The little-endian dtype for an allowed name, or None (cached: dtype lookups are slow)."""
    return np.dtype(name).newbyteorder("<") if name in _ALLOWED_DTYPES else None


class MessageError(ValueError):
    """A frame that cannot be decoded; ``kind`` groups errors for counting and logging once.

    ``field`` names the offending field for ``invalid-field`` errors about one
    field (None otherwise); ``detail`` is the one-line reason without the kind.
    """

    def __init__(self, kind: str, detail: str, field: str | None = None) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail
        self.field = field


def message(type_name: str, schema: int) -> typing.Callable[[type[T]], type[T]]:
    """Class decorator: register a dataclass as a bus message type.

    The field checks are compiled here when the annotations can already be
    resolved (an unsupported annotation is a TypeError at import), else on first use.
    """

    def register(cls: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__} must be a dataclass to be a message")
        if type_name in _REGISTRY and _REGISTRY[type_name] is not cls:
            raise TypeError(f"message type {type_name!r} is already registered by {_REGISTRY[type_name].__name__}")
        with contextlib.suppress(NameError):  # a forward reference the module defines later: compiled on first decode
            spec_of(cls)
        cls.MESSAGE_TYPE = type_name  # type: ignore[attr-defined]
        cls.SCHEMA = schema  # type: ignore[attr-defined]
        _REGISTRY[type_name] = cls
        return cls

    return register


def registered_types() -> dict[str, type]:
    """Every registered message type by its type name (a copy)."""
    return dict(_REGISTRY)


def boundary_escapes() -> dict[str, int]:
    """How many unexpected exceptions, by type name, the last line of defence in :func:`decode` caught."""
    with _ESCAPES_LOCK:
        return dict(_ESCAPES)


_HEADER_JSON = json.JSONEncoder(separators=(",", ":"))  # what json.dumps(..., separators=...) builds anew each call
_LITTLE_ENDIAN_HOST = sys.byteorder == "little"
_AS_IS_BYTE_ORDERS = frozenset("<|=") if _LITTLE_ENDIAN_HOST else frozenset("<|")  # byte orders that are little endian already


@functools.cache
def _header_start(cls: type) -> str:
    """The header's fixed opening for a message type, ``{"type":...,"schema":...,"fields":``."""
    return '{"type":' + json.dumps(cls.MESSAGE_TYPE) + ',"schema":' + json.dumps(cls.SCHEMA) + ',"fields":'  # type: ignore[attr-defined]


@functools.lru_cache(maxsize=64)
def _dtype_name(dtype: np.dtype) -> str:
    """``dtype.name``, cached: numpy computes the name in Python on every access."""
    return dtype.name


def _wire_array(value: np.ndarray) -> np.ndarray:
    """``value`` as the frame carries it: C order, little endian; the array itself when it already is (no copy)."""
    if value.flags.c_contiguous and value.dtype.byteorder in _AS_IS_BYTE_ORDERS:
        return value
    return np.ascontiguousarray(value, dtype=value.dtype.newbyteorder("<"))


def encode(msg: object) -> bytes:
    """Frame a registered message: JSON for plain fields, raw buffers for arrays.

    The frame is built by one ``bytes.join`` over the header and memoryviews of
    the arrays' own buffers, so each array is copied exactly once, straight
    from its buffer into the frame (zenoh's ``put`` takes bytes or a bytearray,
    one buffer, and copies it once more into its own; it has no
    several-buffer payload). The header's fixed parts are built once per type.
    """
    cls: type = type(msg)
    if not hasattr(cls, "MESSAGE_TYPE"):
        raise TypeError(f"{cls.__name__} is not a registered message type")
    fields: dict[str, typing.Any] = {}
    arrays: list[str] = []
    buffers: list[memoryview | bytes] = []
    for name in _field_names(cls):
        value = getattr(msg, name)
        if isinstance(value, np.ndarray):
            array = _wire_array(value)
            # the description as json.dumps writes {"field", "dtype", "shape"}: field and dtype names need no escaping
            arrays.append(f'{{"field":"{name}","dtype":"{_dtype_name(array.dtype)}","shape":[{",".join(map(str, array.shape))}]}}')
            buffers.append(array.data.cast("B") if array.size else b"")
        else:
            fields[name] = value
    header = (_header_start(cls) + _HEADER_JSON.encode(fields) + ',"arrays":[' + ",".join(arrays) + "]}").encode("utf-8")
    if len(header) > MAX_HEADER_BYTES:
        raise ValueError(f"{cls.__name__}: header of {len(header)} bytes exceeds the limit of {MAX_HEADER_BYTES}")
    return b"".join([_HEAD.pack(MAGIC, len(header)), header, *buffers])  # the one copy of each array


def decode(data: bytes | bytearray | memoryview, expected: type[T] | None = None, *, max_bytes: int = DEFAULT_MAX_BYTES) -> T:
    """Decode a frame, checking size, magic, header, type, schema version, arrays and every field.

    Raises only :class:`MessageError`.
    """
    try:
        return _decode(data, expected, max_bytes)
    except MessageError:
        raise
    except Exception as exc:  # the last line of defence; counted, and the fuzzer shows it is not reached
        with _ESCAPES_LOCK:
            _ESCAPES[type(exc).__name__] += 1
        log.error("unexpected %s while decoding a frame: %s", type(exc).__name__, exc, exc_info=True)
        raise MessageError("internal", f"unexpected {type(exc).__name__} while decoding") from None


def _decode(data: bytes | bytearray | memoryview, expected: type[T] | None, max_bytes: int) -> T:
    view = _byte_view(data)
    if len(view) > max_bytes:
        raise MessageError("oversized", f"{len(view)} bytes exceeds the limit of {max_bytes}")
    if len(view) < _HEAD.size:
        raise MessageError("malformed", f"frame of {len(view)} bytes is shorter than its header")
    magic, header_len = _HEAD.unpack_from(view)
    if magic != MAGIC:
        raise MessageError("malformed", "not a groundling frame (bad magic)")
    if header_len > MAX_HEADER_BYTES:
        raise MessageError("oversized", f"header of {header_len} bytes exceeds the limit of {MAX_HEADER_BYTES}")
    body = _HEAD.size + header_len
    if body > len(view):
        raise MessageError("malformed", "header runs past the end of the frame")
    type_name, schema, fields, arrays = _read_header(bytes(view[_HEAD.size : body]))
    cls = _REGISTRY.get(type_name)
    if cls is None:
        raise MessageError("unknown-type", f"no message type {_clip(type_name)}")
    if expected is not None and cls is not expected:
        raise MessageError("wrong-type", f"expected {getattr(expected, 'MESSAGE_TYPE', expected.__name__)!r}, got {type_name!r}")
    if schema != cls.SCHEMA:  # type: ignore[attr-defined]
        raise MessageError("wrong-version", f"{type_name} schema {schema!r}, this build reads schema {cls.SCHEMA}")  # type: ignore[attr-defined]
    names = _field_names(cls)
    unknown = set(fields).difference(names)
    if unknown:
        raise MessageError("malformed", f"{type_name} has no field(s) {_short(', '.join(map(repr, sorted(unknown))), 120)}")
    values = dict(fields)
    offset = _read_arrays(view, body, arrays, names, values, type_name)
    if offset != len(view):
        raise MessageError("malformed", f"{len(view) - offset} trailing bytes")
    return _construct(cls, values)  # type: ignore[return-value]


def _byte_view(data: bytes | bytearray | memoryview) -> memoryview:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise MessageError("malformed", f"expected bytes, got {type(data).__name__}")
    view = memoryview(data)
    if not view.c_contiguous:
        raise MessageError("malformed", "frame buffer is not contiguous")
    if view.format != "B" or view.ndim != 1:
        view = view.cast("B")
    return view


def _nesting_depth(header: bytes) -> int:
    """An upper bound on the JSON nesting depth, found without recursing (brackets in strings ignored)."""
    opens = header.count(b"[") + header.count(b"{")
    if opens <= MAX_DEPTH:
        return opens
    stripped = _JSON_STRING.sub(b"", header)
    steps = _BRACKET_STEP[np.frombuffer(stripped, dtype=np.uint8)]
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


def _parse_int(text: str) -> int | HugeInteger:
    """An integer literal; a longer one than any field holds stays unconverted, for its field to refuse."""
    if len(text) > MAX_INT_DIGITS:
        return HugeInteger(len(text.lstrip("-")))
    return int(text)


_JSON = json.JSONDecoder(parse_int=_parse_int)  # NaN and Infinity parse; the field checks refuse them
_PLAIN_JSON = json.JSONDecoder()  # a header without such a run: no integer literal can be longer than MAX_INT_DIGITS characters
_LONG_DIGITS = re.compile(rb"[0-9]{%d}" % MAX_INT_DIGITS)  # a run this long may be (part of) an integer the hook must see


def _read_header(raw: bytes) -> tuple[str, int, dict[str, typing.Any], list[typing.Any]]:
    """The header's type name, schema, fields and array descriptions, or MessageError("malformed")."""
    depth = _nesting_depth(raw)
    if depth > MAX_DEPTH:
        raise MessageError("malformed", f"header nests {depth} deep (at most {MAX_DEPTH})")
    try:
        decoder = _JSON if _LONG_DIGITS.search(raw) else _PLAIN_JSON  # a Python call per integer only when one may be huge
        header = decoder.decode(raw.decode("utf-8"))
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, an over-long integer
        raise MessageError("malformed", f"unreadable header ({_short(str(exc), 120)})") from None
    if not isinstance(header, dict) or set(header) != _HEADER_KEYS:
        raise MessageError("malformed", "header must be an object with exactly type, schema, fields and arrays")
    type_name, schema, fields, arrays = header["type"], header["schema"], header["fields"], header["arrays"]
    if not isinstance(type_name, str) or not isinstance(schema, int) or isinstance(schema, bool):
        raise MessageError("malformed", "header type must be a string and schema an integer")
    if not isinstance(fields, dict) or not isinstance(arrays, list):
        raise MessageError("malformed", "header fields/arrays have the wrong shape")
    return type_name, schema, fields, arrays


def _read_arrays(view: memoryview, offset: int, arrays: list[typing.Any], names: tuple[str, ...], values: dict[str, typing.Any], type_name: str) -> int:
    """Put each described array (a read-only view on the frame) into ``values``; the offset after them."""
    if len(arrays) > len(names):
        raise MessageError("malformed", f"{len(arrays)} arrays for a {type_name} of {len(names)} fields")
    for spec in arrays:
        if not isinstance(spec, dict) or set(spec) != _ARRAY_KEYS:
            raise MessageError("malformed", "an array description must hold exactly field, dtype and shape")
        name, dtype_name, shape = spec["field"], spec["dtype"], spec["shape"]
        if not isinstance(name, str) or name not in names:
            raise MessageError("malformed", f"{type_name} has no field {_clip(name)}")
        if name in values:
            raise MessageError("malformed", f"{type_name}.{name} is given twice")
        dtype = _dtype(dtype_name) if isinstance(dtype_name, str) else None
        if dtype is None:
            raise MessageError("malformed", f"array {name!r} has unsupported dtype {_clip(dtype_name)}")
        if not isinstance(shape, list) or len(shape) > MAX_NDIM:
            raise MessageError("malformed", f"array {name!r} shape must be a list of at most {MAX_NDIM} sizes")
        remaining = len(view) - offset
        count = 1
        for n in shape:
            if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= remaining:
                raise MessageError("malformed", f"array {name!r} has a bad size in its shape")
            count *= n  # at most remaining**4: no overflow in Python integers
        nbytes = count * dtype.itemsize
        if nbytes > remaining:
            raise MessageError("malformed", f"array {name!r} runs past the end of the frame")
        values[name] = np.frombuffer(view, dtype=dtype, count=count, offset=offset).reshape(shape)
        offset += nbytes
    return offset


def _construct(cls: type, values: dict[str, typing.Any]) -> object:
    """Check every field, then build the message (its ``__post_init__`` sees only well-typed values)."""
    try:
        checked = check_values(cls, values)
    except FieldError as exc:
        raise MessageError("invalid-field", f"{cls.__name__}.{exc.field}{exc.where}: {exc.why}", exc.field) from None
    except (TypeError, NameError) as exc:  # an annotation the checker cannot read: the type's fault
        raise MessageError("unsupported-type", f"{cls.__name__} cannot be checked ({exc})") from None
    try:
        return cls(**checked)
    except FieldError as exc:
        raise MessageError("invalid-field", f"{cls.__name__}.{exc.field}{exc.where}: {exc.why}", exc.field) from None
    except ValueError as exc:
        raise MessageError("invalid-field", f"{cls.__name__}: {_short(str(exc), 200)}") from None


def _short(text: str, width: int) -> str:
    """``text`` on one line and cut to ``width`` characters, so no error quotes a whole payload."""
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _clip(value: object, width: int = 60) -> str:
    """``repr`` of a value from the wire, shortened."""
    return _short(repr(value), width)
