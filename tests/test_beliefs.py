"""The belief contract of groundling.beliefs: symmetric dicts, versions, one-line refusals, the registry."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from groundling.beliefs import Belief, BeliefError, ObjectHypothesis, ObjectsBelief, from_any_dict, register


def _belief() -> ObjectsBelief:
    cube = ObjectHypothesis(
        "obj0",
        np.array([0.4, 0.1, 0.02]),
        0.3,
        np.array([0.04, 0.04, 0.04]),
        np.array([[0.38, 0.08], [0.42, 0.08], [0.42, 0.12]]),
        {"colour": {"red": 0.9, "blue": 0.1}},
    )
    return ObjectsBelief(stamp=2.5, camera="shoulder", objects=(cube,), plane=np.array([0.0, 0.0, 1.0, 0.0]))


def test_a_belief_survives_json_and_back_equal():
    belief = _belief()
    again = from_any_dict(json.loads(json.dumps(belief.to_dict())))
    assert isinstance(again, ObjectsBelief)
    assert again.to_dict() == belief.to_dict()
    assert again.objects[0].most_probable("colour") == "red"
    np.testing.assert_array_equal(again.objects[0].footprint, belief.objects[0].footprint)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"version": 99}, "version"),
        ({"kind": "chess.board"}, "expected"),
        ({"stamp": "soon"}, "stamp"),
        ({"surprise": 1}, "surprise"),
    ],
)
def test_a_bad_dict_is_one_refusal_naming_what_is_wrong(change, field):
    data = {**_belief().to_dict(), **change}
    with pytest.raises(BeliefError, match=field) as caught:
        ObjectsBelief.from_dict(data)
    assert "\n" not in str(caught.value)


def test_a_non_finite_array_is_refused():
    data = _belief().to_dict()
    data["objects"][0]["position"] = [float("nan"), 0.0, 0.0]
    with pytest.raises(BeliefError, match="position"):
        ObjectsBelief.from_dict(data)


def test_a_field_named_like_the_envelope_cannot_be_registered():
    @dataclasses.dataclass(frozen=True)
    class Clash(Belief):
        KIND = "test.clash"
        kind: str = "x"

    with pytest.raises(TypeError, match="kind"):
        register(Clash)


def test_an_unknown_kind_is_refused():
    with pytest.raises(BeliefError, match="unknown belief kind"):
        from_any_dict({"kind": "nobody.knows", "version": 1})
