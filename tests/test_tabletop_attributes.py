"""Per-attribute logistic regression held as arrays (plugins/perception/tabletop/attributes.py), a scikit-learn estimator."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from groundling.array_files import write_arrays
from groundling.plugins.perception.tabletop.attributes import AttributeClassifier, AttributeModel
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
    model = AttributeModel(feature_names=NAMES).fit(X, labels)
    X_test, truth = data(1, 200)
    guesses = model.predict(X_test)
    assert guesses.shape == (200, 2) and model.attributes_ == ("color", "shape")
    for k, attribute in enumerate(model.attributes_):
        assert np.mean(guesses[:, k] == np.array(truth[attribute])) > 0.95, attribute
    assert model.score(X_test, truth) > 0.9
    colour, shape = model.predict_proba(X_test[:3])
    assert colour.shape == (3, len(COLORS)) and shape.shape == (3, len(SHAPES))
    assert np.allclose(colour.sum(axis=1), 1.0) and list(model.classes_[0]) == sorted(COLORS)
    row = model.distributions(X_test[:1])[0]
    assert set(row["color"]) == set(COLORS) and sum(row["color"].values()) == pytest.approx(1.0)


def test_it_follows_the_scikit_learn_estimator_contract():
    X, labels = data(5)
    model = AttributeModel(feature_names=NAMES, C=0.5)
    assert model.get_params() == {"feature_names": NAMES, "attributes": ("color", "shape"), "C": 0.5, "seed": 0}
    assert model.set_params(C=2.0) is model and model.C == 2.0
    with pytest.raises(ValueError, match="not fitted"):
        model.predict(X)
    table = np.column_stack([labels["color"], labels["shape"]])
    fitted = clone(model).fit(X, table)  # y as a 2-D array, columns in `attributes` order
    assert fitted.predict(X[:4]).tolist() == model.fit(X, labels).predict(X[:4]).tolist()
    single = AttributeClassifier().fit(X, labels["color"])
    assert single.score(X, labels["color"]) > 0.9 and single.predict_proba(X[:2]).shape == (2, len(set(labels["color"])))


def test_saved_and_loaded_it_gives_the_same_probabilities(tmp_path):
    X, labels = data(2)
    model = AttributeModel(feature_names=NAMES).fit(X, labels)
    model.save(tmp_path / "m.npz", info={"scenes": [1, 2]})
    again = AttributeModel.load(tmp_path / "m.npz", feature_names=NAMES)
    assert again.distributions(X[:5]) == model.distributions(X[:5])
    assert again.get_params() == {**model.get_params(), "feature_names": list(NAMES), "attributes": ["color", "shape"]}
    assert again.info_["scenes"] == [1, 2] and again.info_["n"] == 400


def test_a_model_of_the_previous_file_layout_still_loads(tmp_path):
    X, labels = data(6)
    model = AttributeModel(feature_names=NAMES).fit(X, labels)
    arrays = {}
    for attribute, classifier in model.classifiers_.items():
        arrays.update({f"{attribute}.{k}": getattr(classifier, f"{k}_") for k in ("classes", "coef", "intercept", "mean", "scale")})
    write_arrays(
        tmp_path / "v1.npz",
        {
            "format": "groundling-tabletop-attributes",
            "version": 1,
            "attributes": ["color", "shape"],
            "features": list(NAMES),
            "info": {"n": 400, "C": 1.0, "seed": 0},
        },
        arrays,
    )
    old = AttributeModel.load(tmp_path / "v1.npz", feature_names=NAMES)
    assert old.distributions(X[:3]) == model.distributions(X[:3]) and old.info_["n"] == 400


def test_two_values_only_still_give_a_distribution():
    X, labels = data(3)
    keep = [i for i, c in enumerate(labels["color"]) if c in ("red", "blue")]
    model = AttributeModel(feature_names=NAMES).fit(X[keep], {"color": [labels["color"][i] for i in keep]})
    row = model.distributions(X[keep[:1]])[0]["color"]
    assert row["green"] == 0.0 and row["red"] + row["blue"] == pytest.approx(1.0)


def test_bad_models_and_labels_are_refused_in_one_line(tmp_path):
    X, labels = data(4)
    with pytest.raises(ValueError, match="unknown attribute"):
        AttributeModel(feature_names=NAMES).fit(X, {"colour": labels["color"]})
    (tmp_path / "bad.npz").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="cannot load the attribute model") as info:
        AttributeModel.load(tmp_path / "bad.npz")
    assert "\n" not in str(info.value)
    AttributeModel(feature_names=NAMES).fit(X, labels).save(tmp_path / "m.npz")
    with pytest.raises(ValueError, match="other features"):
        AttributeModel.load(tmp_path / "m.npz", feature_names=("x",))
