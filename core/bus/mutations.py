"""Hostile variants of real encoded frames: what a buggy or malicious peer could send.

Used by ``bench/fuzz_codec.py`` (a seeded mutation fuzzer) and by the codec's
property tests (hypothesis drives the same mutations through its own
``random.Random``), so both attack the decoder the same ways:

* the header's JSON: a field's value swapped for another type, a huge or
  non-finite number (``NaN``, ``1e999``, a 5000-digit integer), deep nesting, a
  lone surrogate, missing and extra keys, another message type's name, a wrong
  schema, array descriptions with other dtypes, shapes, fields or keys, and
  the same buffer bytes described as another dtype or shape of the same size;
* the bytes: truncation, extension, bit flips, a wrong header length, NaN and
  infinities written into array buffers, headers spliced onto other buffers,
  and plain random bytes.

:func:`outcome` classifies what :func:`~groundling.bus.codec.decode` made of
one input: ``accepted`` (a valid message of a registered type, which also
encodes and decodes again), ``refused`` (a :class:`MessageError`), or anything
else, which is an escape and a bug.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import random
import struct
import typing

from groundling.bus.codec import MAGIC, MessageError, decode, encode, registered_types
from groundling.bus.fields import FieldError, validate

__all__ = ["Outcome", "mutate", "outcome", "split"]

_HEAD = struct.Struct("<4sI")
_RAW = "\x00RAW{}\x00"  # a placeholder whose JSON form is replaced by a raw literal

RAW_LITERALS = (
    "NaN",
    "Infinity",
    "-Infinity",
    "1e999",
    "-1e999",
    "1e-400",
    "-0.0",
    "9007199254740993",
    "1" + "0" * 40,
    "-" + "9" * 400,
    "9" * 5000,
    "1." + "1" * 3000,
    "[" * 33 + "]" * 33,
    "[" * 3000 + "]" * 3000,
    '{"a":' * 40 + "1" + "}" * 40,
    '"\\ud800"',
    '"x\\udfff"',
    '"\\u0000"',
    "[" * 31 + "1" + "]" * 31,
)
WEIRD_VALUES: tuple[typing.Any, ...] = (
    None,
    True,
    False,
    0,
    -1,
    1,
    2**53,
    -(2**53),
    2**63,
    0.5,
    -0.5,
    640.5,
    1e308,
    -1e308,
    5e-324,
    "",
    "x",
    "0.5",
    "open",
    "width",
    "shoulder",
    "x" * 70,
    "x" * 70000,
    "é\u2028\U0001f916",
    [],
    [1, 2],
    [0.5] * 16,
    ["a"],
    {},
    {"a": 1},
    {"": None},
    [[[]]],
    {"a": {"b": [1.5]}},
    [None],
    ["x"] * 100,
)
DTYPES = ("uint8", "uint16", "int16", "int32", "int64", "float32", "float64", "bool", "object", "float16", "<f8", "", 7, None)
SHAPES: tuple[typing.Any, ...] = (
    [],
    [0],
    [1],
    [7],
    [3, 7],
    [2, 2, 2, 2],
    [1, 1, 1, 1, 1],
    [-1],
    [2**62, 2**62],
    [2**31, 2**31, 2**31, 2**31],
    [1.5],
    [True],
    ["7"],
    None,
    7,
    [0, 2**40],
    [10**30],
    [[3]],
    {"a": 1},
)
_FLOAT_PATTERNS = (
    struct.pack("<d", float("nan")),
    struct.pack("<d", float("inf")),
    struct.pack("<d", -float("inf")),
    struct.pack("<f", float("nan")) * 2,
    struct.pack("<f", float("inf")) * 2,
    b"\xff" * 8,
    b"\x00" * 8,
)


class Outcome(typing.NamedTuple):
    """``result`` is accepted, refused or escape; ``detail`` the kind, or the exception's type name."""

    result: str
    detail: str


def split(frame: bytes) -> tuple[dict[str, typing.Any], bytes]:
    """The header (parsed) and the buffers of a well-formed frame."""
    _magic, length = _HEAD.unpack_from(frame)
    return json.loads(frame[_HEAD.size : _HEAD.size + length]), frame[_HEAD.size + length :]


def assemble(header_text: bytes, buffers: bytes) -> bytes:
    """A frame with a correct length field around any header bytes."""
    return _HEAD.pack(MAGIC, len(header_text)) + header_text + buffers


def _dump(header: typing.Any, raws: list[str]) -> bytes:
    text = json.dumps(header, separators=(",", ":"))
    for i, raw in enumerate(raws):
        text = text.replace(json.dumps(_RAW.format(i)), raw)
    return text.encode("utf-8", errors="surrogatepass")


# -- structured mutations of the header -------------------------------------------------


def _weird(rng: random.Random, raws: list[str]) -> typing.Any:
    if rng.random() < 0.35:
        raws.append(rng.choice(RAW_LITERALS))
        return _RAW.format(len(raws) - 1)
    value = copy.deepcopy(rng.choice(WEIRD_VALUES))  # later mutations may change it in place
    if rng.random() < 0.1:
        value = [value] if rng.random() < 0.5 else {"k": value}
    return value


def _all_field_names() -> list[str]:
    types = registered_types()
    return _field_names_of(tuple(sorted(types)), tuple(types[n] for n in sorted(types)))


@functools.lru_cache(maxsize=4)
def _field_names_of(_names: tuple[str, ...], classes: tuple[type, ...]) -> list[str]:
    return sorted({f.name for cls in classes for f in dataclasses.fields(cls)})


def _m_value(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    fields = h.get("fields")
    if isinstance(fields, dict) and fields:
        name = rng.choice(sorted(fields))
        current = fields[name]
        if isinstance(current, list) and current and rng.random() < 0.5:
            current[rng.randrange(len(current))] = _weird(rng, raws)
        elif isinstance(current, dict) and current and rng.random() < 0.5:
            current[rng.choice(sorted(current))] = _weird(rng, raws)
        else:
            fields[name] = _weird(rng, raws)


def _m_missing_extra(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    fields = h.get("fields")
    if not isinstance(fields, dict):
        return
    if fields and rng.random() < 0.5:
        del fields[rng.choice(sorted(fields))]
    else:
        name = rng.choice(_all_field_names()) if rng.random() < 0.7 else rng.choice(["", "__class__", "x" * 300, "stomp"])
        fields[name] = _weird(rng, raws)


def _m_type(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    if rng.random() < 0.8:
        h["type"] = rng.choice(sorted(registered_types()))  # another type's fields under this name
        h["schema"] = getattr(registered_types()[h["type"]], "SCHEMA")  # noqa: B009 - set by @message, unknown to the type checker
    else:
        h["type"] = _weird(rng, raws)


def _m_schema(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    h["schema"] = rng.choice([0, 2, -1, True, 1.0, "1", None, 10**40]) if rng.random() < 0.8 else _weird(rng, raws)


def _m_array(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    arrays = h.get("arrays")
    if not isinstance(arrays, list):
        return
    if not arrays or rng.random() < 0.15:
        field = rng.choice(_all_field_names())
        arrays.append({"field": field, "dtype": rng.choice(DTYPES[:8]), "shape": rng.choice(SHAPES[:6])})
        return
    i = rng.randrange(len(arrays))
    spec = arrays[i]
    choice = rng.randrange(7)
    if not isinstance(spec, dict):
        arrays[i] = _weird(rng, raws)
    elif choice == 0:
        spec["dtype"] = rng.choice(DTYPES)
    elif choice == 1:
        spec["shape"] = rng.choice(SHAPES)
    elif choice == 2 and isinstance(spec.get("shape"), list) and spec["shape"]:
        k = rng.randrange(len(spec["shape"]))
        n = spec["shape"][k] if isinstance(spec["shape"][k], int) else 1
        spec["shape"][k] = rng.choice([0, 1, n + 1, n - 1, 2 * n, 10**6])
    elif choice == 3:
        spec["field"] = rng.choice(_all_field_names()) if rng.random() < 0.7 else _weird(rng, raws)
    elif choice == 4 and spec:
        del spec[rng.choice(sorted(spec))]
    elif choice == 5:
        arrays.append(dict(spec))  # the same array twice
    else:
        del arrays[i]


_ITEMSIZE = {"uint8": 1, "bool": 1, "uint16": 2, "int16": 2, "int32": 4, "float32": 4, "int64": 8, "float64": 8}


def _m_array_view(rng: random.Random, h: dict[str, typing.Any], _raws: list[str]) -> None:
    """The same buffer bytes described another way: another dtype or another shape of the same size.

    The frame stays exactly as long as its arrays say, so the field checks (dtype,
    ndim, shape) are what must refuse it, not the byte count.
    """
    arrays = h.get("arrays")
    candidates = [a for a in arrays if _plain_array(a)] if isinstance(arrays, list) else []
    if not candidates:
        return
    spec = rng.choice(candidates)
    count = 1
    for n in spec["shape"]:
        count *= n
    nbytes = count * _ITEMSIZE[spec["dtype"]]
    if rng.random() < 0.5:
        dtype = rng.choice([d for d, size in _ITEMSIZE.items() if nbytes % size == 0])
        spec["dtype"], count = dtype, nbytes // _ITEMSIZE[dtype]
    shapes = [[count], [1, count], [count, 1], [1, 1, count], [1, 1, 1, count]]
    for k in (2, 3, 4, 7):
        if count and count % k == 0:
            shapes += [[k, count // k], [count // k, k], [count // k, k, 1]]
    spec["shape"] = rng.choice(shapes)


def _plain_array(spec: typing.Any) -> bool:
    return (
        isinstance(spec, dict)
        and spec.get("dtype") in _ITEMSIZE
        and isinstance(spec.get("shape"), list)
        and all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n < 2**24 for n in spec["shape"])
    )


def _m_top(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    key = rng.choice(["type", "schema", "fields", "arrays", "extra"])
    if rng.random() < 0.4 and key in h:
        del h[key]
    else:
        h[key] = _weird(rng, raws)


def _m_nest(rng: random.Random, h: dict[str, typing.Any], raws: list[str]) -> None:
    depth = rng.choice([2, 8, 20, 29, 30, 31, 32, 33, 40, 100, 5000])
    value: typing.Any = rng.choice([1, 0.5, "x", None])
    if depth > 200:  # deeper than json.dumps should be asked to nest: written as text
        raws.append("[" * depth + "1" + "]" * depth if rng.random() < 0.5 else '{"k":' * depth + "1" + "}" * depth)
        value = _RAW.format(len(raws) - 1)
    for _ in range(depth if depth <= 200 else 0):
        value = [value] if rng.random() < 0.5 else {"k": value}
    fields = h.get("fields")
    if isinstance(fields, dict) and fields and rng.random() < 0.8:
        fields[rng.choice(sorted(fields))] = value
    else:
        h["fields"] = value


STRUCTURED = (
    *[_m_value] * 8,
    _m_missing_extra,
    _m_missing_extra,
    _m_type,
    _m_schema,
    _m_array,
    _m_array,
    _m_array,
    _m_array_view,
    _m_array_view,
    _m_top,
    _m_nest,
)


# -- byte mutations ----------------------------------------------------------------------


def _b_flip(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    if not data:
        return data
    out = bytearray(data)
    header_end = min(len(out), 8 + int.from_bytes(out[4:8], "little")) if len(out) >= 8 else len(out)
    for _ in range(rng.randint(1, 8)):
        i = rng.randrange(header_end) if rng.random() < 0.7 else rng.randrange(len(out))
        out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def _b_truncate(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    return data[: rng.randrange(len(data) + 1)] if data else data


def _b_extend(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    return data + rng.randbytes(rng.choice([1, 2, 7, 8, 64]))


def _b_length(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    if len(data) < 8:
        return data
    length = int.from_bytes(data[4:8], "little")
    new = rng.choice([0, 1, length - 1, length + 1, length + 8, len(data), len(data) - 8, 2**20, 2**20 + 1, 2**32 - 1])
    return data[:4] + (new % 2**32).to_bytes(4, "little") + data[8:]


def _b_header_bytes(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    if len(data) < 9:
        return data
    length = int.from_bytes(data[4:8], "little")
    header, rest = bytearray(data[8 : 8 + length]), data[8 + length :]
    if not header:
        return data
    i = rng.randrange(len(header))
    piece = rng.choice([b"", b"\xff", b"\xc3", b'"', b"\\", b"{", b"[", b"]", b"}", b",", b":", b"0", b"-", b"e", b"\x00", b"NaN"])
    op = rng.randrange(3)
    if op == 0:
        header[i : i + 1] = piece
    elif op == 1:
        header[i:i] = piece
    else:
        del header[i : i + rng.randint(1, 16)]
    return assemble(bytes(header), rest)


def _b_buffer_values(rng: random.Random, data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    if len(data) < 8:
        return data
    start = 8 + int.from_bytes(data[4:8], "little")
    if start + 8 > len(data):
        return data
    i = rng.randrange(start, len(data) - 7)
    if rng.random() < 0.5:
        i = start + ((i - start) // 8) * 8  # on a float64 boundary
    return data[:i] + rng.choice(_FLOAT_PATTERNS) + data[i + 8 :]


def _b_splice(rng: random.Random, data: bytes, others: typing.Sequence[bytes]) -> bytes:
    if len(data) < 8 or not others:
        return data
    other = rng.choice(others)
    head = 8 + int.from_bytes(data[4:8], "little")
    other_head = 8 + int.from_bytes(other[4:8], "little")
    return data[:head] + other[other_head:]


def _b_random(rng: random.Random, _data: bytes, _others: typing.Sequence[bytes]) -> bytes:
    body = rng.randbytes(rng.choice([0, 3, 8, 16, 64, 300]))
    return MAGIC + body if rng.random() < 0.5 else body


BYTES = (_b_flip, _b_flip, _b_truncate, _b_extend, _b_length, _b_header_bytes, _b_header_bytes, _b_buffer_values, _b_buffer_values, _b_splice, _b_random)


def mutate(rng: random.Random, frame: bytes, others: typing.Sequence[bytes] = ()) -> bytes:
    """One hostile variant of a well-formed ``frame``: 1-3 header mutations, byte mutations, or both."""
    mode = rng.random()
    data = frame
    if mode < 0.6:
        header, buffers = split(frame)
        raws: list[str] = []
        for _ in range(rng.choice((1, 1, 1, 2, 3))):
            rng.choice(STRUCTURED)(rng, header, raws)
        data = assemble(_dump(header, raws), buffers)
    if mode >= 0.45:
        for _ in range(rng.choice((1, 1, 2))):
            data = rng.choice(BYTES)(rng, data, others)
    return data


def outcome(data: bytes) -> Outcome:
    """What decoding ``data`` gave: accepted (checked valid, and it round-trips), refused, or an escape."""
    try:
        msg = decode(data)
    except MessageError as exc:
        return Outcome("refused", exc.kind)
    except Exception as exc:  # this is what the fuzzer counts
        return Outcome("escape", type(exc).__name__)
    try:
        validate(msg)
    except FieldError as exc:
        return Outcome("escape", f"accepted-invalid {type(msg).__name__}.{exc.field}")
    except Exception as exc:
        return Outcome("escape", f"validate-{type(exc).__name__}")
    try:
        decode(encode(msg), type(msg))
    except Exception as exc:
        return Outcome("escape", f"round-trip-{type(exc).__name__}")
    return Outcome("accepted", type(msg).__name__)
