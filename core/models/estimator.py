"""The learner contract: scikit-learn's estimator API, plus saving to and loading from one model file.

Every groundling learner derives from :class:`Estimator` (itself a
``sklearn.base.BaseEstimator``) and so reads the same way:

- parameters are the keyword arguments of ``__init__``, stored under the same
  names and not touched there (checked in ``fit``), so ``get_params`` /
  ``set_params`` / ``sklearn.base.clone`` work;
- ``fit(X, y, *, progress=None)`` learns and returns the estimator; ``progress``,
  when given, is advanced (``progress.advance()``) :meth:`Estimator.fit_steps`
  times in all, so a caller can size a progress bar without knowing the learner;
- learned state has a trailing underscore (``vocabulary_``, ``weights_``);
- ``predict`` / ``predict_proba`` / ``score`` mean what scikit-learn means;
- ``save(path)`` writes one model file (:mod:`groundling.models.files`) holding
  the format, the version, the parameters and the learned state;
  ``Estimator.load(path)`` reads it back or refuses in one line.

A subclass sets :attr:`Estimator.FORMAT` and :attr:`Estimator.VERSION` and
gives :meth:`Estimator._state` (learned state as a JSON-able dict and arrays)
and :meth:`Estimator._restore` (the inverse, checking shapes).

The module holds :class:`Estimator` and :class:`ProgressLike`.
"""

from __future__ import annotations

import os
import typing

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from groundling.models.files import ModelFileError, read_model, write_model

__all__ = ["Estimator", "NotFittedError", "ProgressLike"]

E = typing.TypeVar("E", bound="Estimator")


class ProgressLike(typing.Protocol):
    """What ``fit`` reports progress to (:class:`groundling.progress.Progress` is one)."""

    def advance(self, n: int = 1, note: str = "") -> None: ...


def one_line(error: BaseException) -> str:
    """The first line of an error's text, or its type's name when it has none."""
    text = str(error)
    return text.splitlines()[0][:160] if text.strip() else type(error).__name__


class Estimator(BaseEstimator):
    """A scikit-learn estimator that saves itself as one groundling model file.

    Class attributes: ``FORMAT`` (the name in the file's header), ``VERSION``
    (bumped whenever the saved state changes meaning), ``COMPRESSED`` (deflate
    the arrays), ``REFUSAL`` (the one-line message of a refused load, with
    ``{path}`` and ``{reason}``).
    """

    FORMAT: typing.ClassVar[str] = ""
    VERSION: typing.ClassVar[int] = 1
    COMPRESSED: typing.ClassVar[bool] = False
    REFUSAL: typing.ClassVar[str] = "cannot load the model {path}: {reason}"

    # -- fitting ---------------------------------------------------------------------------

    def fit_steps(self, n_samples: int) -> int:
        """How many times ``fit`` on ``n_samples`` samples advances its ``progress`` (1 unless a learner says more)."""
        return 1

    def _require_fitted(self) -> None:
        """NotFittedError (a ValueError) unless ``fit`` or ``load`` has run."""
        if not self.__sklearn_is_fitted__():
            name = type(self).__name__
            raise NotFittedError(f"this {name} is not fitted yet; call fit() or {name}.load()")

    def __sklearn_is_fitted__(self) -> bool:
        return any(k.endswith("_") and not k.startswith("__") and k != "info_" for k in vars(self))

    # -- the learned state, for the model file ---------------------------------------------

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        """The learned state: JSON-able header entries and arrays."""
        raise NotImplementedError

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        """Set the learned state from what :meth:`_state` gave; ValueError (or KeyError, TypeError) if it does not fit."""
        raise NotImplementedError

    # -- files -----------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str], *, info: typing.Mapping[str, typing.Any] | None = None) -> None:
        """Write the model to the ``.npz`` at ``path`` atomically; ``info`` (JSON-able) is kept as ``info_`` (what it was trained on)."""
        self._require_fitted()
        state, arrays = self._state()
        header = {
            "format": self.FORMAT,
            "version": self.VERSION,
            "estimator": f"{type(self).__module__}.{type(self).__qualname__}",
            "params": self.get_params(deep=False),
            "state": state,
            "info": {**getattr(self, "info_", {}), **(info or {})},
        }
        write_model(path, header, arrays, compressed=self.COMPRESSED)

    @classmethod
    def load(cls: type[E], path: str | os.PathLike[str]) -> E:
        """A model written by :meth:`save`; ValueError (one line, naming the file) if missing, damaged, foreign or of another version."""
        try:
            header, arrays = read_model(path)
        except ModelFileError as error:
            raise ValueError(cls.REFUSAL.format(path=os.fspath(path), reason=error)) from None
        return cls.from_model_file(path, header, arrays)

    @classmethod
    def from_model_file(cls: type[E], path: str | os.PathLike[str], header: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> E:
        """The estimator a read model file holds (``path`` only names it in errors); one-line ValueError if it does not fit this code."""
        try:
            if header.get("format") != cls.FORMAT:
                raise ModelFileError(f"not a {cls.FORMAT} model (it is {str(header.get('format'))[:60]!r})")
            if header.get("version") != cls.VERSION:
                raise ModelFileError(f"model version {repr(header.get('version'))[:20]}, this groundling reads version {cls.VERSION} (retrain it)")
            params = header.get("params")
            if not isinstance(params, dict) or set(params) != set(cls._get_param_names()):
                raise ModelFileError("hyper-parameters do not match this code")
            state = header.get("state")
            if not isinstance(state, dict):
                raise ModelFileError("no learned state")
            model = cls(**params)
            model._restore(state, arrays)
            info = header.get("info")
            model.info_ = dict(info) if isinstance(info, dict) else {}
        except Exception as error:  # any damage or mismatch is refused in one line
            raise ValueError(cls.REFUSAL.format(path=os.fspath(path), reason=one_line(error))) from None
        return model
