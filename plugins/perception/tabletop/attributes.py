"""P(attribute value | object): one logistic regression per attribute over an object's feature vector.

The joint model (``plugins/actuators/pickplace/grounding.py``) needs, for
every object on the table, a distribution over its colours and one over its
shapes, not a single label: a brown that might be orange should keep some
weight on "orange" when the person says "the orange one". A multinomial
logistic regression per attribute gives calibrated-enough probabilities from
the colour and shape features (:mod:`.features`); they are learned by
scikit-learn and then held as plain arrays (standardisation, weights,
intercepts, class names), so a model is an ``.npz`` with a JSON header and
loading it runs no code (no pickle).

The module holds :class:`AttributeClassifier` and :class:`AttributeModel`.
"""

from __future__ import annotations

import dataclasses
import os
import typing
import warnings

import numpy as np

from groundling.array_files import read_arrays, write_arrays
from groundling.vocabulary import ATTRIBUTES

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "AttributeClassifier", "AttributeModel"]

MODEL_FORMAT = "groundling-tabletop-attributes"
MODEL_VERSION = 1


@dataclasses.dataclass
class AttributeClassifier:
    """Standardise, then a softmax over ``x @ coef.T + intercept``; the classes are attribute values."""

    classes: np.ndarray
    coef: np.ndarray
    intercept: np.ndarray
    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, X: np.ndarray, y: typing.Sequence[str], *, C: float = 1.0, seed: int = 0) -> AttributeClassifier:
        from sklearn.linear_model import LogisticRegression

        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y).astype(str)
        classes = np.unique(y)
        if len(classes) < 2:
            raise ValueError(f"a classifier needs two values or more, got only {classes.tolist()}")
        mean, scale = X.mean(axis=0), X.std(axis=0) + 1e-6
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence warnings on nearly separable data: the solution is still usable
            model = LogisticRegression(C=C, max_iter=2000, random_state=seed).fit((X - mean) / scale, y)
        coef, intercept = model.coef_, model.intercept_
        if len(model.classes_) == 2:  # scikit-learn keeps one row for two classes: write both, a softmax then needs no case
            coef, intercept = np.vstack([-coef / 2, coef / 2]), np.array([-intercept[0] / 2, intercept[0] / 2])
        return cls(model.classes_.astype(str), coef.astype(np.float32), intercept.astype(np.float32), mean.astype(np.float32),
                   scale.astype(np.float32))

    def proba(self, X: np.ndarray) -> np.ndarray:
        """Rows of probabilities over :attr:`classes`."""
        z = ((np.atleast_2d(np.asarray(X, dtype=np.float32)) - self.mean) / self.scale) @ self.coef.T + self.intercept
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.{k}": getattr(self, k) for k in ("classes", "coef", "intercept", "mean", "scale")}

    @classmethod
    def from_arrays(cls, arrays: typing.Mapping[str, np.ndarray], prefix: str) -> AttributeClassifier:
        model = cls(*(np.asarray(arrays[f"{prefix}.{k}"]) for k in ("classes", "coef", "intercept", "mean", "scale")))
        k, n = len(model.classes), model.mean.shape[0] if model.mean.ndim == 1 else -1
        if model.coef.shape != (k, n) or model.intercept.shape != (k,) or model.scale.shape != (n,):
            raise ValueError(f"{prefix}: inconsistent array shapes")
        return model


@dataclasses.dataclass
class AttributeModel:
    """One :class:`AttributeClassifier` per attribute (``color``, ``shape``) over the same features."""

    classifiers: dict[str, AttributeClassifier]
    feature_names: tuple[str, ...]
    info: dict[str, typing.Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def fit(cls, X: np.ndarray, labels: typing.Mapping[str, typing.Sequence[str]], feature_names: typing.Sequence[str], *,
            C: float = 1.0, seed: int = 0) -> AttributeModel:
        """Learn from a feature matrix and, per attribute, one value per row."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != len(feature_names):
            raise ValueError(f"features must be (n, {len(feature_names)}), got {X.shape}")
        for attribute, values in labels.items():
            unknown = sorted(set(values) - set(ATTRIBUTES.get(attribute, ())))
            if attribute not in ATTRIBUTES or unknown:
                raise ValueError(f"unknown attribute {attribute!r} or values {unknown}")
        return cls({a: AttributeClassifier.fit(X, v, C=C, seed=seed) for a, v in labels.items()}, tuple(feature_names),
                   {"n": int(X.shape[0]), "C": C, "seed": seed})

    def predict_proba(self, X: np.ndarray) -> list[dict[str, dict[str, float]]]:
        """For every row (object), ``{attribute: {value: probability}}``; values never seen in training get 0."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float32))
        out: list[dict[str, dict[str, float]]] = [{} for _ in range(len(X))]
        for attribute, classifier in self.classifiers.items():
            p = classifier.proba(X)
            for row, probs in zip(out, p):
                row[attribute] = {v: 0.0 for v in ATTRIBUTES[attribute]}
                row[attribute].update({str(c): float(q) for c, q in zip(classifier.classes, probs)})
        return out

    def predict(self, X: np.ndarray) -> list[dict[str, str]]:
        """The likeliest value of each attribute, per row."""
        return [{a: max(d, key=d.get) for a, d in row.items()} for row in self.predict_proba(X)]

    def save(self, path: str | os.PathLike[str]) -> None:
        """One ``.npz``: a JSON header and the arrays (no pickle)."""
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "attributes": sorted(self.classifiers),
                  "features": list(self.feature_names), "info": self.info}
        arrays: dict[str, np.ndarray] = {}
        for attribute, classifier in self.classifiers.items():
            arrays.update(classifier.arrays(attribute))
        write_arrays(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, feature_names: typing.Sequence[str] | None = None) -> AttributeModel:
        """A model written by :meth:`save`; one-line ValueError if it is missing, damaged, foreign or for other features."""
        try:
            header, arrays = read_arrays(path, MODEL_FORMAT, MODEL_VERSION)
            names = tuple(header["features"])
            if feature_names is not None and tuple(feature_names) != names:
                raise ValueError("it was trained on other features (retrain it)")
            classifiers = {a: AttributeClassifier.from_arrays(arrays, a) for a in header["attributes"]}
            if any(c.mean.shape != (len(names),) for c in classifiers.values()):
                raise ValueError("its arrays do not match its feature list")
        except (KeyError, ValueError, TypeError, IndexError, AttributeError, ArithmeticError) as exc:  # a header or arrays of other shapes
            raise ValueError(f"cannot load the attribute model {os.fspath(path)}: {str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__}") from None
        return cls(classifiers, names, dict(header.get("info", {})))
