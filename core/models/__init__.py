"""Learned models: one file format, one estimator contract, one cache-or-train rule.

Every learner of groundling (the RCL parsers, the attribute parser, the
tabletop attribute classifiers, the piece recogniser) follows scikit-learn's
estimator contract (:class:`~.estimator.Estimator`: parameters only in
``__init__``, ``fit(X, y)`` returns the estimator, learned state with a
trailing underscore, ``get_params`` / ``set_params``), saves itself as one
``.npz`` file of plain arrays with a JSON header (:mod:`.files`: atomic write,
bounded read, no pickle), and a plugin that ships a default model finds it by
:func:`~.cache.load_or_train` (the shipped file if this code reads it, else a
cached one, else one trained now and cached).

The package holds :mod:`.files`, :mod:`.estimator` and :mod:`.cache`.
"""

from __future__ import annotations

import typing

from groundling.models.cache import cache_path, file_digest, load_or_train
from groundling.models.files import ModelFileError, read_model, write_model

if typing.TYPE_CHECKING:
    from groundling.models.estimator import Estimator, ProgressLike


def __getattr__(name: str) -> typing.Any:
    """``Estimator`` and ``ProgressLike`` on first use: they bring scikit-learn (about a second to import),
    which a command that only reads a model file or lists plugins should not pay."""
    if name in ("Estimator", "ProgressLike"):
        from groundling.models import estimator

        return getattr(estimator, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Estimator", "ModelFileError", "ProgressLike", "cache_path", "file_digest", "load_or_train", "read_model", "write_model"]
