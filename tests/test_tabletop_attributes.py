"""Per-attribute logistic regression held as arrays (plugins/perception/tabletop/attributes.py)."""

from __future__ import annotations

import numpy as np
import pytest

from groundling.plugins.perception.tabletop.attributes import AttributeModel
from groundling.vocabulary import COLORS, SHAPES

NAMES = ("a", "b", "c", "d")


def data(seed: int, n: int = 400) -> tuple[np.ndarray, dict[str, list[str]]]:
    """Features where colour lives in the first two dimensions and shape in the last two, plus noise."""
    rng = np.random.default_rng(seed)
    colours = rng.integers(0, len(COLORS), n)
    shapes = rng.integers(0, len(SHAPES), n)
    angle_c = 2 * np.pi * colours / len(COLORS)
    angle_s = 2 * np.pi * shapes / len(SHAPES)
    X = np.column_stack([np.cos(angle_c), np.sin(angle_c), np.cos(angle_s), np.sin(angle_s)]) * 3 + rng.normal(0, 0.3, (n, 4))
    return X, {"color": [COLORS[i] for i in colours], "shape": [SHAPES[i] for i in shapes]}


def test_it_learns_each_attribute_from_its_own_features_and_generalises():
    X, labels = data(0)
    model = AttributeModel.fit(X, labels, NAMES)
    X_test, truth = data(1, 200)
    guesses = model.predict(X_test)
    for attribute in ("color", "shape"):
        accuracy = np.mean([g[attribute] == t for g, t in zip(guesses, truth[attribute])])
        assert accuracy > 0.95, attribute
    row = model.predict_proba(X_test[:1])[0]
    assert set(row["color"]) == set(COLORS) and sum(row["color"].values()) == pytest.approx(1.0)


def test_saved_and_loaded_it_gives_the_same_probabilities(tmp_path):
    X, labels = data(2)
    model = AttributeModel.fit(X, labels, NAMES)
    model.save(tmp_path / "m.npz")
    again = AttributeModel.load(tmp_path / "m.npz", feature_names=NAMES)
    assert again.predict_proba(X[:5]) == model.predict_proba(X[:5])


def test_two_values_only_still_give_a_distribution():
    X, labels = data(3)
    keep = [i for i, c in enumerate(labels["color"]) if c in ("red", "blue")]
    model = AttributeModel.fit(X[keep], {"color": [labels["color"][i] for i in keep]}, NAMES)
    row = model.predict_proba(X[keep[:1]])[0]["color"]
    assert row["green"] == 0.0 and row["red"] + row["blue"] == pytest.approx(1.0)


def test_bad_models_and_labels_are_refused_in_one_line(tmp_path):
    X, labels = data(4)
    with pytest.raises(ValueError, match="unknown attribute"):
        AttributeModel.fit(X, {"colour": labels["color"]}, NAMES)
    (tmp_path / "bad.npz").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="cannot load the attribute model") as info:
        AttributeModel.load(tmp_path / "bad.npz")
    assert "\n" not in str(info.value)
    AttributeModel.fit(X, labels, NAMES).save(tmp_path / "m.npz")
    with pytest.raises(ValueError, match="other features"):
        AttributeModel.load(tmp_path / "m.npz", feature_names=("x",))
