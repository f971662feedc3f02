"""Field checking for bus messages: every decoded value against its declared type and limits.

A frame from the network is hostile until proven otherwise. The codec hands each
decoded value to a checker compiled once per message class from the dataclass
annotations (resolved with :func:`typing.get_type_hints`) and the limits declared
on the field, so that a message type's ``__post_init__`` only ever sees values of
the types it declares (``float(self.speed)`` on a string is never reached) and the
physics loop never sees a NaN set-point.

Supported annotations: ``float`` (an int is accepted and converted, a bool is
not; finite unless the field opts out), ``int`` (not bool; ``|x| < 2**53``, what
every JSON reader keeps exactly), ``bool``, ``str`` (bounded length, valid
Unicode), ``None`` and unions with it, ``list[T]``, ``dict[str, T]`` (bare
``list`` / ``dict`` mean ``list[Any]`` / ``dict[str, Any]``), ``typing.Any`` (any
JSON value, finite numbers, bounded strings and item counts), ``typing.Literal``
and ``np.ndarray`` (dtype and shape only: never element-wise, except where a
field asks for finiteness, which the small command arrays do).

Limits are declared once, on the field::

    speed: float = dataclasses.field(default=1.0, metadata=limits(min=0.0, max=1.0, min_open=True))
    position: np.ndarray = dataclasses.field(metadata=limits(dtypes=("float64",), shape=((1, 32),), finite=True))

A check that fails raises :class:`FieldError` naming the field and saying why in
a few words ("expected a number, got str"); ``__post_init__`` invariants that
concern one field raise it too, so the codec can always say which field was bad.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing

import numpy as np

__all__ = ["LIMITS", "FieldError", "HugeInteger", "Limits", "MessageSpec", "check_values", "limits", "spec_of", "validate"]

LIMITS = "groundling.limits"  # the dataclasses.field metadata key
MAX_INT = 2**53  # |int| below this: exact in every JSON reader (and a float64)
MAX_STR = 65536  # default longest string, in characters
MAX_ITEMS = 65536  # default most items in a list or dict
MAX_KEY = 256  # longest dict key
MAX_ANY_ITEMS = 100_000  # most scalars in one typing.Any value

Checker = typing.Callable[[typing.Any], typing.Any]
Dim = int | None | tuple[int, int]


class HugeInteger:
    """What the codec's JSON parser makes of an integer literal too long to be any field's value.

    It is never converted (a 4000-digit conversion is slow and a 5000-digit one
    raises), so that the field check can refuse it by name: "expected a number,
    got an integer of 41 digits".
    """

    __slots__ = ("digits",)

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"<integer of {self.digits} digits>"


class FieldError(ValueError):
    """A value that breaks its field's declared type or limits.

    ``field`` names the field, ``where`` the place inside it (``[3]``,
    ``['names'][0]``; empty for the field itself), ``why`` says what is wrong.
    """

    def __init__(self, field: str, why: str, where: str = "") -> None:
        super().__init__(f"{field}{where}: {why}")
        self.field = field
        self.why = why
        self.where = where


class _Bad(Exception):
    """Raised inside a checker; ``where`` is the path below the field (``[3]``, ``['key']``)."""

    def __init__(self, why: str, where: str = "") -> None:
        super().__init__(why)
        self.why = why
        self.where = where


@dataclasses.dataclass(frozen=True)
class Limits:
    """What a field allows beyond its type.

    ``min``/``max`` bound numbers (``min_open``/``max_open`` make the bound
    exclusive) and apply to the numbers inside a list or dict too; ``finite``
    defaults to True for numbers and False for arrays (opt in for small arrays);
    ``min_len``/``max_len`` bound a string's characters or a list's or dict's
    items; ``dtypes`` are allowed array dtype names, ``ndim`` allowed numbers of
    dimensions, ``shape`` one entry per dimension: an exact size, None for any,
    or an inclusive ``(lo, hi)`` range.
    """

    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False
    finite: bool | None = None
    min_len: int = 0
    max_len: int | None = None
    dtypes: tuple[str, ...] | None = None
    ndim: tuple[int, ...] | None = None
    shape: tuple[Dim, ...] | None = None

    def __post_init__(self) -> None:
        if self.shape is not None and self.ndim is not None and len(self.shape) not in self.ndim:
            raise TypeError("Limits: shape and ndim disagree")


def limits(**kwargs: typing.Any) -> dict[str, Limits]:
    """``dataclasses.field(metadata=limits(...))``: declare a field's limits (see :class:`Limits`)."""
    if isinstance(kwargs.get("ndim"), int):
        kwargs["ndim"] = (kwargs["ndim"],)
    return {LIMITS: Limits(**kwargs)}


_NO_LIMITS = Limits()


def _type_name(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, np.ndarray):
        return "an array"
    if isinstance(value, HugeInteger):
        return f"an integer of {value.digits} digits"
    return type(value).__name__


# -- scalars -----------------------------------------------------------------------


def _bounds(lim: Limits) -> tuple[float, float, typing.Callable[[float], None]]:
    """(lo, hi, explain): ``lo <= x <= hi`` is the fast test (exclusive bounds nudged by one ulp)."""
    lo = -math.inf if lim.min is None else (math.nextafter(lim.min, math.inf) if lim.min_open else float(lim.min))
    hi = math.inf if lim.max is None else (math.nextafter(lim.max, -math.inf) if lim.max_open else float(lim.max))

    def explain(x: float) -> None:
        if x < lo:
            raise _Bad(f"{x!r} is below {'or at ' if lim.min_open else ''}the minimum {lim.min!r}")
        raise _Bad(f"{x!r} is above {'or at ' if lim.max_open else ''}the maximum {lim.max!r}")

    return lo, hi, explain


def _float_checker(lim: Limits) -> Checker:
    finite = lim.finite is not False
    lo, hi, explain = _bounds(lim)
    isfinite = math.isfinite

    def check(value: typing.Any) -> float:
        if type(value) is not float:
            if isinstance(value, int) and not isinstance(value, bool):
                if not -MAX_INT < value < MAX_INT:
                    raise _Bad(f"number of {len(str(abs(value)))} digits is too large")
                value = float(value)
            elif not isinstance(value, float):
                raise _Bad(f"expected a number, got {_type_name(value)}")
        if finite and not isfinite(value):
            raise _Bad(f"expected a finite number, got {value!r}")
        if not lo <= value <= hi and not math.isnan(value):
            explain(value)
        return value

    return check


def _int_checker(lim: Limits) -> Checker:
    lo, hi, explain = _bounds(lim)
    lo, hi = max(lo, -MAX_INT + 1), min(hi, MAX_INT - 1)

    def check(value: typing.Any) -> int:
        if type(value) is not int:
            if not isinstance(value, int) or isinstance(value, bool):
                raise _Bad(f"expected an integer, got {_type_name(value)}{f' {value!r}' if isinstance(value, float) else ''}")
            value = int(value)
        if not lo <= value <= hi:
            if not -MAX_INT < value < MAX_INT:
                raise _Bad(f"integer of {len(str(abs(value)))} digits is too large")
            explain(value)
        return value

    return check


def _bool_checker(_lim: Limits) -> Checker:
    def check(value: typing.Any) -> bool:
        if not isinstance(value, bool):
            raise _Bad(f"expected true or false, got {_type_name(value)}")
        return value

    return check


def _valid_text(value: str) -> None:
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise _Bad("text holds a lone surrogate (not valid Unicode)") from None


def _str_checker(lim: Limits) -> Checker:
    longest = MAX_STR if lim.max_len is None else lim.max_len
    shortest = lim.min_len

    def check(value: typing.Any) -> str:
        if not isinstance(value, str):
            raise _Bad(f"expected a string, got {_type_name(value)}")
        if not shortest <= len(value) <= longest:
            raise _Bad(f"string of {len(value)} characters, expected {shortest}..{longest}")
        if not value.isascii():
            _valid_text(value)
        return value

    return check


def _none_checker(_lim: Limits) -> Checker:
    def check(value: typing.Any) -> None:
        if value is not None:
            raise _Bad(f"expected null, got {_type_name(value)}")
        return None

    return check


def _literal_checker(choices: tuple[typing.Any, ...]) -> Checker:
    allowed = frozenset((type(c), c) for c in choices)
    shown = ", ".join(repr(c) for c in choices)

    def check(value: typing.Any) -> typing.Any:
        try:
            if (type(value), value) in allowed:
                return value
        except TypeError:  # unhashable (a list, a dict)
            pass
        scalar = isinstance(value, (str, int, float)) or value is None
        raise _Bad(f"expected one of {shown}, got {_clip(value) if scalar else _type_name(value)}")

    return check


def _clip(value: object, width: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


# -- containers --------------------------------------------------------------------


_FLOAT_TYPE = frozenset({float})


def _length_check(kind: str, count: int, lim: Limits) -> None:
    longest = MAX_ITEMS if lim.max_len is None else lim.max_len
    if not lim.min_len <= count <= longest:
        raise _Bad(f"{kind} of {count} items, expected {lim.min_len}..{longest}")


def _list_checker(item: Checker, lim: Limits, floats: Limits | None = None) -> Checker:
    """``floats``: the element limits when the elements are floats, for a fast path over plain float lists."""
    fast = floats is not None and floats.min is None and floats.max is None and floats.finite is not False

    def check(value: typing.Any) -> list[typing.Any]:
        if not isinstance(value, list):
            raise _Bad(f"expected a list, got {_type_name(value)}")
        _length_check("list", len(value), lim)
        if fast and set(map(type, value)) <= _FLOAT_TYPE and all(map(math.isfinite, value)):
            return value  # a pose, joint angles: all finite floats, checked in C
        out = []
        for i, element in enumerate(value):
            try:
                out.append(item(element))
            except _Bad as bad:
                raise _Bad(bad.why, f"[{i}]{bad.where}") from None
        return out

    return check


def _dict_checker(item: Checker, lim: Limits) -> Checker:
    def check(value: typing.Any) -> dict[str, typing.Any]:
        if not isinstance(value, dict):
            raise _Bad(f"expected a mapping, got {_type_name(value)}")
        _length_check("mapping", len(value), lim)
        out = {}
        for key, element in value.items():
            if not isinstance(key, str) or len(key) > MAX_KEY:
                raise _Bad(f"keys must be strings of at most {MAX_KEY} characters")
            if not key.isascii():
                _valid_text(key)
            try:
                out[key] = item(element)
            except _Bad as bad:
                raise _Bad(bad.why, f"[{_clip(key, 24)}]{bad.where}") from None
        return out

    return check


def _any_checker(lim: Limits) -> Checker:
    """Any JSON value: null, bool, bounded numbers, valid bounded strings, lists and string-keyed dicts."""
    finite = lim.finite is not False

    def walk(value: typing.Any, budget: list[int]) -> None:
        budget[0] -= 1
        if budget[0] < 0:
            raise _Bad(f"value holds more than {MAX_ANY_ITEMS} items")
        if value is None or isinstance(value, bool):
            return
        if isinstance(value, int):
            if not -MAX_INT < value < MAX_INT:
                raise _Bad(f"integer of {len(str(abs(value)))} digits is too large")
        elif isinstance(value, float):
            if finite and not math.isfinite(value):
                raise _Bad(f"expected finite numbers, got {value!r}")
        elif isinstance(value, str):
            if len(value) > MAX_STR:
                raise _Bad(f"string of {len(value)} characters, at most {MAX_STR}")
            if not value.isascii():
                _valid_text(value)
        elif isinstance(value, list):
            for element in value:
                walk(element, budget)
        elif isinstance(value, dict):
            for key, element in value.items():
                if not isinstance(key, str) or len(key) > MAX_KEY:
                    raise _Bad(f"keys must be strings of at most {MAX_KEY} characters")
                if not key.isascii():
                    _valid_text(key)
                walk(element, budget)
        else:
            raise _Bad(f"expected a JSON value, got {_type_name(value)}")

    def check(value: typing.Any) -> typing.Any:
        walk(value, [MAX_ANY_ITEMS])
        return value

    return check


def _union_checker(options: list[Checker], allows_none: bool) -> Checker:
    def check(value: typing.Any) -> typing.Any:
        if value is None:
            if allows_none:
                return None
            raise _Bad("expected a value, got null")
        first: _Bad | None = None
        for option in options:
            try:
                return option(value)
            except _Bad as bad:
                first = first or bad
        assert first is not None
        raise first

    return check


# -- arrays ------------------------------------------------------------------------


def _dim_ranges(shape: tuple[Dim, ...]) -> tuple[tuple[int, int, int], ...]:
    """(axis, lo, hi) for every constrained axis."""
    out = []
    for axis, dim in enumerate(shape):
        if dim is None:
            continue
        lo, hi = dim if isinstance(dim, tuple) else (dim, dim)
        out.append((axis, lo, hi))
    return tuple(out)


def _array_checker(lim: Limits) -> Checker:
    # dtype objects, little-endian (as decoded) and native (as built here): a name lookup per check is slow
    dtypes = None if lim.dtypes is None else frozenset(t for d in lim.dtypes for t in (np.dtype(d), np.dtype(d).newbyteorder("<")))
    dtype_names = " or ".join(sorted(lim.dtypes or ()))
    ndims = lim.ndim if lim.ndim is not None else (None if lim.shape is None else (len(lim.shape),))
    shape = lim.shape
    ranges = _dim_ranges(shape) if shape is not None else ()
    finite = lim.finite is True

    def check(value: typing.Any) -> np.ndarray:
        if not isinstance(value, np.ndarray):
            raise _Bad(f"expected an array, got {_type_name(value)}")
        if dtypes is not None and value.dtype not in dtypes:
            raise _Bad(f"array of dtype {value.dtype.name}, expected {dtype_names}")
        if ndims is not None and value.ndim not in ndims:
            raise _Bad(f"array of {value.ndim} dimensions, expected {' or '.join(map(str, ndims))}")
        sizes = value.shape
        for axis, lo, hi in ranges:
            if not lo <= sizes[axis] <= hi:
                raise _Bad(f"array of shape {tuple(sizes)}, expected {_show_shape(shape)}")  # type: ignore[arg-type]
        if finite and value.dtype.kind == "f" and not np.isfinite(value).all():  # opted in: small arrays only
            raise _Bad("array holds NaN or infinite values")
        return value

    return check


def _show_shape(shape: tuple[Dim, ...]) -> str:
    parts = ["any" if d is None else f"{d[0]}..{d[1]}" if isinstance(d, tuple) else str(d) for d in shape]
    return f"({', '.join(parts)}{',' if len(parts) == 1 else ''})"


# -- compiling annotations ---------------------------------------------------------


def _compile(tp: typing.Any, lim: Limits) -> Checker:
    """A checker for annotation ``tp``; lengths bound the outer container, the other limits its items too."""
    inner = dataclasses.replace(lim, min_len=0, max_len=None) if lim.min_len or lim.max_len is not None else lim
    if tp is typing.Any or tp is object:
        return _any_checker(lim)
    if tp is float:
        return _float_checker(lim)
    if tp is bool:
        return _bool_checker(lim)
    if tp is int:
        return _int_checker(lim)
    if tp is str:
        return _str_checker(lim)
    if tp is None or tp is type(None):
        return _none_checker(lim)
    if tp is np.ndarray:
        return _array_checker(lim)
    if tp is list:
        return _list_checker(_any_checker(lim), lim)
    if tp is dict:
        return _dict_checker(_any_checker(lim), lim)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Literal:
        return _literal_checker(args)
    if origin is typing.Union or origin is types.UnionType:
        allows_none = type(None) in args
        options = [_compile(a, lim) for a in args if a is not type(None)]
        return _union_checker(options, allows_none)
    if origin is list and len(args) == 1:
        return _list_checker(_compile(args[0], inner), lim, inner if args[0] is float else None)
    if origin is dict and len(args) == 2 and args[0] is str:
        return _dict_checker(_compile(args[1], inner), lim)
    if origin is np.ndarray:
        return _array_checker(lim)
    raise TypeError(f"unsupported field annotation {tp!r} in a bus message")


@dataclasses.dataclass(frozen=True)
class MessageSpec:
    """A message class's compiled field checks: name -> checker, and the fields it must be given."""

    name: str
    checkers: dict[str, Checker]
    required: frozenset[str]


@functools.cache
def spec_of(cls: type) -> MessageSpec:
    """Compile (once per class) the checks for every field of a dataclass message type.

    Raises TypeError for an annotation this module does not know, NameError when
    an annotation cannot be resolved yet.
    """
    hints = typing.get_type_hints(cls)
    checkers: dict[str, Checker] = {}
    required = set()
    for f in dataclasses.fields(cls):
        lim = f.metadata.get(LIMITS, _NO_LIMITS)
        if not isinstance(lim, Limits):
            raise TypeError(f"{cls.__name__}.{f.name}: metadata[{LIMITS!r}] must be a Limits")
        checkers[f.name] = _compile(hints[f.name], lim)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.add(f.name)
    return MessageSpec(cls.__name__, checkers, frozenset(required))


def check_values(cls: type, values: dict[str, typing.Any]) -> dict[str, typing.Any]:
    """Check decoded ``values`` for ``cls``; the checked (and int-to-float converted) values.

    Raises :class:`FieldError` on the first bad or missing field. Names that are
    not fields are the caller's to refuse first.
    """
    spec = spec_of(cls)
    if not spec.required.issubset(values):
        raise FieldError(min(spec.required.difference(values)), "missing")
    out = {}
    checkers = spec.checkers
    for name, value in values.items():
        try:
            out[name] = checkers[name](value)
        except _Bad as bad:
            raise FieldError(name, bad.why, bad.where) from None
    return out


def validate(msg: object) -> None:
    """Check an existing message's fields as decoding would; raises :class:`FieldError`."""
    cls = type(msg)
    check_values(cls, {f.name: getattr(msg, f.name) for f in dataclasses.fields(cls)})  # type: ignore[arg-type]
