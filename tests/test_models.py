"""groundling.models: the model file, the Estimator contract (scikit-learn's API + save/load), cache-or-train, and the shipped models."""

from __future__ import annotations

import io
import os
import typing
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone

from groundling.models import Estimator, ModelFileError, cache_path, load_or_train, read_model, write_model
from groundling.numerics import logaddexp, logsumexp, logsumexp_list

REPO = Path(__file__).resolve().parents[1]


class Mean(Estimator):
    """The smallest learner: the mean of X, shifted by a parameter."""

    FORMAT = "test-mean"
    VERSION = 3
    REFUSAL = "cannot load the mean model {path}: {reason}"

    def __init__(self, shift: float = 0.0, label: str = "m") -> None:
        self.shift = shift
        self.label = label

    def fit(self, X: typing.Any, y: typing.Any = None, *, progress: typing.Any = None) -> Mean:
        self.mean_ = np.asarray(X, dtype=float).mean(axis=0) + self.shift
        if progress is not None:
            progress.advance()
        return self

    def predict(self, X: typing.Any) -> np.ndarray:
        self._require_fitted()
        return np.tile(self.mean_, (len(X), 1))

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        return {"n": int(self.mean_.size)}, {"mean": self.mean_}

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        mean = np.asarray(arrays["mean"], dtype=float)
        if mean.shape != (state["n"],):
            raise ValueError("the mean has the wrong shape")
        self.mean_ = mean


def test_the_model_file_is_one_npz_written_atomically_and_read_back(tmp_path):
    path = tmp_path / "m.npz"
    write_model(path, {"format": "f", "version": 1, "x": [1, 2]}, {"w": np.arange(3.0)})
    write_model(path, {"format": "f", "version": 1, "x": [3]}, {"w": np.arange(4.0)}, compressed=True)
    assert os.listdir(tmp_path) == ["m.npz"]  # replaced whole, no temporary left
    header, arrays = read_model(path, "f", 1)
    assert header["x"] == [3] and arrays["w"].tolist() == [0.0, 1.0, 2.0, 3.0]
    for fmt, version, reason in (("g", None, "not a g model"), (None, 2, "model version 1")):
        with pytest.raises(ModelFileError, match=reason):
            read_model(path, fmt, version)
    with pytest.raises(ValueError, match="names its format"):
        write_model(path, {"version": 1}, {})
    (tmp_path / "folder").mkdir()
    with pytest.raises(ModelFileError, match="a folder, not a model file"):
        read_model(tmp_path / "folder")
    with pytest.raises(ModelFileError, match="no such model file"):
        read_model(tmp_path / "absent.npz")
    with pytest.raises(ValueError, match="holds Python objects"):
        write_model(path, {"format": "f", "version": 1}, {"w": np.array([{}], dtype=object)})


def test_an_estimator_follows_scikit_learn_and_saves_through_the_model_file(tmp_path):
    model = Mean(shift=1.0)
    assert model.get_params() == {"shift": 1.0, "label": "m"} and clone(model).get_params() == model.get_params()
    with pytest.raises(ValueError, match="not fitted yet"):
        model.predict([[0.0]])
    with pytest.raises(ValueError, match="not fitted yet"):
        model.save(tmp_path / "m.npz")
    assert model.fit([[1.0, 2.0], [3.0, 4.0]]) is model and model.predict([[0]]).tolist() == [[3.0, 4.0]]
    model.save(tmp_path / "m.npz", info={"data": "two rows"})
    again = Mean.load(tmp_path / "m.npz")
    assert again.get_params() == model.get_params() and np.array_equal(again.mean_, model.mean_) and again.info_ == {"data": "two rows"}
    header, _ = read_model(tmp_path / "m.npz")
    assert header["estimator"].endswith("test_models.Mean") and header["state"] == {"n": 2}


@pytest.mark.parametrize(
    "damage, reason",
    [
        (lambda h, a: ({**h, "format": "other"}, a), "not a test-mean model"),
        (lambda h, a: ({**h, "version": 2}, a), "model version 2, this groundling reads version 3"),
        (lambda h, a: ({**h, "params": {"shift": 1.0}}, a), "hyper-parameters do not match"),
        (lambda h, a: ({**h, "state": {"n": 5}}, a), "the mean has the wrong shape"),
        (lambda h, a: (h, {}), "'mean'"),
    ],
)
def test_a_model_file_that_does_not_fit_the_code_is_refused_in_one_line(tmp_path, damage, reason):
    path = tmp_path / "m.npz"
    Mean().fit([[1.0, 2.0]]).save(path)
    write_model(path, *damage(*read_model(path)))
    with pytest.raises(ValueError) as caught:
        Mean.load(path)
    message = str(caught.value)
    assert message.startswith(f"cannot load the mean model {path}: ") and reason in message and "\n" not in message


def test_load_or_train_uses_the_shipped_model_then_a_cache_then_trains(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    trained: list[int] = []

    def train() -> Mean:
        trained.append(1)
        return Mean(shift=2.0).fit([[0.0]])

    log = io.StringIO()
    shipped = tmp_path / "shipped.npz"
    Mean(shift=5.0).fit([[0.0]]).save(shipped)
    key = {"format": Mean.FORMAT, "version": Mean.VERSION, "data": "abc"}
    assert load_or_train(Mean.load, train, name="mean", key=key, shipped=shipped, log=log).shift == 5.0 and not trained
    write_model(shipped, *(lambda h, a: ({**h, "version": 99}, a))(*read_model(shipped)))  # a model of another version ships
    first = load_or_train(Mean.load, train, name="mean", key=key, shipped=shipped, log=log)
    assert first.shift == 2.0 and trained == [1] and cache_path("mean", key).is_file()
    assert "the shipped mean model is not usable" in log.getvalue() and "cached the trained mean model" in log.getvalue()
    assert load_or_train(Mean.load, train, name="mean", key=key, shipped=shipped, log=log).shift == 2.0 and trained == [1]
    cache_path("mean", key).write_bytes(b"damaged")
    assert load_or_train(Mean.load, train, name="mean", key=key, log=log).shift == 2.0 and trained == [1, 1]
    assert cache_path("mean", {**key, "data": "abd"}) != cache_path("mean", key)  # other data, other cache


def test_logsumexp_is_stable_and_treats_no_mass_as_minus_infinity():
    a = np.array([[1000.0, 1000.0], [-np.inf, -np.inf]])
    assert logsumexp(a, axis=1)[0] == pytest.approx(1000.0 + np.log(2.0)) and logsumexp(a, axis=1)[1] == -np.inf
    assert logsumexp_list([-1e9, 0.0]) == pytest.approx(0.0) and logsumexp_list([-np.inf]) == -np.inf
    assert logaddexp(0.0, 0.0) == pytest.approx(np.log(2.0)) and logaddexp(-np.inf, 3.0) == 3.0


# -- the shipped parser models (their file format and limits: tests/test_atomic_files.py) -------------


def test_the_shipped_parser_models_load_and_record_their_training_data():
    from groundling.models import file_digest
    from groundling.plugins.parsers.attributes.parser import AttributeParser
    from groundling.plugins.parsers.rcl.learners import load

    rcl = load(REPO / "data" / "models" / "rcl" / "parser.npz")
    attributes = AttributeParser.load(REPO / "data" / "models" / "attributes" / "parser.npz")
    for model, data in ((rcl, "corpus/directions.jsonl"), (attributes, "tabletop/descriptions.jsonl")):
        record = model.info_["trained_on"]
        assert record["data"] == data and record["shipped"] and record["sha256"] == file_digest(REPO / "data" / data)
