"""The codec refuses every hostile frame with a MessageError that names the field, and only that.

Each input issue 14 lists (a command that decoded and then stopped the arm) is
sent here as a frame a peer could build by hand, and must be refused on decode
with kind ``invalid-field`` and ``field`` set; so must the bounds on headers
(size, nesting), numbers (huge, non-finite), arrays (dtype, ndim, shape, bytes)
and strings.
"""

from __future__ import annotations

import dataclasses
import json
import typing

import numpy as np
import pytest

from groundling.bus.codec import MAX_HEADER_BYTES, MessageError, boundary_escapes, decode, encode, message
from groundling.bus.commands import ArmEvent, CameraRequest, GripperCommand, JointTargets, Trajectory
from groundling.bus.fields import FieldError, limits, validate
from groundling.bus.sensors import JointState, RGBDFrame

Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _parts(frame: bytes) -> tuple[dict[str, typing.Any], bytes]:
    length = int.from_bytes(frame[4:8], "little")
    return json.loads(frame[8 : 8 + length]), frame[8 + length :]


def _frame(header: dict[str, typing.Any] | bytes, buffers: bytes) -> bytes:
    text = header if isinstance(header, bytes) else json.dumps(header).encode()
    return b"GLNG" + len(text).to_bytes(4, "little") + text + buffers


def with_fields(msg: object, **changes: typing.Any) -> bytes:
    """``msg`` encoded, then its header's fields edited as a hand-built frame would have them."""
    header, buffers = _parts(encode(msg))
    header["fields"].update(changes)
    return _frame(header, buffers)


def with_raw(msg: object, name: str, literal: str) -> bytes:
    """``msg`` encoded with field ``name``'s JSON replaced by ``literal`` (NaN, a 5000-digit number ...)."""
    header, buffers = _parts(encode(msg))
    header["fields"][name] = "@@RAW@@"
    return _frame(json.dumps(header).replace('"@@RAW@@"', literal).encode(), buffers)


def with_array(msg: object, name: str, value: np.ndarray) -> bytes:
    """``msg`` with array field ``name`` swapped for ``value`` (which no constructor would have allowed)."""
    header, buffers = _parts(encode(msg))
    out, offset = b"", 0
    for spec in header["arrays"]:
        size = int(np.prod(spec["shape"])) * np.dtype(spec["dtype"]).itemsize
        data = buffers[offset : offset + size]
        if spec["field"] == name:
            spec["dtype"], spec["shape"], data = value.dtype.name, list(value.shape), value.tobytes()
        out, offset = out + data, offset + size
    return _frame(header, out)


def refused(data: bytes, kind: str = "invalid-field") -> MessageError:
    with pytest.raises(MessageError) as caught:
        decode(data)
    assert caught.value.kind == kind, str(caught.value)
    assert len(str(caught.value)) < 300 and "\n" not in str(caught.value)  # one line, never a payload's worth
    return caught.value


def _targets() -> JointTargets:
    return JointTargets(100.0, Q.copy(), 0.5)


def _trajectory() -> Trajectory:
    return Trajectory(100.0, np.array([0.5, 1.0, 2.0]), np.stack([Q, Q + 0.1, Q + 0.2]), "t1")


def _frame_msg(width: int = 6, height: int = 4) -> RGBDFrame:
    rng = np.random.default_rng(3)
    return RGBDFrame(
        1.0,
        "shoulder",
        width,
        height,
        5.0,
        5.0,
        2.5,
        1.5,
        [0.0] * 15 + [1.0],
        rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
        rng.random((height, width), dtype=np.float32),
    )


def _state() -> JointState:
    return JointState(1.0, [f"j{i}" for i in range(7)], Q.copy(), np.zeros(7), np.zeros(7), 0.04, False)


# -- the inputs of issue 14 --------------------------------------------------------


ISSUE_INPUTS = [
    ("speed '0.5'", lambda: with_fields(_targets(), speed="0.5"), "speed", "JointTargets.speed: expected a number, got str"),
    ("force 'x'", lambda: with_fields(GripperCommand(1.0, "close"), force="x"), "force", "GripperCommand.force: expected a number, got str"),
    ("force null", lambda: with_fields(GripperCommand(1.0, "close"), force=None), "force", "expected a number, got null"),
    ("force [1, 2]", lambda: with_fields(GripperCommand(1.0, "close"), force=[1, 2]), "force", "expected a number, got list"),
    ("open, width 'x'", lambda: with_fields(GripperCommand(1.0, "open"), width="x"), "width", "GripperCommand.width: expected a number, got str"),
    ("times NaN", lambda: with_array(_trajectory(), "times", np.array([0.5, np.nan, 2.0])), "times", "NaN or infinite"),
    ("positions inf", lambda: with_array(_trajectory(), "positions", np.stack([Q, Q + np.inf, Q])), "positions", "NaN or infinite"),
    ("times non-increasing", lambda: with_array(_trajectory(), "times", np.array([0.5, 0.5, 2.0])), "times", "must increase"),
    ("times negative", lambda: with_array(_trajectory(), "times", np.array([-1.0, 0.5, 2.0])), "times", "must lie in"),
    ("too many waypoints", lambda: with_array(_trajectory(), "times", np.arange(1.0, 10_002.0)), "times", "expected (1..10000,)"),
    ("waypoints without times", lambda: with_array(_trajectory(), "positions", np.stack([Q, Q])), "positions", "2 waypoints for 3 times"),
    ("camera width 640.5", lambda: with_fields(CameraRequest("shoulder"), width=640.5), "width", "CameraRequest.width: expected an integer, got float 640.5"),
    ("camera width 10", lambda: with_fields(CameraRequest("shoulder"), width=10), "width", "outside 16..1920"),
    ("camera width 1921", lambda: with_fields(CameraRequest("shoulder"), width=1921), "width", "above the maximum"),
    ("camera height 1441", lambda: with_fields(CameraRequest("shoulder"), height=1441), "height", "above the maximum"),
    ("camera rate 61", lambda: with_fields(CameraRequest("shoulder"), rate_hz=61), "rate_hz", "above the maximum"),
    ("camera rate -1", lambda: with_fields(CameraRequest("shoulder"), rate_hz=-1), "rate_hz", "below the minimum"),
    ("camera rate NaN", lambda: with_raw(CameraRequest("shoulder"), "rate_hz", "NaN"), "rate_hz", "finite"),
    ("camera width true", lambda: with_fields(CameraRequest("shoulder"), width=True), "width", "got bool"),
    ("speed 0", lambda: with_fields(_targets(), speed=0), "speed", "below or at the minimum 0.0"),
    ("speed true", lambda: with_fields(_targets(), speed=True), "speed", "got bool"),
    ("speed Infinity", lambda: with_raw(_targets(), "speed", "Infinity"), "speed", "finite"),
    ("speed 1e999", lambda: with_raw(_targets(), "speed", "1e999"), "speed", "finite"),
    ("stamp of 5000 digits", lambda: with_raw(_targets(), "stamp", "9" * 5000), "stamp", "an integer of 5000 digits"),
    ("stamp of 20 digits", lambda: with_raw(_targets(), "stamp", "9" * 20), "stamp", "too large"),
    ("targets int array", lambda: with_array(_targets(), "position", np.zeros(7, dtype=np.int64)), "position", "dtype int64"),
    ("targets 2-D", lambda: with_array(_targets(), "position", np.zeros((7, 1))), "position", "2 dimensions"),
    ("targets 33 joints", lambda: with_array(_targets(), "position", np.zeros(33)), "position", "shape (33,)"),
    ("action 'fly'", lambda: with_fields(GripperCommand(1.0, "open"), action="fly"), "action", "expected one of 'open', 'close', 'width'"),
    ("action width, no width", lambda: with_fields(GripperCommand(1.0, "open"), action="width"), "width", "needs width"),
    ("gripper width 0.5", lambda: with_fields(GripperCommand(1.0, "open"), action="width", width=0.5), "width", "above the maximum"),
    ("missing stamp", lambda: _drop_field(_targets(), "stamp"), "stamp", "JointTargets.stamp: missing"),
]


def _drop_field(msg: object, name: str) -> bytes:
    header, buffers = _parts(encode(msg))
    del header["fields"][name]
    return _frame(header, buffers)


@pytest.mark.parametrize("case, make, field, why", ISSUE_INPUTS, ids=[c[0] for c in ISSUE_INPUTS])
def test_the_issues_bad_commands_are_refused_naming_the_field(case, make, field, why):
    error = refused(make())
    assert error.field == field
    assert why in str(error)


SENSOR_INPUTS = [
    ("rgb float", lambda: with_array(_frame_msg(), "rgb", np.zeros((4, 6, 3), np.float32)), "rgb", "dtype float32, expected uint8"),
    ("rgb 4 channels", lambda: with_array(_frame_msg(), "rgb", np.zeros((4, 6, 4), np.uint8)), "rgb", "shape (4, 6, 4)"),
    ("rgb not width x height", lambda: with_array(_frame_msg(), "rgb", np.zeros((5, 6, 3), np.uint8)), "rgb", "shape (4, 6, 3)"),
    ("depth float64", lambda: with_array(_frame_msg(), "depth", np.zeros((4, 6))), "depth", "dtype float64, expected float32"),
    ("depth 3-D", lambda: with_array(_frame_msg(), "depth", np.zeros((4, 6, 1), np.float32)), "depth", "3 dimensions"),
    ("depth wrong size", lambda: with_array(_frame_msg(), "depth", np.zeros((4, 5), np.float32)), "depth", "shape (4, 6)"),
    ("pose of 15", lambda: with_fields(_frame_msg(), pose=[0.0] * 15), "pose", "list of 15 items, expected 16..16"),
    ("pose NaN", lambda: with_raw(_frame_msg(), "pose", "[" + ",".join(["0.0"] * 15 + ["NaN"]) + "]"), "pose", "pose[15]: expected a finite number"),
    ("width 0", lambda: with_fields(_frame_msg(), width=0), "width", "below the minimum"),
    ("fx 0", lambda: with_fields(_frame_msg(), fx=0.0), "fx", "below or at the minimum"),
    ("seq -1", lambda: with_fields(_frame_msg(), seq=-1), "seq", "below the minimum"),
    ("joint position short", lambda: with_array(_state(), "position", np.zeros(6)), "position", "array of 7 values"),
    ("joint names not strings", lambda: with_fields(_state(), names=[1] * 7), "names", "names[0]: expected a string, got int"),
    ("33 joint names", lambda: with_fields(_state(), names=["j"] * 33), "names", "list of 33 items"),
    ("holding 1", lambda: with_fields(_state(), holding=1), "holding", "expected true or false, got int"),
    ("event kind too long", lambda: with_fields(ArmEvent(1.0, "grasp"), kind="k" * 65), "kind", "string of 65 characters"),
    ("event kind empty", lambda: with_fields(ArmEvent(1.0, "grasp"), kind=""), "kind", "string of 0 characters"),
    ("event detail too long", lambda: with_fields(ArmEvent(1.0, "grasp"), detail="d" * 1001), "detail", "string of 1001 characters"),
    ("event data NaN", lambda: with_raw(ArmEvent(1.0, "grasp"), "data", '{"x": [1, NaN]}'), "data", "data['x']: expected finite numbers"),
    ("event data too many keys", lambda: with_fields(ArmEvent(1.0, "grasp"), data={str(i): i for i in range(257)}), "data", "mapping of 257 items"),
    ("event data huge integer", lambda: with_raw(ArmEvent(1.0, "grasp"), "data", '{"n": ' + "9" * 40 + "}"), "data", "integer of 40 digits"),
    ("event data lone surrogate", lambda: with_raw(ArmEvent(1.0, "grasp"), "data", '{"s": "\\ud800"}'), "data", "lone surrogate"),
]


@pytest.mark.parametrize("case, make, field, why", SENSOR_INPUTS, ids=[c[0] for c in SENSOR_INPUTS])
def test_sensor_and_event_fields_are_bounded(case, make, field, why):
    error = refused(make())
    assert error.field == field
    assert why in str(error)


def test_good_messages_still_round_trip():
    for msg in (
        _targets(),
        _trajectory(),
        GripperCommand(1.0, "width", 0.05, 20.0),
        CameraRequest("palm", 0.0, 320, 240),
        ArmEvent(1.0, "deadman", "holding", {"since_last_s": 0.5, "q": [1, 2.5, None]}),
        _frame_msg(),
        _state(),
    ):
        data = encode(msg)
        again = decode(data, type(msg))
        assert encode(again) == data
    frame = decode(encode(_frame_msg()), RGBDFrame)
    assert np.isnan(decode(encode(dataclasses.replace(frame, depth=np.full((4, 6), np.nan, np.float32)))).depth).all()  # missing depth is NaN
    assert decode(encode(GripperCommand(1.0, "close", force=40))).force == 40.0  # an int is a number


def test_commands_check_their_fields_on_construction_too():
    with pytest.raises(FieldError, match="speed: expected a number, got str"):
        JointTargets(1.0, Q.copy(), "0.5")  # type: ignore[arg-type]
    with pytest.raises(FieldError, match="times: array holds NaN"):
        Trajectory(1.0, np.array([0.0, np.nan]), np.stack([Q, Q]))
    with pytest.raises(FieldError, match="width"):
        CameraRequest("shoulder", width=640.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):  # FieldError is a ValueError: existing handlers keep working
        GripperCommand(1.0, "open", force=float("nan"))


# -- headers, nesting, arrays, bytes ------------------------------------------------


def test_an_oversized_header_is_refused_from_its_length_before_parsing():
    huge = b"[" * (MAX_HEADER_BYTES + 1)
    assert refused(_frame(huge, b""), "oversized").field is None
    with pytest.raises(ValueError, match="header of"):
        encode(ArmEvent(1.0, "x", data={"blob": "x" * MAX_HEADER_BYTES}))


@pytest.mark.parametrize("depth", [33, 40, 1000, 200_000])
def test_deep_nesting_is_refused_without_recursing(depth):
    header, buffers = _parts(encode(ArmEvent(1.0, "x")))
    text = json.dumps(header).replace('"data": {}', '"data": {"a": ' + "[" * depth + "]" * depth + "}")
    error = refused(_frame(text.encode(), buffers), "malformed")
    assert "nests" in str(error)


def test_nesting_up_to_the_limit_is_read_and_brackets_in_strings_do_not_count():
    header, buffers = _parts(encode(ArmEvent(1.0, "x", detail="[[[[" * 200)))
    inner = "[" * 29 + "1" + "]" * 29  # header { fields { data { ...29 } } }: 32 deep
    text = json.dumps(header).replace('"data": {}', '"data": {"a": ' + inner + "}")
    event = decode(_frame(text.encode(), buffers), ArmEvent)
    assert event.detail.startswith("[[[[")
    text = json.dumps(header).replace('"data": {}', '"data": {"a": [' + inner + "]}")
    refused(_frame(text.encode(), buffers), "malformed")


@pytest.mark.parametrize("shape", [[2**62, 2**62], [2**31] * 4, [1, 1, 1, 1, 1], [-1], [1.5], [True], "7", [10**40]])
def test_array_shapes_are_bounded_and_overflow_safe(shape):
    header, buffers = _parts(encode(_targets()))
    header["arrays"][0]["shape"] = shape
    assert refused(_frame(header, buffers), "malformed").field is None


@pytest.mark.parametrize(
    "edit",
    [
        lambda h: h["arrays"][0].update(dtype="object"),
        lambda h: h["arrays"][0].update(dtype=">f8"),
        lambda h: h["arrays"][0].update(field="speed"),  # an array for a number ...
        lambda h: h["arrays"].append(dict(h["arrays"][0])),  # ... or the same array twice
        lambda h: h["arrays"][0].update(extra=1),
        lambda h: h.update(schema=True),
        lambda h: h.update(extra=1),
        lambda h: h.update(fields=[]),
        lambda h: h["fields"].update({"a\nb": 1}),  # an unknown field, quoted on one line
    ],
)
def test_header_structure_is_checked(edit):
    header, buffers = _parts(encode(_targets()))
    edit(header)
    refused(_frame(header, buffers + bytes(56)), "malformed")


def test_an_array_where_a_value_belongs_and_a_value_where_an_array_belongs():
    header, _ = _parts(encode(CameraRequest("palm")))
    header["fields"].pop("width")
    header["arrays"] = [{"field": "width", "dtype": "int64", "shape": [1]}]
    assert refused(_frame(header, np.array([640]).tobytes())).field == "width"
    header, _ = _parts(encode(_targets()))
    header["arrays"], header["fields"]["position"] = [], list(Q)
    assert "expected an array, got list" in str(refused(_frame(header, b"")))


def test_any_bytes_give_a_message_error_and_messages_are_short():
    for data in (
        b"",
        b"GLNG",
        b"GLNG\xff\xff\xff\xff",
        b"GLNG\x02\x00\x00\x00{}",
        b"GLNG\x04\x00\x00\x00\xff\xfe\xfd\xfc",
        _frame({"type": "t" * 70_000, "schema": 1, "fields": {}, "arrays": []}, b""),
    ):
        with pytest.raises(MessageError) as caught:
            decode(data)
        assert caught.value.field is None and len(str(caught.value)) < 300
    with pytest.raises(MessageError, match="expected bytes"):
        decode("GLNG")  # type: ignore[arg-type]
    with pytest.raises(MessageError, match="not contiguous"):
        decode(memoryview(encode(_targets()) * 2)[::2])
    assert decode(memoryview(np.frombuffer(encode(_targets()), np.uint8).copy()), JointTargets).speed == 0.5


# -- the checker itself, on a message type made for it ------------------------------------


@message("test_codec_safety_probe", schema=1)
@dataclasses.dataclass
class Probe:
    level: typing.Literal["low", "high"]
    counts: dict[str, int] = dataclasses.field(default_factory=dict)
    gains: list[float] | None = dataclasses.field(default=None, metadata=limits(min=-1.0, max=1.0, max_len=3))
    reading: float = dataclasses.field(default=0.0, metadata=limits(finite=False))
    note: str = dataclasses.field(default="", metadata=limits(max_len=5))
    extra: typing.Any = None

    def __post_init__(self) -> None:
        if self.note == "boom":
            raise TypeError("a __post_init__ that is not robust")  # what the last line of defence is for


def test_the_checker_follows_annotations_and_limits():
    ok = decode(with_raw(Probe("low", {"a": 1}, [0.5, -1], note="hi", extra={"k": [1, None]}), "reading", "NaN"), Probe)
    assert np.isnan(ok.reading) and ok.gains == [0.5, -1.0] and isinstance(ok.gains[1], float)  # opted out of finiteness
    assert refused(with_fields(Probe("low"), level="medium")).field == "level"
    assert refused(with_fields(Probe("low"), level=True)).field == "level"
    assert "counts['a']: expected an integer, got float" in str(refused(with_fields(Probe("low"), counts={"a": 1.5})))
    assert "gains[1]: 2.0 is above the maximum 1.0" in str(refused(with_fields(Probe("low"), gains=[0.0, 2.0])))
    assert "list of 4 items" in str(refused(with_fields(Probe("low"), gains=[0.0] * 4)))
    assert refused(with_fields(Probe("low"), gains="0.5")).field == "gains"
    assert refused(with_fields(Probe("low"), note="toolong")).field == "note"
    assert refused(with_raw(Probe("low"), "extra", "[Infinity]")).field == "extra"
    assert refused(with_fields(Probe("low"), counts={"a": 2**53})).field == "counts"
    validate(Probe("high", gains=[1.0]))
    with pytest.raises(FieldError, match="gains"):
        validate(Probe("high", gains=[3.0]))


def test_an_unexpected_exception_is_still_a_message_error_and_is_counted():
    before = boundary_escapes().get("TypeError", 0)
    assert refused(with_fields(Probe("low"), note="boom"), "internal").field is None
    assert boundary_escapes().get("TypeError", 0) == before + 1


def test_an_annotation_the_checker_cannot_read_is_refused_at_registration():
    with pytest.raises(TypeError, match="unsupported field annotation"):

        @message("test_codec_safety_tuple", schema=1)
        @dataclasses.dataclass
        class Pair:
            xy: tuple[int, int]
