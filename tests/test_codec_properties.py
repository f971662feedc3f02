"""Property: whatever the bytes, decode returns a valid message of a registered type or raises MessageError.

Hypothesis drives three kinds of input (derandomized, so every run tries the
same examples): arbitrary bytes, with and without a well-formed frame's
prefix; the fuzzer's mutations (:mod:`groundling.bus.mutations`) of real
encoded messages of every registered type, with hypothesis choosing the
mutations; and arbitrary JSON values put into any field of any real message.
An accepted message must pass the field checks again and survive encoding and
decoding once more (:func:`~groundling.bus.mutations.outcome`).
"""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundling.bus.codec import MAGIC, boundary_escapes, decode, encode, registered_types
from groundling.bus.examples import examples, import_message_modules
from groundling.bus.mutations import assemble, mutate, outcome, split

import_message_modules(["groundling", "groundling.plugins"])
EXAMPLES, MISSING = examples()
FRAMES = [encode(m) for msgs in EXAMPLES.values() for m in msgs]
FAST = settings(max_examples=300, derandomize=True, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

JSON = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**70), max_value=2**70) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


def _assert_not_escaped(data: bytes) -> str:
    before = boundary_escapes()
    result, detail = outcome(data)
    assert result != "escape", f"{detail} on {data[:200]!r}"
    assert boundary_escapes() == before, "the codec's last line of defence was reached"
    return result


def test_every_registered_type_has_an_example_that_round_trips():
    assert not MISSING, f"no example message for {MISSING}"
    for name, cls in registered_types().items():
        for msg in EXAMPLES.get(name, []):
            data = encode(msg)
            assert encode(decode(data, cls)) == data, name


@FAST
@given(st.binary(max_size=512))
def test_arbitrary_bytes(data):
    _assert_not_escaped(data)


@FAST
@given(st.binary(max_size=256), st.integers(min_value=0, max_value=2**32 - 1))
def test_arbitrary_bytes_behind_a_frame_prefix(body, length):
    _assert_not_escaped(MAGIC + length.to_bytes(4, "little") + body)


@FAST
@given(st.sampled_from(FRAMES), st.randoms(use_true_random=False))
def test_mutations_of_real_messages_of_every_type(frame, rng):
    _assert_not_escaped(mutate(rng, frame, FRAMES))


@FAST
@given(st.sampled_from(FRAMES), st.data())
def test_any_json_value_in_any_field(frame, data):
    header, buffers = split(frame)
    names = sorted(header["fields"]) + ["not_a_field"]
    name = data.draw(st.sampled_from(names))
    header["fields"][name] = data.draw(JSON)
    _assert_not_escaped(assemble(json.dumps(header).encode(), buffers))


@pytest.mark.parametrize("seed", range(3))
def test_a_few_thousand_seeded_mutations(seed):
    """The fuzzer's loop, small: counts of outcomes, none of them an escape (bench/fuzz_codec.py runs 100,000)."""
    import random

    rng = random.Random(seed)
    results = {"accepted": 0, "refused": 0}
    for _ in range(2000):
        results[_assert_not_escaped(mutate(rng, rng.choice(FRAMES), FRAMES))] += 1
    assert results["accepted"] > 0 and results["refused"] > 0  # both paths were exercised
