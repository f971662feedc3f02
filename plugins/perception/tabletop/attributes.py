"""P(attribute value | object): one logistic regression per attribute over an object's feature vector.

The joint model (pick-and-place selection) needs, for every object on the
table, a distribution over its colours and one over its shapes, not a single
label: a brown that might be orange should keep some weight on "orange" when
the person says "the orange one". A multinomial logistic regression per
attribute gives calibrated-enough probabilities from the colour and shape
features (:mod:`.features`).

Both classes are scikit-learn estimators (:class:`groundling.models.Estimator`):

    model = AttributeModel(feature_names=FEATURE_NAMES, C=1.0).fit(X, {"color": colours, "shape": shapes})
    model.predict(X)          # (n, 2) array of values, columns in model.attributes_ order
    model.predict_proba(X)    # [ (n, 8) colour probabilities, (n, 6) shape probabilities ], columns model.classes_[k]
    model.distributions(X)    # per object {"color": {value: p, ...}, "shape": {...}}, every vocabulary value present
    model.save("attributes.npz"); AttributeModel.load("attributes.npz", feature_names=FEATURE_NAMES)

The weights are learned by scikit-learn's ``LogisticRegression`` and then held
as plain arrays (standardisation, weights, intercepts, class names), so a
saved model is one ``.npz`` with a JSON header and loading it runs no code (no
pickle). A file of the previous layout (version 1) is still read.

The module holds :class:`AttributeClassifier` and :class:`AttributeModel`.
"""

from __future__ import annotations

import os
import typing
import warnings

import numpy as np
from sklearn.base import ClassifierMixin

from groundling.models import Estimator, ProgressLike, read_model
from groundling.models.files import ModelFileError
from groundling.vocabulary import ATTRIBUTES

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "AttributeClassifier", "AttributeModel"]

MODEL_FORMAT = "groundling-tabletop-attributes"
MODEL_VERSION = 2
_ARRAYS = ("classes", "coef", "intercept", "mean", "scale")


class AttributeClassifier(ClassifierMixin, Estimator):
    """Standardise, then a softmax over ``x @ coef_.T + intercept_``; the classes are attribute values.

    Parameters: ``C`` (inverse L2 strength of the logistic regression) and ``seed``.
    Learned: ``classes_``, ``coef_`` (k, d), ``intercept_`` (k,), ``mean_`` and ``scale_`` (d,).
    """

    FORMAT = "groundling-attribute-classifier"
    VERSION = 1
    REFUSAL = "cannot load the attribute classifier {path}: {reason}"

    def __init__(self, C: float = 1.0, seed: int = 0) -> None:
        self.C = C
        self.seed = seed

    def fit(self, X: np.ndarray, y: typing.Sequence[str], *, progress: ProgressLike | None = None) -> AttributeClassifier:
        from sklearn.linear_model import LogisticRegression

        X = np.asarray(X, dtype=np.float64)
        labels = np.asarray(y).astype(str)
        if X.ndim != 2 or len(X) != len(labels):
            raise ValueError(f"need one label per row of a 2-D X, got X {X.shape} and {len(labels)} labels")
        classes = np.unique(labels)
        if len(classes) < 2:
            raise ValueError(f"a classifier needs two values or more, got only {classes.tolist()}")
        mean, scale = X.mean(axis=0), X.std(axis=0) + 1e-6
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence warnings on nearly separable data: the solution is still usable
            model = LogisticRegression(C=self.C, max_iter=2000, random_state=self.seed).fit((X - mean) / scale, labels)
        coef, intercept = model.coef_, model.intercept_
        if len(model.classes_) == 2:  # scikit-learn keeps one row for two classes: write both, a softmax then needs no case
            coef, intercept = np.vstack([-coef / 2, coef / 2]), np.array([-intercept[0] / 2, intercept[0] / 2])
        self.classes_ = model.classes_.astype(str)
        self.coef_ = coef.astype(np.float32)
        self.intercept_ = intercept.astype(np.float32)
        self.mean_ = mean.astype(np.float32)
        self.scale_ = scale.astype(np.float32)
        self.n_features_in_ = int(X.shape[1])
        if progress is not None:
            progress.advance()
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        self._require_fitted()
        return typing.cast(np.ndarray, ((np.atleast_2d(np.asarray(X, dtype=np.float32)) - self.mean_) / self.scale_) @ self.coef_.T + self.intercept_)

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Rows of probabilities over :attr:`classes_`."""
        z = self.decision_function(X)
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return typing.cast(np.ndarray, e / e.sum(axis=1, keepdims=True))

    def predict(self, X: np.ndarray) -> np.ndarray:
        return typing.cast(np.ndarray, self.classes_[np.argmax(self.predict_proba(X), axis=1)])

    def _arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}{k}": getattr(self, f"{k}_") for k in _ARRAYS}

    def _set_arrays(self, arrays: typing.Mapping[str, np.ndarray], prefix: str) -> None:
        classes, coef, intercept, mean, scale = (np.asarray(arrays[f"{prefix}{k}"]) for k in _ARRAYS)
        k, n = len(classes), mean.shape[0] if mean.ndim == 1 else -1
        if classes.ndim != 1 or coef.shape != (k, n) or intercept.shape != (k,) or scale.shape != (n,):
            raise ValueError(f"{prefix or 'classifier'}: inconsistent array shapes")
        self.classes_ = classes.astype(str)
        self.coef_, self.intercept_ = coef.astype(np.float32), intercept.astype(np.float32)
        self.mean_, self.scale_ = mean.astype(np.float32), scale.astype(np.float32)
        self.n_features_in_ = int(n)

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        return {}, self._arrays("")

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        self._set_arrays(arrays, "")


class AttributeModel(Estimator):
    """One :class:`AttributeClassifier` per attribute (``color``, ``shape``) over the same features: a multi-output classifier.

    Parameters: ``feature_names`` (the columns of X, checked when a model is
    loaded for a feature extractor), ``attributes`` (the outputs, columns of a
    2-D ``y``; a mapping ``y`` names its own), ``C`` and ``seed`` (each
    classifier's). Learned: ``attributes_``, ``classifiers_`` (attribute ->
    classifier), ``classes_`` (per attribute), ``n_features_in_``, ``info_``
    (what it was trained on).
    """

    FORMAT = MODEL_FORMAT
    VERSION = MODEL_VERSION
    REFUSAL = "cannot load the attribute model {path}: {reason}"

    def __init__(
        self, feature_names: typing.Sequence[str] | None = None, attributes: typing.Sequence[str] = ("color", "shape"), C: float = 1.0, seed: int = 0
    ) -> None:
        self.feature_names = feature_names
        self.attributes = attributes
        self.C = C
        self.seed = seed

    def fit_steps(self, n_samples: int) -> int:
        return len(self.attributes)

    def fit(self, X: np.ndarray, y: typing.Mapping[str, typing.Sequence[str]] | typing.Any, *, progress: ProgressLike | None = None) -> AttributeModel:
        """Learn from a feature matrix and, per attribute, one value per row.

        ``y`` is ``{attribute: values}`` or an (n, len(attributes)) array whose columns follow ``attributes``.
        """
        X = np.asarray(X, dtype=np.float64)
        names = tuple(self.feature_names) if self.feature_names is not None else tuple(f"x{i}" for i in range(X.shape[-1]))
        if X.ndim != 2 or X.shape[1] != len(names):
            raise ValueError(f"features must be (n, {len(names)}), got {X.shape}")
        if isinstance(y, typing.Mapping):
            labels = {str(a): [str(v) for v in values] for a, values in y.items()}
        else:
            table = np.asarray(y).astype(str).reshape(len(X), -1)
            if table.shape[1] != len(self.attributes):
                raise ValueError(f"y has {table.shape[1]} columns for attributes {list(self.attributes)}")
            labels = {str(a): table[:, k].tolist() for k, a in enumerate(self.attributes)}
        for attribute, values in labels.items():
            unknown = sorted(set(values) - set(ATTRIBUTES.get(attribute, ())))
            if attribute not in ATTRIBUTES or unknown:
                raise ValueError(f"unknown attribute {attribute!r} or values {unknown}")
        self.attributes_ = tuple(labels)
        self.classifiers_ = {a: AttributeClassifier(C=self.C, seed=self.seed).fit(X, v, progress=progress) for a, v in labels.items()}
        self.classes_ = [self.classifiers_[a].classes_ for a in self.attributes_]
        self.n_features_in_ = len(names)
        self.info_: dict[str, typing.Any] = {"n": int(X.shape[0]), "C": self.C, "seed": self.seed}
        return self

    def _names(self) -> tuple[str, ...]:
        return tuple(self.feature_names) if self.feature_names is not None else tuple(f"x{i}" for i in range(self.n_features_in_))

    def predict_proba(self, X: np.ndarray) -> list[np.ndarray]:
        """Per attribute (in ``attributes_`` order), an (n, k) array of probabilities over that attribute's ``classes_``."""
        self._require_fitted()
        return [self.classifiers_[a].predict_proba(X) for a in self.attributes_]

    def predict(self, X: np.ndarray) -> np.ndarray:
        """The likeliest value of each attribute: an (n, len(attributes_)) array of strings."""
        self._require_fitted()
        return np.column_stack([self.classifiers_[a].predict(X) for a in self.attributes_])

    def score(self, X: np.ndarray, y: typing.Any) -> float:
        """Subset accuracy (scikit-learn's for several outputs): the share of rows with every attribute right."""
        if isinstance(y, typing.Mapping):
            y = np.column_stack([np.asarray(y[a]).astype(str) for a in self.attributes_])
        return float(np.mean(np.all(self.predict(X) == np.asarray(y).astype(str).reshape(len(X), -1), axis=1)))

    def distributions(self, X: np.ndarray) -> list[dict[str, dict[str, float]]]:
        """For every row (object), ``{attribute: {value: probability}}`` over the whole vocabulary; values never seen in training get 0."""
        self._require_fitted()
        out: list[dict[str, dict[str, float]]] = [{} for _ in range(len(np.atleast_2d(X)))]
        for attribute, p in zip(self.attributes_, self.predict_proba(X)):
            classes = self.classifiers_[attribute].classes_
            for row, probs in zip(out, p):
                row[attribute] = {v: 0.0 for v in ATTRIBUTES[attribute]}
                row[attribute].update({str(c): float(q) for c, q in zip(classes, probs)})
        return out

    # -- files ---------------------------------------------------------------------------

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        arrays: dict[str, np.ndarray] = {}
        for attribute, classifier in self.classifiers_.items():
            arrays.update(classifier._arrays(f"{attribute}."))
        return {"attributes": list(self.attributes_), "features": list(self._names())}, arrays

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        attributes, names = state["attributes"], state["features"]
        if not isinstance(attributes, list) or not isinstance(names, list) or not all(isinstance(a, str) and a in ATTRIBUTES for a in attributes):
            raise ValueError("the header's attributes or features are not lists of names")
        self.classifiers_ = {}
        for attribute in attributes:
            classifier = AttributeClassifier(C=self.C, seed=self.seed)
            classifier._set_arrays(arrays, f"{attribute}.")
            if classifier.mean_.shape != (len(names),):
                raise ValueError("its arrays do not match its feature list")
            self.classifiers_[attribute] = classifier
        self.attributes_ = tuple(attributes)
        self.classes_ = [self.classifiers_[a].classes_ for a in self.attributes_]
        self.n_features_in_ = len(names)
        if self.feature_names is None:
            self.feature_names = tuple(str(n) for n in names)

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, feature_names: typing.Sequence[str] | None = None) -> AttributeModel:
        """A model written by :meth:`save` (or by the version-1 layout); one-line ValueError if missing, damaged, foreign or for other features."""
        try:
            header, arrays = read_model(path, MODEL_FORMAT)
        except ModelFileError as error:
            raise ValueError(cls.REFUSAL.format(path=os.fspath(path), reason=error)) from None
        model = cls._from_version_1(path, header, arrays) if header.get("version") == 1 else cls.from_model_file(path, header, arrays)
        if feature_names is not None and tuple(feature_names) != tuple(model.feature_names or ()):
            raise ValueError(cls.REFUSAL.format(path=os.fspath(path), reason="it was trained on other features (retrain it)"))
        return model

    @classmethod
    def _from_version_1(cls, path: str | os.PathLike[str], header: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> AttributeModel:
        """The layout before the estimator API: attributes, features and info at the top of the header."""
        try:
            info = dict(header.get("info") or {})
            model = cls(feature_names=tuple(str(n) for n in header["features"]), C=float(info.get("C", 1.0)), seed=int(info.get("seed", 0)))
            model._restore({"attributes": header["attributes"], "features": list(header["features"])}, arrays)
            model.attributes = model.attributes_
            model.info_ = info
        except Exception as error:  # any damage is refused in one line
            reason = str(error).splitlines()[0][:120] if str(error) else type(error).__name__
            raise ValueError(cls.REFUSAL.format(path=os.fspath(path), reason=reason)) from None
        return model
