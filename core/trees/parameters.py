"""Checking a node's ``with:`` parameters against its behaviour's constructor.

A tree is checked when it is loaded, not when the node first ticks, so a typo in
a parameter name fails in ``groundling validate`` rather than halfway through a
task. The constructor's signature is the single source of truth: required
parameters are those without defaults, and parameters annotated with a plain
type (``int``, ``float``, ``str``, ``bool``, ``list``, ``dict``, or one of those
``| None``) have their values' types checked too. Values are quoted in errors
only as short clips (:func:`groundling.trees.errors.quote`).
"""

from __future__ import annotations

import inspect
import types
import typing

from groundling.trees.errors import quote

_PLAIN = (int, float, str, bool, list, dict)


class ParameterError(ValueError):
    """One bad parameter; ``key`` names it (None when the problem is a missing one)."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


def _accepted(annotation: typing.Any) -> tuple[type, ...] | None:
    """The plain types an annotation admits, or None when we do not check it."""
    if annotation in _PLAIN:
        return (annotation,)
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = typing.get_args(annotation)
        if all(a in _PLAIN or a is type(None) for a in args):
            return tuple(args)
    return None


def _matches(value: typing.Any, accepted: tuple[type, ...]) -> bool:
    for kind in accepted:
        if kind is type(None) and value is None:
            return True
        if kind is bool and isinstance(value, bool):
            return True
        if kind is int and isinstance(value, int) and not isinstance(value, bool):
            return True
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return True
        if kind in (str, list, dict) and isinstance(value, kind):
            return True
    return False


def _type_name(accepted: tuple[type, ...]) -> str:
    return " or ".join("null" if k is type(None) else k.__name__ for k in accepted)


def check_parameters(cls: type, params: typing.Mapping[str, typing.Any]) -> None:
    """Raise :class:`ParameterError` unless ``cls(name=..., **params)`` fits the signature."""
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):
        return  # a constructor we cannot introspect is checked when it is called
    try:
        hints = typing.get_type_hints(getattr(cls, "__init__"))  # noqa: B009 - the class's constructor, not an instance's
    except Exception:
        hints = {}
    parameters = {n: p for n, p in signature.parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and n != "name"}
    takes_any = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    if "name" in params:
        raise ParameterError("'name' belongs on the node (name: ...), not in 'with'", "name")
    for key, value in params.items():
        if key not in parameters:
            if takes_any:
                continue
            expected = ", ".join(parameters) or "no parameters"
            raise ParameterError(f"unknown parameter {quote(key)}; expected: {expected}", key)
        accepted = _accepted(hints.get(key, parameters[key].annotation))
        if accepted is not None and not _matches(value, accepted):
            raise ParameterError(f"parameter {key!r} expects {_type_name(accepted)}, got {type(value).__name__} {quote(value)}", key)
    missing = [n for n, p in parameters.items() if p.default is p.empty and n not in params]
    if missing:
        raise ParameterError(f"missing required parameter(s) {', '.join(repr(m) for m in missing)} in 'with'")
