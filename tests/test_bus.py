"""Messages and the zenoh session: symmetric encoding, refusal of bad frames, guarded callbacks."""

from __future__ import annotations

import dataclasses
import time
import uuid

import numpy as np
import pytest
from conftest import bus_pair

from groundling.bus.codec import MessageError, decode, encode, message
from groundling.bus.messages import TaskEvent, TaskRequest
from groundling.bus.session import Bus


@message("test_depth_frame", schema=2)
@dataclasses.dataclass
class DepthFrame:
    stamp: float
    frame_id: str
    rgb: np.ndarray
    depth: np.ndarray


def _frame() -> DepthFrame:
    rng = np.random.default_rng(7)
    return DepthFrame(1.5, "shoulder", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), rng.random((48, 64), dtype=np.float32))


def test_arrays_travel_as_raw_buffers_and_round_trip_exactly():
    frame = _frame()
    data = encode(frame)
    assert frame.rgb.tobytes() in data and frame.depth.tobytes() in data  # not re-encoded through JSON
    back = decode(data, DepthFrame)
    assert (back.stamp, back.frame_id) == (1.5, "shoulder")
    assert back.rgb.dtype == np.uint8 and np.array_equal(back.rgb, frame.rgb)
    assert back.depth.dtype == np.float32 and np.array_equal(back.depth, frame.depth)
    assert not back.depth.flags.writeable  # a zero-copy view on the received frame


def test_frames_are_the_same_bytes_whatever_the_arrays_memory_order_and_decode_to_views():
    frame = _frame()
    data = encode(frame)
    header_end = len(data) - frame.rgb.nbytes - frame.depth.nbytes
    assert data[header_end:] == frame.rgb.tobytes() + frame.depth.tobytes()  # each array's bytes, in field order
    # a Fortran-order copy and a big-endian copy frame to the very same bytes (C order, little endian on the wire)
    other = dataclasses.replace(frame, rgb=np.asfortranarray(frame.rgb), depth=frame.depth.astype(">f4"))
    assert not other.rgb.flags.c_contiguous and other.depth.dtype.byteorder == ">"
    assert encode(other) == data
    assert encode(dataclasses.replace(frame, rgb=frame.rgb[:, ::-1][:, ::-1])) == data  # a strided view of the same pixels
    received = bytearray(data)  # as a subscriber holds it
    back = decode(received, DepthFrame)
    for array, offset in ((back.rgb, header_end), (back.depth, header_end + frame.rgb.nbytes)):
        assert np.shares_memory(array, np.frombuffer(received, dtype=np.uint8))  # a view on the frame, not a copy
        assert array.__array_interface__["data"][0] == np.frombuffer(received, dtype=np.uint8)[offset:].__array_interface__["data"][0]
    assert np.array_equal(back.rgb, frame.rgb) and np.array_equal(back.depth, frame.depth)


def test_task_messages_round_trip():
    request = TaskRequest(tree="demo", blackboard={"/task/n": 3})
    assert decode(encode(request), TaskRequest) == request
    event = TaskEvent(id=request.id, state="failed", tree="demo", reason="no", bad_input=True)
    assert decode(encode(event)) == event


@pytest.mark.parametrize(
    "mutate, kind",
    [
        (lambda d: b"XXXX" + d[4:], "malformed"),
        (lambda d: d[:-5], "malformed"),
        (lambda d: d + b"\0", "malformed"),
        (lambda d: d[:10], "malformed"),
        (lambda d: d.replace(b'"schema":2', b'"schema":3'), "wrong-version"),
        (lambda d: d.replace(b"test_depth_frame", b"test_depth_fraMe"), "unknown-type"),
        (lambda d: _reframe(d, b'"float32"', b'"object"'), "malformed"),
        (lambda d: _reframe(d, b'"shape":[48,64]', b'"shape":[4800,6400]'), "malformed"),
    ],
)
def test_bad_frames_are_refused_with_a_kind(mutate, kind):
    with pytest.raises(MessageError) as caught:
        decode(mutate(encode(_frame())))
    assert caught.value.kind == kind


def test_oversized_and_wrong_type_frames_are_refused():
    with pytest.raises(MessageError, match="oversized"):
        decode(encode(_frame()), max_bytes=1000)
    with pytest.raises(MessageError, match="expected 'task_request', got 'test_depth_frame'"):
        decode(encode(_frame()), TaskRequest)


def _reframe(data: bytes, old: bytes, new: bytes) -> bytes:
    """Edit a frame's JSON header and fix its length, as a buggy or hostile sender might."""
    length = int.from_bytes(data[4:8], "little")
    header = data[8 : 8 + length].replace(old, new)
    return data[:4] + len(header).to_bytes(4, "little") + header + data[8 + length :]


def test_invalid_field_values_are_refused():
    bad = _reframe(encode(TaskRequest(tree="demo")), b'"tree":"demo"', b'"tree":""')
    with pytest.raises(MessageError, match="tree must be a non-empty string"):
        decode(bad, TaskRequest)
    with pytest.raises(MessageError, match="no field"):
        decode(encode(TaskRequest(tree="demo")).replace(b'"stamp"', b'"stomp"'), TaskRequest)


def test_bus_drops_bad_messages_and_keeps_delivering_good_ones():
    server, client = bus_pair()
    robot = f"bus-{uuid.uuid4().hex[:8]}"
    received: list[TaskRequest] = []
    with Bus(server, robot) as listener, Bus(client, robot) as sender:
        listener.subscribe_messages("task", TaskRequest, lambda _k, m: received.append(m))
        listener.subscribe("raw", lambda _k, _p: 1 / 0)  # a handler that raises
        time.sleep(0.3)
        for payload in (b"junk", encode(_frame()), encode(TaskRequest(tree="a")), b"junk again", encode(TaskRequest(tree="b"))):
            sender.put("task", payload)
        sender.put("raw", b"x")
        deadline = time.monotonic() + 5
        while len(received) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.1)
    assert [m.tree for m in received] == ["a", "b"]
    assert listener.dropped["malformed"] == 2 and listener.dropped["wrong-type"] == 1
    assert listener.dropped["handler-error"] == 1


def test_keys_are_scoped_to_the_robot():
    assert Bus(robot="gambit").key("sensor/joint_state") == "groundling/gambit/sensor/joint_state"
