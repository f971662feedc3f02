"""What the secure bus costs: mutual TLS + user/password + access control against plain loopback tcp.

In one run, in this process, two pairs of real zenoh sessions through
:class:`~groundling.bus.session.Bus`:

* **plain**: the embedded default's kind of link, ``tcp/127.0.0.1:<free port>``
  (the arm listens, the learner connects, multicast scouting off);
* **secure**: the configs ``groundling security init`` writes (into a temporary
  folder, on free loopback ports): ``tls/`` with mutual certificates,
  user/password and the role ACL, the arm publishing as the arm and the
  learner subscribing as the learner.

For each, ``--frames`` round trips of a 640x480 RGB-D frame's worth of bytes
(uint8 RGB + float32 depth, 2,150,400 bytes with the send time in front) on
``sensor/camera/shoulder/rgbd``, one at a time (send, wait until received),
after a warm-up, in alternating rounds so machine drift lands on both alike;
then the same for a joint-state-sized message (256 bytes) on
``sensor/joint_state``. Latency is receive time minus send time. ``connect_s``
is the time from opening the learner's session to its first delivered message
(the TLS and password handshake included).

Prints one JSON object as its last line: ``frame_p50_ms`` / ``frame_p50_ms_secure``,
``ratio_p50`` (secure over plain, frames), ``fps_secure`` (1 / mean secure frame
round trip), ``small_p50_ms`` / ``small_p50_ms_secure``, ``connect_s`` /
``connect_s_secure``.
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import struct
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

from groundling.bus.session import Bus
from groundling.config import BusConfig, load_config
from groundling.security import profiles

FRAME_BYTES = 640 * 480 * 3 + 640 * 480 * 4
SMALL_BYTES = 256


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Pair:
    """An arm-side publisher bus and a learner-side subscriber bus, and round trips between them."""

    def __init__(self, arm: BusConfig, learner: BusConfig, robot: str) -> None:
        self.arm = Bus(arm, robot).open()
        self.received = threading.Event()
        self.latencies: list[float] = []
        started = time.perf_counter()
        self.learner = Bus(learner, robot).open()
        self.learner.subscribe("sensor/**", self._on_sample)
        while not self._round_trip(SMALL_BYTES, "sensor/joint_state", timeout=0.02):
            if time.perf_counter() - started > 20:
                raise SystemExit("the two sessions never connected")
        self.connect_s = time.perf_counter() - started
        self.latencies.clear()

    def _on_sample(self, _key: str, payload: bytes) -> None:
        (sent,) = struct.unpack_from("<d", payload)
        self.latencies.append(time.time() - sent)
        self.received.set()

    def _round_trip(self, size: int, suffix: str, timeout: float = 5.0) -> bool:
        self.received.clear()
        self.arm.put(suffix, struct.pack("<d", time.time()) + bytes(size - 8))
        return self.received.wait(timeout)

    def run(self, size: int, suffix: str, count: int) -> list[float]:
        self.latencies.clear()
        for _ in range(count):
            if not self._round_trip(size, suffix):
                raise SystemExit(f"a {size}-byte message on {suffix} was not delivered within 5 s")
        return list(self.latencies)

    def close(self) -> None:
        self.learner.close()
        self.arm.close()


def _plain() -> tuple[BusConfig, BusConfig]:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    return BusConfig(listen=[endpoint], multicast_scouting=False), BusConfig(listen=[], connect=[endpoint], multicast_scouting=False)


def _secure(folder: Path, robot: str) -> tuple[BusConfig, BusConfig]:
    profiles.write(profiles.Deployment(robot=robot, arm_port=_free_port(), learner_port=_free_port()), folder)
    arm = load_config(folder / "arm.yaml").bus
    learner = load_config(folder / "learner.yaml").bus
    return arm, BusConfig(**{**vars(learner), "listen": []})


def _ms(values: list[float]) -> float:
    return round(statistics.median(values) * 1000, 3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="frame round trips per round (default 60)")
    parser.add_argument("--small", type=int, default=300, help="small-message round trips per round (default 300)")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds (default 2)")
    args = parser.parse_args(argv)
    robot = f"bench-{uuid.uuid4().hex[:8]}"
    with tempfile.TemporaryDirectory(prefix="groundling-secure-bench-") as tmp:
        pairs = {"plain": Pair(*_plain(), robot), "secure": Pair(*_secure(Path(tmp) / "site", robot), robot)}
        try:
            frames: dict[str, list[float]] = {name: [] for name in pairs}
            small: dict[str, list[float]] = {name: [] for name in pairs}
            for pair in pairs.values():  # warm-up, not recorded
                pair.run(FRAME_BYTES, "sensor/camera/shoulder/rgbd", 5)
            for index in range(args.rounds):
                order = list(pairs) if index % 2 == 0 else list(reversed(pairs))
                for name in order:
                    frames[name] += pairs[name].run(FRAME_BYTES, "sensor/camera/shoulder/rgbd", args.frames)
                    small[name] += pairs[name].run(SMALL_BYTES, "sensor/joint_state", args.small)
                print(f"round {index + 1}: frames p50 plain {_ms(frames['plain'])} ms, secure {_ms(frames['secure'])} ms", file=sys.stderr, flush=True)
            result = {
                "frame_p50_ms": _ms(frames["plain"]),
                "frame_p50_ms_secure": _ms(frames["secure"]),
                "ratio_p50": round(statistics.median(frames["secure"]) / statistics.median(frames["plain"]), 3),
                "fps_secure": round(1.0 / statistics.mean(frames["secure"]), 1),
                "small_p50_ms": _ms(small["plain"]),
                "small_p50_ms_secure": _ms(small["secure"]),
                "connect_s": round(pairs["plain"].connect_s, 3),
                "connect_s_secure": round(pairs["secure"].connect_s, 3),
                "frames": len(frames["plain"]),
                "small": len(small["plain"]),
            }
        finally:
            for pair in pairs.values():
                pair.close()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
