"""What a belief is: a typed, versioned, immutable record a perception behaviour writes to the blackboard.

A belief is what the robot holds true about the world at one moment (the
objects on the table, the board's pose, which squares are occupied). It is
produced by one behaviour and read by others, so it must be plain data that
can be logged, replayed, shown in a viewer and sent over the bus without
pickling. Every belief class is a frozen dataclass deriving from
:class:`Belief`, with a ``KIND`` (unique name, ``plugin.thing``) and a
``VERSION`` bumped on any incompatible change; :meth:`Belief.to_dict` and
:meth:`Belief.from_dict` are symmetric, and ``from_dict`` refuses another
kind, a newer version or a malformed value with one :class:`BeliefError`.

Field types the codec understands: ``bool``, ``int``, ``float``, ``str``,
``None`` unions, ``numpy.ndarray`` (sent as nested lists, read back as
float64 unless the field's metadata says ``dtype``), other beliefs or plain
frozen dataclasses, and ``tuple``/``list``/``dict`` of those. Register a class
with :func:`register` (the ``groundling_beliefs`` hook does it for plugins)
so :func:`from_any_dict` can decode a logged belief by its kind.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing

import numpy as np

__all__ = ["Belief", "BeliefError", "from_any_dict", "known_kinds", "register"]

MAX_DEPTH = 16  # nesting of beliefs within beliefs a dict may carry


class BeliefError(ValueError):
    """A belief dict that cannot be read: wrong kind, newer version, or a malformed field (named)."""


@dataclasses.dataclass(frozen=True)
class Belief:
    """Base of every belief. Subclasses are frozen dataclasses that set ``KIND`` and ``VERSION``."""

    KIND: typing.ClassVar[str] = ""
    VERSION: typing.ClassVar[int] = 1

    def to_dict(self) -> dict[str, typing.Any]:
        """Plain JSON-ready data: ``{"kind", "version", <fields>}``."""
        data = {"kind": self.KIND, "version": self.VERSION}
        data.update(_encode_fields(self))
        return data

    @classmethod
    def from_dict(cls, data: typing.Any) -> typing.Self:
        """The belief ``to_dict`` wrote; a :class:`BeliefError` naming the field when it cannot be."""
        if not isinstance(data, dict):
            raise BeliefError(f"{cls.KIND or cls.__name__}: expected an object, got {type(data).__name__}")
        kind, version = data.get("kind"), data.get("version")
        if kind != cls.KIND:
            raise BeliefError(f"expected a {cls.KIND!r} belief, got {kind!r}")
        if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= cls.VERSION:
            raise BeliefError(f"{cls.KIND}: version {version!r} is not one this build reads (1..{cls.VERSION})")
        fields = {k: v for k, v in data.items() if k not in ("kind", "version")}
        return typing.cast(typing.Self, _decode_dataclass(cls, fields, cls.KIND, 0))


_REGISTRY: dict[str, type[Belief]] = {}


def register(cls: type[Belief]) -> type[Belief]:
    """Make ``cls`` decodable by :func:`from_any_dict` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Belief) and cls.KIND):
        raise TypeError(f"{cls!r} is not a Belief subclass with a KIND")
    taken = {f.name for f in dataclasses.fields(cls)} & {"kind", "version"}
    if taken:
        raise TypeError(f"{cls.__qualname__}: a field may not be named {sorted(taken)[0]!r} (to_dict writes the envelope there)")
    known = _REGISTRY.get(cls.KIND)
    if known is not None and known is not cls and known.__qualname__ != cls.__qualname__:
        raise TypeError(f"belief kind {cls.KIND!r} is already taken by {known.__module__}.{known.__qualname__}")
    _REGISTRY[cls.KIND] = cls
    return cls


def known_kinds() -> dict[str, type[Belief]]:
    """Every registered belief kind and its class."""
    return dict(_REGISTRY)


def from_any_dict(data: typing.Any) -> Belief:
    """Decode a logged or received belief by its ``kind``."""
    kind = data.get("kind") if isinstance(data, dict) else None
    cls = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise BeliefError(f"unknown belief kind {kind!r}")
    return cls.from_dict(data)


# -- the codec ---------------------------------------------------------------------------


def _encode_fields(obj: typing.Any) -> dict[str, typing.Any]:
    return {f.name: _encode(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}


def _encode(value: typing.Any) -> typing.Any:
    if isinstance(value, Belief):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _encode_fields(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _encode(v) for k, v in value.items()}
    return value


def _decode_dataclass(cls: type, fields: dict[str, typing.Any], where: str, depth: int) -> typing.Any:
    if depth > MAX_DEPTH:
        raise BeliefError(f"{where}: nested deeper than {MAX_DEPTH}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = set(fields) - set(known)
    if unknown:
        raise BeliefError(f"{where}: unknown field {sorted(unknown)[0]!r}")
    values = {}
    for name, field in known.items():
        if name not in fields:
            if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                raise BeliefError(f"{where}.{name}: missing")
            continue
        values[name] = _decode(hints[name], fields[name], f"{where}.{name}", depth, field.metadata)
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise BeliefError(f"{where}: {exc}") from None


def _decode(hint: typing.Any, value: typing.Any, where: str, depth: int, metadata: typing.Mapping[str, typing.Any]) -> typing.Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return _decode(option, value, where, depth, metadata)
            except BeliefError as exc:
                errors.append(str(exc))
        raise BeliefError(errors[0] if len(errors) == 1 else f"{where}: matches none of {options}")
    if hint is typing.Any:
        return value
    if hint is np.ndarray:
        try:
            array = np.asarray(value, dtype=metadata.get("dtype", np.float64))
        except (TypeError, ValueError):
            raise BeliefError(f"{where}: not a numeric array") from None
        if array.dtype.kind == "f" and not np.all(np.isfinite(array)) and not metadata.get("allow_nan", False):
            raise BeliefError(f"{where}: not finite")
        return array
    if hint is bool:
        if not isinstance(value, bool):
            raise BeliefError(f"{where}: expected true or false")
        return value
    if hint is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise BeliefError(f"{where}: expected an integer")
        return value
    if hint is float:
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise BeliefError(f"{where}: expected a number")
        if not math.isfinite(value) and not metadata.get("allow_nan", False):
            raise BeliefError(f"{where}: not finite")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise BeliefError(f"{where}: expected a string")
        return value
    if origin in (tuple, list):
        if not isinstance(value, list):
            raise BeliefError(f"{where}: expected a list")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(args[0], v, f"{where}[{i}]", depth, {}) for i, v in enumerate(value))
        if origin is tuple:
            if len(value) != len(args):
                raise BeliefError(f"{where}: expected {len(args)} items")
            return tuple(_decode(a, v, f"{where}[{i}]", depth, {}) for i, (a, v) in enumerate(zip(args, value)))
        return [_decode(args[0] if args else typing.Any, v, f"{where}[{i}]", depth, {}) for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise BeliefError(f"{where}: expected an object")
        key_hint, value_hint = args if args else (str, typing.Any)
        return {_decode(key_hint, k, where, depth, {}): _decode(value_hint, v, f"{where}[{k!r}]", depth, {}) for k, v in value.items()}
    if isinstance(hint, type) and issubclass(hint, Belief):
        return hint.from_dict(value)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise BeliefError(f"{where}: expected an object")
        return _decode_dataclass(hint, value, where, depth + 1)
    raise BeliefError(f"{where}: cannot read a field of type {hint!r}")
