"""640x480 RGB-D frames over our bus against raw zenoh put/subscribe of the same bytes.

What is measured, in one run, between two processes on this machine:

* a publisher in a child process (multiprocessing, ``spawn``) and the
  subscriber in this process, joined by zenoh peer sessions over an explicit
  ``tcp/127.0.0.1:<free port>`` endpoint with multicast scouting off (the
  subscriber listens, the publisher connects, as a learner would connect to
  the arm driver's endpoint);
* **ours**: a seeded :class:`~groundling.bus.sensors.RGBDFrame` (640x480 uint8
  RGB of a table-coloured scene with sensor noise, float32 depth of a tilted
  table plane 1.2-1.8 m away with 3 mm noise and 2 % NaN holes) is stamped
  with ``time.time()`` and encoded with :func:`groundling.bus.codec.encode`
  for every send, put through ``Bus.publisher("sensor/camera/shoulder/rgbd")``
  and received with ``Bus.subscribe_messages(..., RGBDFrame, handler)``, so
  encoding and decoding are both inside the latency (receive time minus
  ``frame.stamp``);
* **raw**: the same number of bytes (one encoded frame's size) with the send
  time and a sequence number in the first 16 bytes, through a plain
  ``zenoh.open`` session configured with the same endpoints, a declared
  publisher and a subscriber callback that takes the payload's bytes
  (``sample.payload.to_bytes()``, as ``Bus`` does) and reads the header; no
  encode, no decode. This is the floor of what any bus on zenoh can do.

Both sides publish at a paced 30 Hz (absolute schedule, no skipping) at the
same time, interleaved: one side's frame, half a period (16.7 ms) later the
other's, so every moment of the machine's load (other processes, frequency
scaling) lands on both alike and the ratio compares like with like; each
frame has the link to itself (one takes a few milliseconds). There are
``--rounds`` rounds of ``--seconds`` each, ours leading in odd rounds and raw
in even ones; one second of unrecorded warm-up goes first. Lost frames are counted from
sequence numbers (sent minus received, after a drain). ``fps`` is ours'
received frames over the wall time from each round's first send to its last
reception. ``ratio_p50`` is ours' median latency over raw's.

Then a throughput mode: each side publishes as fast as it can for
``--max-seconds``; ``max_fps`` is ours' received frames per second
(``raw_max_fps`` the baseline's, ``max_lost`` what zenoh dropped meanwhile).

Joint states: :class:`~groundling.bus.sensors.JointState` messages (7 joints,
as the driver sends) published at 200 Hz for ``--joint-seconds`` from the same
child, stamped with ``time.time()``; ``joint_state_p50_ms`` /
``joint_state_p99_ms`` are their bus latency (encode + zenoh + decode). They
are measured here and not from the simulated driver because the driver stamps
joint states with simulation time, which cannot be compared with the
receiver's clock; ``bench/sim_rate.py`` reports the driver's inter-arrival
jitter instead. ``joint_state_with_frames_p50_ms`` / ``_p99_ms`` repeat the
measurement with 30 Hz frames interleaved on the same session, as the driver
sends them, to show how much a 2 MB frame in flight delays a joint state.

Congestion control: ``Bus.publisher`` declares zenoh publishers with zenoh's
defaults (``CongestionControl.DROP``, ``Priority.DATA``). ``--congestion
block`` makes both sides of this benchmark declare their frame publishers
with ``CongestionControl.BLOCK`` instead (ours then bypasses
``Bus.publisher`` and calls ``session.declare_publisher`` on the Bus's
session with the Bus's key); the JSON says which was used.

Run from the repository root as ``python bench/bus_frames.py``. Progress goes
to stderr; the last line of stdout is one JSON object with ``ratio_p50``,
``p50_ms``, ``p99_ms``, ``fps``, ``lost``, ``raw_p50_ms``, ``raw_p99_ms``,
``raw_lost``, ``frame_bytes``, ``max_fps``, ``raw_max_fps``, ``max_lost``,
``joint_state_p50_ms``, ``joint_state_p99_ms``, ``joint_state_with_frames_p50_ms``,
``joint_state_with_frames_p99_ms``, ``congestion_control`` and
``targets_met`` (ratio_p50 <= 1.2, fps >= 30 minus 2 % for pacing, lost 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import multiprocessing.connection
import socket
import struct
import sys
import threading
import time
import typing
import uuid

import numpy as np
import zenoh

from groundling.bus.codec import encode
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus, zenoh_config
from groundling.config import BusConfig

WIDTH, HEIGHT = 640, 480
FRAME_KEY = "sensor/camera/shoulder/rgbd"
JOINT_KEY = "sensor/joint_state"
RAW_KEY = "bench/raw/rgbd"
RAW_HEADER = struct.Struct("<dq")  # send time (time.time()), sequence number
JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)]
FRAME_RATE_HZ = 30.0
JOINT_RATE_HZ = 200.0
SEED = 20240611
RATIO_TARGET = 1.2
FPS_TARGET = 30.0
DRAIN_SECONDS = 3.0  # at most, waiting for the last frames of a round
QUIET_SECONDS = 0.3  # a round is drained when nothing arrived for this long

Mode = typing.Literal["ours", "raw", "joint"]
SIDES: tuple[Mode, Mode] = ("ours", "raw")
JobMode = typing.Literal["ours", "raw", "joint", "mixed", "paired-ours", "paired-raw"]


def log(message: str) -> None:
    print(f"bus_frames: {message}", file=sys.stderr, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# -- content ---------------------------------------------------------------------


def make_frame(seed: int) -> RGBDFrame:
    """A deterministic frame that looks like the shoulder camera's view of a table."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    depth = 1.2 + 0.6 * (1.0 - rows / HEIGHT) + 0.05 * (cols / WIDTH - 0.5) ** 2
    depth = (depth + rng.normal(0.0, 0.003, depth.shape)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = np.nan
    table = np.array([158, 128, 97], dtype=np.float32)
    shade = (0.8 + 0.2 * rows / HEIGHT)[..., None]
    rgb = np.clip(table * shade + rng.normal(0.0, 6.0, (HEIGHT, WIDTH, 3)), 0, 255).astype(np.uint8)
    fx = (WIDTH / 2) / np.tan(np.radians(58.0) / 2)
    pose = [0.0, -0.91, 0.41, -0.10, -1.0, 0.0, 0.0, 0.0, 0.0, -0.41, -0.91, 1.35, 0.0, 0.0, 0.0, 1.0]
    return RGBDFrame(0.0, "shoulder", WIDTH, HEIGHT, float(fx), float(fx), WIDTH / 2 - 0.5, HEIGHT / 2 - 0.5, pose, rgb, depth, 0, "shoulder_optical")


def make_joint_state(rng: np.random.Generator) -> JointState:
    return JointState(0.0, list(JOINT_NAMES), rng.uniform(-2.0, 2.0, 7), rng.normal(0.0, 0.1, 7), rng.normal(0.0, 5.0, 7), 0.08, False, "streaming")


# -- configuration -------------------------------------------------------------------


def bus_configs(port: int) -> tuple[BusConfig, BusConfig]:
    """(subscriber, publisher): the subscriber listens on the port, the publisher connects to it."""
    endpoint = f"tcp/127.0.0.1:{port}"
    return (BusConfig(listen=[endpoint], connect=[], multicast_scouting=False), BusConfig(listen=[], connect=[endpoint], multicast_scouting=False))


def congestion(name: str) -> zenoh.CongestionControl:
    return {"drop": zenoh.CongestionControl.DROP, "block": zenoh.CongestionControl.BLOCK}[name]


# -- the publisher (child process) ------------------------------------------------------


@dataclasses.dataclass
class Job:
    """One publishing run: ``rate_hz`` 0 publishes as fast as possible."""

    mode: JobMode  # "paired-ours" / "paired-raw": both sides interleaved, the named one first
    seconds: float
    rate_hz: float  # of the frames in "mixed", whose joint states go at JOINT_RATE_HZ; of each side in "paired-*"
    seq0: int


@dataclasses.dataclass
class Sent:
    count: int
    first_send: float  # time.time()
    last_send: float
    slowest_put_ms: float
    joint_count: int = 0  # joint states sent alongside, in "mixed"
    other: Sent | None = None  # the second side of a "paired-*" job


def _matched(status: typing.Any) -> bool:
    """Whether a publisher's matching status says a subscriber is there (the stubs allow a bare bool)."""
    return status if isinstance(status, bool) else bool(status.matching)


class Publisher:
    """The child's side: both sessions, a frame template, and a paced send loop."""

    def __init__(self, robot: str, ours: BusConfig, raw: BusConfig, congestion_control: str) -> None:
        self.bus = Bus(ours, robot).open()
        self.raw = zenoh.open(zenoh_config(raw))
        if congestion_control == "drop":
            self.frame_pub = self.bus.publisher(FRAME_KEY)
        else:
            self.frame_pub = self.bus.session.declare_publisher(self.bus.key(FRAME_KEY), congestion_control=congestion(congestion_control))
        self.joint_pub = self.bus.publisher(JOINT_KEY)
        self.raw_pub = self.raw.declare_publisher(RAW_KEY, congestion_control=congestion(congestion_control))
        self.frame = make_frame(SEED)
        self.frame_bytes = len(encode(self.frame))
        self.raw_buffer = bytearray(np.random.default_rng(SEED).integers(0, 256, self.frame_bytes, dtype=np.uint8).tobytes())
        self.joint_state = make_joint_state(np.random.default_rng(SEED + 1))

    def wait_for_subscribers(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        pubs = (self.frame_pub, self.joint_pub, self.raw_pub)
        while time.monotonic() < deadline:
            if all(_matched(p.matching_status) for p in pubs):
                return True
            time.sleep(0.02)
        return False

    def send_one(self, mode: Mode, seq: int) -> None:
        if mode == "ours":
            self.frame.stamp, self.frame.seq = time.time(), seq
            self.frame_pub.put(encode(self.frame))
        elif mode == "raw":
            RAW_HEADER.pack_into(self.raw_buffer, 0, time.time(), seq)
            self.raw_pub.put(bytes(self.raw_buffer))
        else:
            self.joint_state.stamp = time.time()
            self.joint_pub.put(encode(self.joint_state))

    def run(self, job: Job) -> Sent:
        if job.mode == "mixed":
            return self.run_mixed(job)
        if job.mode in ("paired-ours", "paired-raw"):
            return self.run_paired(job)
        period = 1.0 / job.rate_hz if job.rate_hz > 0 else 0.0
        start = time.monotonic()
        first = time.time()
        count, slowest = 0, 0.0
        while True:
            due = start + count * period
            now = time.monotonic()
            if period == 0.0 and now - start >= job.seconds:
                break
            if period > 0.0:
                if count >= round(job.seconds * job.rate_hz):
                    break
                if due > now:
                    time.sleep(due - now)
            put_start = time.perf_counter()
            self.send_one(job.mode, job.seq0 + count)
            slowest = max(slowest, time.perf_counter() - put_start)
            count += 1
        return Sent(count, first, time.time(), slowest * 1000.0)

    def run_paired(self, job: Job) -> Sent:
        """Ours and raw frames alternately, each side at ``job.rate_hz`` and half a period after the other.

        Both sides then share every moment of the machine's load, so the ratio of
        their latencies compares like with like. Returns the first side's Sent with
        the second's in ``other``.
        """
        order: tuple[Mode, Mode] = ("ours", "raw") if job.mode == "paired-ours" else ("raw", "ours")
        half = 0.5 / job.rate_hz
        total = round(job.seconds * job.rate_hz)
        counts, slowest = [0, 0], [0.0, 0.0]
        first, last = [0.0, 0.0], [0.0, 0.0]
        start = time.monotonic()
        for i in range(2 * total):
            side = i % 2
            wait = start + i * half - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if counts[side] == 0:
                first[side] = time.time()
            put_start = time.perf_counter()
            self.send_one(order[side], job.seq0 + counts[side])
            slowest[side] = max(slowest[side], time.perf_counter() - put_start)
            last[side] = time.time()
            counts[side] += 1
        second = Sent(counts[1], first[1], last[1], slowest[1] * 1000.0)
        return Sent(counts[0], first[0], last[0], slowest[0] * 1000.0, other=second)

    def run_mixed(self, job: Job) -> Sent:
        """Frames at ``job.rate_hz`` and joint states at JOINT_RATE_HZ from one loop, as the driver sends them."""
        start = time.monotonic()
        first = time.time()
        frames, states, slowest = 0, 0, 0.0
        total_frames, total_states = round(job.seconds * job.rate_hz), round(job.seconds * JOINT_RATE_HZ)
        while frames < total_frames or states < total_states:
            frame_due = start + frames / job.rate_hz if frames < total_frames else float("inf")
            state_due = start + states / JOINT_RATE_HZ if states < total_states else float("inf")
            due = min(frame_due, state_due)
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if state_due <= frame_due:
                self.send_one("joint", 0)
                states += 1
            else:
                put_start = time.perf_counter()
                self.send_one("ours", job.seq0 + frames)
                slowest = max(slowest, time.perf_counter() - put_start)
                frames += 1
        return Sent(frames, first, time.time(), slowest * 1000.0, states)

    def close(self) -> None:
        self.bus.close()
        self.raw.close()


def publisher_main(conn: multiprocessing.connection.Connection, robot: str, ours: BusConfig, raw: BusConfig, congestion_control: str) -> None:
    """The child process: publish each job the parent sends until it sends None."""
    publisher = Publisher(robot, ours, raw, congestion_control)
    try:
        conn.send({"frame_bytes": publisher.frame_bytes, "matched": publisher.wait_for_subscribers(15.0)})
        while (job := conn.recv()) is not None:
            conn.send(publisher.run(job))
    finally:
        publisher.close()


# -- the subscriber (this process) -------------------------------------------------------


class Recorder:
    """(sequence number, latency in seconds, arrival time) of every message received, per mode."""

    def __init__(self) -> None:
        self.received: dict[Mode, list[tuple[int, float, float]]] = {"ours": [], "raw": [], "joint": []}
        self._lock = threading.Lock()

    def add(self, mode: Mode, seq: int, stamp: float) -> None:
        now = time.time()
        with self._lock:
            self.received[mode].append((seq, now - stamp, now))

    def count(self, mode: Mode) -> int:
        with self._lock:
            return len(self.received[mode])

    def since(self, mode: Mode, index: int) -> list[tuple[int, float, float]]:
        with self._lock:
            return self.received[mode][index:]


def subscribe(bus: Bus, raw: zenoh.Session, recorder: Recorder) -> list[typing.Any]:
    def on_frame(_key: str, frame: RGBDFrame) -> None:
        recorder.add("ours", frame.seq, frame.stamp)

    def on_joint(_key: str, state: JointState) -> None:
        recorder.add("joint", -1, state.stamp)  # JointState has no sequence number; losses are counted

    def on_raw(sample: zenoh.Sample) -> None:
        stamp, seq = RAW_HEADER.unpack_from(sample.payload.to_bytes())
        recorder.add("raw", seq, stamp)

    return [
        bus.subscribe_messages(FRAME_KEY, RGBDFrame, on_frame),
        bus.subscribe_messages(JOINT_KEY, JointState, on_joint),
        raw.declare_subscriber(RAW_KEY, on_raw),
    ]


@dataclasses.dataclass
class Round:
    mode: Mode
    sent: int
    latencies: list[float]
    lost: int
    elapsed: float  # first send to last reception, seconds
    slowest_put_ms: float


class Bench:
    """Drives the child through jobs and collects what arrived."""

    def __init__(self, conn: multiprocessing.connection.Connection, recorder: Recorder) -> None:
        self.conn = conn
        self.recorder = recorder
        self.seq = 0

    def run(self, mode: Mode, seconds: float, rate_hz: float) -> Round:
        start = self.recorder.count(mode)
        self.conn.send(Job(mode, seconds, rate_hz, self.seq))
        sent: Sent = self.conn.recv()
        return self._collect(mode, start, sent, sent.count)

    def run_paired(self, first: Mode, seconds: float, rate_hz: float) -> dict[Mode, Round]:
        """One round of ours and raw interleaved (``first`` leads); see :meth:`Publisher.run_paired`."""
        second: Mode = "raw" if first == "ours" else "ours"
        starts = {first: self.recorder.count(first), second: self.recorder.count(second)}
        self.conn.send(Job(typing.cast(JobMode, f"paired-{first}"), seconds, rate_hz, self.seq))
        sent: Sent = self.conn.recv()
        assert sent.other is not None
        seq0 = self.seq
        rounds = {
            first: self._collect(first, starts[first], sent, sent.count, seq0=seq0),
            second: self._collect(second, starts[second], sent.other, sent.other.count, seq0=seq0),
        }
        return rounds

    def run_mixed(self, seconds: float, rate_hz: float) -> tuple[Round, Round]:
        """(frames, joint states) published together; see :meth:`Publisher.run_mixed`."""
        starts = self.recorder.count("ours"), self.recorder.count("joint")
        self.conn.send(Job("mixed", seconds, rate_hz, self.seq))
        sent: Sent = self.conn.recv()
        joints = self._collect("joint", starts[1], sent, sent.joint_count)
        return self._collect("ours", starts[0], sent, sent.count), joints

    def _collect(self, mode: Mode, start: int, sent: Sent, count: int, seq0: int | None = None) -> Round:
        """What arrived of ``count`` messages sent from sequence number ``seq0`` (default: the next ones)."""
        if mode == "joint":
            expected = None
        elif seq0 is None:
            expected = set(range(self.seq, self.seq + count))
            self.seq += count
        else:  # a paired round: both sides numbered from seq0
            expected = set(range(seq0, seq0 + count))
            self.seq = max(self.seq, seq0 + count)
        self._drain(mode, start, count)
        received = self.recorder.since(mode, start)
        if expected is not None and not {r[0] for r in received} <= expected:
            raise RuntimeError(f"{mode}: received frames of another round (late or duplicated)")
        last = max((r[2] for r in received), default=sent.last_send)
        return Round(mode, count, [r[1] for r in received], count - len(received), last - sent.first_send, sent.slowest_put_ms)

    def _drain(self, mode: Mode, seq0: int, count: int) -> None:
        deadline = time.monotonic() + DRAIN_SECONDS
        seen, quiet_since = -1, time.monotonic()
        while time.monotonic() < deadline:
            n = len(self.recorder.since(mode, seq0))
            if n >= count:
                return
            if n != seen:
                seen, quiet_since = n, time.monotonic()
            elif time.monotonic() - quiet_since > QUIET_SECONDS:
                return
            time.sleep(0.02)


# -- statistics ---------------------------------------------------------------------------


def percentile_ms(values: typing.Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q) * 1000.0) if values else float("nan")


def summarise(rounds: list[Round]) -> dict[str, float]:
    latencies = [v for r in rounds for v in r.latencies]
    received = sum(len(r.latencies) for r in rounds)
    return {
        "p50_ms": percentile_ms(latencies, 50),
        "p99_ms": percentile_ms(latencies, 99),
        "lost": sum(r.lost for r in rounds),
        "sent": sum(r.sent for r in rounds),
        "fps": received / sum(r.elapsed for r in rounds) if rounds else 0.0,
        "slowest_put_ms": max((r.slowest_put_ms for r in rounds), default=0.0),
    }


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3, help="alternating rounds of ours and raw (default 3)")
    p.add_argument("--seconds", type=float, default=3.0, help="seconds of 30 Hz publishing per side per round (default 3)")
    p.add_argument("--max-seconds", type=float, default=3.0, help="seconds of as-fast-as-possible publishing per side (default 3)")
    p.add_argument("--joint-seconds", type=float, default=3.0, help="seconds of 200 Hz joint states (default 3)")
    p.add_argument(
        "--congestion",
        choices=("drop", "block"),
        default="drop",
        help="congestion control of the frame publishers: drop (zenoh's default, what Bus.publisher uses) or block",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    robot = f"bench-{uuid.uuid4().hex[:8]}"
    ours_sub, ours_pub = bus_configs(free_port())
    raw_sub, raw_pub = bus_configs(free_port())
    recorder = Recorder()
    bus = Bus(ours_sub, robot).open()
    raw = zenoh.open(zenoh_config(raw_sub))
    subscribers = subscribe(bus, raw, recorder)
    context = multiprocessing.get_context("spawn")
    conn, child_conn = context.Pipe()
    child = context.Process(target=publisher_main, args=(child_conn, robot, ours_pub, raw_pub, args.congestion), name="bus-frames-publisher", daemon=True)
    child.start()
    child_conn.close()
    try:
        hello = conn.recv()
        if not hello["matched"]:
            raise SystemExit("bus_frames: the publisher never saw the subscribers")
        frame_bytes = int(hello["frame_bytes"])
        log(f"frame of {frame_bytes} bytes; congestion control {args.congestion}; warming up")
        bench = Bench(conn, recorder)
        bench.run_paired("ours", 1.0, FRAME_RATE_HZ)
        paced: dict[Mode, list[Round]] = {"ours": [], "raw": []}
        for index in range(args.rounds):
            first: Mode = "ours" if index % 2 == 0 else "raw"
            rounds = bench.run_paired(first, args.seconds, FRAME_RATE_HZ)
            for mode in SIDES:
                r = rounds[mode]
                paced[mode].append(r)
                log(
                    f"round {index + 1} {mode}: {len(r.latencies)}/{r.sent} frames, p50 {percentile_ms(r.latencies, 50):.2f} ms, "
                    f"p99 {percentile_ms(r.latencies, 99):.2f} ms, slowest put {r.slowest_put_ms:.1f} ms"
                )
        burst: dict[Mode, Round] = {}
        for mode in SIDES:
            burst[mode] = bench.run(mode, args.max_seconds, 0.0)
            b = burst[mode]
            log(f"max {mode}: {len(b.latencies)}/{b.sent} frames in {b.elapsed:.2f} s ({len(b.latencies) / b.elapsed:.1f} received/s)")
        joint = bench.run("joint", args.joint_seconds, JOINT_RATE_HZ)
        log(f"joint states: {len(joint.latencies)}/{joint.sent}, p50 {percentile_ms(joint.latencies, 50):.3f} ms")
        mixed_frames, mixed_joint = bench.run_mixed(args.joint_seconds, FRAME_RATE_HZ)
        log(
            f"joint states with 30 Hz frames: {len(mixed_joint.latencies)}/{mixed_joint.sent}, "
            f"p50 {percentile_ms(mixed_joint.latencies, 50):.3f} ms, p99 {percentile_ms(mixed_joint.latencies, 99):.3f} ms; "
            f"frames {len(mixed_frames.latencies)}/{mixed_frames.sent}"
        )
        conn.send(None)
        child.join(10)
    finally:
        if child.is_alive():
            child.terminate()
        for sub in subscribers[2:]:
            sub.undeclare()
        bus.close()
        raw.close()

    ours, base = summarise(paced["ours"]), summarise(paced["raw"])
    result = {
        "ratio_p50": round(ours["p50_ms"] / base["p50_ms"], 3),
        "p50_ms": round(ours["p50_ms"], 3),
        "p99_ms": round(ours["p99_ms"], 3),
        "fps": round(ours["fps"], 2),
        "lost": ours["lost"],
        "raw_p50_ms": round(base["p50_ms"], 3),
        "raw_p99_ms": round(base["p99_ms"], 3),
        "raw_fps": round(base["fps"], 2),
        "raw_lost": base["lost"],
        "frames_sent": ours["sent"],
        "frame_bytes": frame_bytes,
        "max_fps": round(len(burst["ours"].latencies) / burst["ours"].elapsed, 2),
        "max_sent_per_s": round(burst["ours"].sent / burst["ours"].elapsed, 2),
        "max_lost": burst["ours"].lost,
        "raw_max_fps": round(len(burst["raw"].latencies) / burst["raw"].elapsed, 2),
        "raw_max_lost": burst["raw"].lost,
        "joint_state_p50_ms": round(percentile_ms(joint.latencies, 50), 4),
        "joint_state_p99_ms": round(percentile_ms(joint.latencies, 99), 4),
        "joint_state_hz": round(len(joint.latencies) / joint.elapsed, 1),
        "joint_state_lost": joint.lost,
        "joint_state_with_frames_p50_ms": round(percentile_ms(mixed_joint.latencies, 50), 4),
        "joint_state_with_frames_p99_ms": round(percentile_ms(mixed_joint.latencies, 99), 4),
        "joint_state_with_frames_lost": mixed_joint.lost,
        "frames_with_joint_states_lost": mixed_frames.lost,
        "slowest_put_ms": round(max(ours["slowest_put_ms"], base["slowest_put_ms"]), 2),
        "congestion_control": args.congestion,
        "rounds": args.rounds,
        "seconds_per_round": args.seconds,
    }
    result["targets_met"] = bool(result["ratio_p50"] <= RATIO_TARGET and result["fps"] >= FPS_TARGET * 0.98 and result["lost"] == 0)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
