"""Sums of probabilities kept in log space, written once for every learner.

Log-linear models (the RCL parsers, the attribute parser) score derivations in
log space, where a sum of probabilities is a log-sum-exp. Written naively it
overflows or turns ``-inf`` into ``nan``; the forms here shift by the maximum
and treat "no mass at all" (every term ``-inf``) as ``-inf``, not ``nan``.

The module holds :func:`logsumexp` (arrays, along an axis),
:func:`logsumexp_list` (a Python sequence) and :func:`logaddexp` (two Python
floats, for the inner loops of decoders where NumPy's call overhead dominates).
"""

from __future__ import annotations

import math
import typing

import numpy as np

__all__ = ["logaddexp", "logsumexp", "logsumexp_list"]


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """``log(sum(exp(a), axis))`` without overflow; ``-inf`` where every term is ``-inf``."""
    top = np.max(a, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return typing.cast(np.ndarray, np.squeeze(top, axis) + np.log(np.sum(np.exp(a - top), axis=axis)))


def logsumexp_list(values: typing.Sequence[float]) -> float:
    """``log(sum(exp(v) for v in values))`` of a non-empty sequence of floats; ``-inf`` if every value is ``-inf``."""
    top = max(values)
    if top == -math.inf:
        return -math.inf
    return top + math.log(sum(math.exp(v - top) for v in values))


def logaddexp(a: float, b: float) -> float:
    """``log(exp(a) + exp(b))`` for two Python floats."""
    if a < b:
        a, b = b, a
    if b == -math.inf:
        return a
    return a + math.log1p(math.exp(b - a))
