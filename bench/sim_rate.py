"""The simulated arm's headless real-time factor, against a bare pybullet loop on the same scene.

What is measured, in one run:

* **the driver**: ``groundling arm --config FILE`` in a subprocess, headless
  and not paced to the wall clock (``realtime: false``), on an explicit
  ``tcp/127.0.0.1:<free port>`` endpoint with multicast scouting off and a
  unique robot name, with this process as its learner: a
  :class:`~groundling.robot.client.Arm` (which subscribes to
  joint states and to every camera's frames, decoding both, as a learner
  does). After the first joint state and one second of warm-up, the driver's
  :class:`~groundling.plugins.actuators.simarm.driver.ArmStatus` is queried on
  ``arm/status`` twice, ``--seconds`` apart; from the deltas of its own
  counters and clocks come ``real_time_factor`` (simulated seconds per wall
  second), ``steps_per_s``, ``joint_state_hz`` and ``shoulder_fps`` (frames
  the driver published per wall second); ``render_seconds`` is the render
  time of the last frame. Between the two queries the arrival time of every
  joint state at this process is recorded; ``joint_state_interval_p50_ms`` /
  ``_p99_ms`` are the inter-arrival times. (Joint states are stamped with
  simulation time, so their end-to-end latency cannot be read off them
  here; ``bench/bus_frames.py`` measures the bus latency of the same
  messages with wall-clock stamps.)
* the same with the shoulder camera off (``shoulder: {rate_hz: 0}``, so
  nothing is rendered): ``real_time_factor_no_render`` and its companions
  with the ``_no_render`` suffix.
* **the baseline**: this process builds the same scene with
  ``scene.connect``, ``scene.build_static`` and ``scene.build_robot``, puts
  the Panda at the driver's home pose under the same position motors, and
  calls ``stepSimulation`` at the driver's physics rate for ``--bare-seconds`` of
  wall time with no bus, no controller and no cameras, once before the
  driver runs and once after (their mean is the baseline, so drift lands on
  both sides). ``rtf_ratio_vs_bare`` = driver RTF (camera on) / bare RTF,
  ``rtf_ratio_vs_bare_no_render`` the same with the camera off.

Everything is deterministic: the driver's sensor-noise seed is fixed and the
scene has no random content. Run from the repository root as ``python
bench/sim_rate.py``. Progress goes to stderr; the last line of stdout is one
JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import typing
import uuid
from pathlib import Path

import numpy as np
import pybullet

from groundling.bus.codec import decode
from groundling.bus.session import Bus
from groundling.config import BusConfig
from groundling.plugins.actuators.simarm import scene
from groundling.plugins.actuators.simarm.driver import ARM_JOINTS, HOME, STATUS_KEY, ArmStatus
from groundling.plugins.actuators.simarm.settings import ArmSettings
from groundling.robot.client import Arm

REPO = Path(__file__).resolve().parent.parent
SEED = 7
WARMUP_SECONDS = 1.0
START_TIMEOUT = 60.0


def log(message: str) -> None:
    print(f"sim_rate: {message}", file=sys.stderr, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# -- the baseline ---------------------------------------------------------------------


def bare_rtf(seconds: float, physics_hz: float) -> float:
    """Simulated seconds per wall second of plain ``stepSimulation`` on the driver's scene."""
    client = scene.connect()
    try:
        pybullet.setTimeStep(1.0 / physics_hz, physicsClientId=client)
        scene.build_static(client)
        robot = scene.build_robot(client)
        names = {pybullet.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j for j in range(pybullet.getNumJoints(robot, physicsClientId=client))}
        arm = [names[n] for n in ARM_JOINTS]
        forces = [pybullet.getJointInfo(robot, j, physicsClientId=client)[10] for j in arm]
        for j, q in zip(arm, HOME):
            pybullet.resetJointState(robot, j, q, physicsClientId=client)
        pybullet.setJointMotorControlArray(
            robot, arm, pybullet.POSITION_CONTROL, targetPositions=HOME.tolist(), forces=forces, positionGains=[0.3] * len(arm), physicsClientId=client
        )
        steps, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            for _ in range(100):
                pybullet.stepSimulation(physicsClientId=client)
            steps += 100
        return steps / physics_hz / elapsed
    finally:
        pybullet.disconnect(physicsClientId=client)


# -- the driver --------------------------------------------------------------------------


def write_config(folder: Path, robot: str, endpoint: str, shoulder_hz: float | None) -> Path:
    """A driver config; ``shoulder_hz`` None keeps the shoulder camera's default rate."""
    simarm: dict[str, typing.Any] = {"realtime": False, "gui": False, "seed": SEED}
    if shoulder_hz is not None:
        simarm["shoulder"] = {"rate_hz": shoulder_hz}
    config = {"robot": robot, "bus": {"mode": "peer", "listen": [endpoint], "connect": [], "multicast_scouting": False}, "plugins": {"simarm": simarm}}
    path = folder / f"arm-{robot}.yaml"
    path.write_text(json.dumps(config), encoding="utf-8")
    return path


class Arrivals:
    """Wall-clock arrival times (time.monotonic) of joint states, while recording."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.recording = False
        self._lock = threading.Lock()

    def on_state(self, _key: str, _payload: bytes) -> None:
        now = time.monotonic()
        if self.recording:
            with self._lock:
                self.times.append(now)

    def intervals_ms(self) -> np.ndarray:
        with self._lock:
            return np.diff(np.asarray(self.times)) * 1000.0


@dataclasses.dataclass
class DriverRun:
    first: ArmStatus
    second: ArmStatus
    intervals_ms: np.ndarray
    frames_received: int
    startup_seconds: float

    def rate(self, attribute: str) -> float:
        wall = self.second.wall_time - self.first.wall_time
        return (getattr(self.second, attribute) - getattr(self.first, attribute)) / wall

    def shoulder_fps(self) -> float:
        wall = self.second.wall_time - self.first.wall_time
        return (self.second.frames.get("shoulder", 0) - self.first.frames.get("shoulder", 0)) / wall

    def summary(self, suffix: str = "") -> dict[str, float]:
        intervals = self.intervals_ms
        values = {
            "real_time_factor": self.rate("sim_time"),
            "steps_per_s": self.rate("steps"),
            "joint_state_hz": self.rate("joint_states"),
            "shoulder_fps": self.shoulder_fps(),
            "shoulder_fps_received": self.frames_received / (self.second.wall_time - self.first.wall_time),
            "render_seconds": self.second.render_seconds,
            "joint_state_interval_p50_ms": float(np.percentile(intervals, 50)) if len(intervals) else float("nan"),
            "joint_state_interval_p99_ms": float(np.percentile(intervals, 99)) if len(intervals) else float("nan"),
            "joint_state_interval_max_ms": float(intervals.max()) if len(intervals) else float("nan"),
            "driver_startup_seconds": self.startup_seconds,
        }
        return {f"{k}{suffix}": round(v, 4) for k, v in values.items()}


def query_status(bus: Bus) -> ArmStatus:
    replies = bus.query(STATUS_KEY, timeout=5, wait_for_answer=5)
    if not replies:
        raise RuntimeError("the driver did not answer on arm/status")
    return decode(replies[0][1], ArmStatus)


def run_driver(folder: Path, seconds: float, shoulder_hz: float | None) -> DriverRun:
    """Start ``groundling arm``, learn from it for ``seconds`` through an Arm client, stop it."""
    robot = f"simrate-{uuid.uuid4().hex[:8]}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = write_config(folder, robot, endpoint, shoulder_hz)
    errors = (folder / f"{robot}.stderr").open("w+", encoding="utf-8")
    started = time.monotonic()
    process = subprocess.Popen(
        [sys.executable, "-m", "groundling.cli.main", "arm", "--config", str(config)], stdout=subprocess.DEVNULL, stderr=errors, cwd=REPO, env=dict(os.environ)
    )
    bus = Bus(BusConfig(listen=[], connect=[endpoint], multicast_scouting=False), robot).open()
    arrivals = Arrivals()
    frames: list[int] = [0]
    try:
        arm = Arm(bus)
        bus.subscribe("sensor/joint_state", arrivals.on_state)
        bus.subscribe("sensor/camera/shoulder/rgbd", lambda _k, _p: frames.__setitem__(0, frames[0] + 1))
        try:
            arm.state(timeout=START_TIMEOUT)
            startup = time.monotonic() - started
            log(f"driver up after {startup:.1f} s (shoulder {'default rate' if shoulder_hz is None else f'{shoulder_hz:g} Hz'})")
            time.sleep(WARMUP_SECONDS)
            first = query_status(bus)
            frames_before = frames[0]
            arrivals.recording = True
            time.sleep(seconds)
            arrivals.recording = False
            second = query_status(bus)
            received = frames[0] - frames_before
        finally:
            arm.close()
    finally:
        bus.close()
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        errors.seek(0)
        tail = errors.read()[-2000:]
        errors.close()
    if process.returncode != 0:
        log(f"the driver exited with {process.returncode}:\n{tail}")
    if second.dropped:
        log(f"the driver dropped messages: {second.dropped}")
    return DriverRun(first, second, arrivals.intervals_ms(), received, startup)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0, help="wall seconds between the two status samples of each driver run (default 5)")
    p.add_argument("--bare-seconds", type=float, default=3.0, help="wall seconds of each of the two bare loops (default 3)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    physics_hz = ArmSettings().physics_hz
    bare_before = bare_rtf(args.bare_seconds, physics_hz)
    log(f"bare pybullet loop: real-time factor {bare_before:.1f}")
    with tempfile.TemporaryDirectory(prefix="sim-rate-") as tmp:
        folder = Path(tmp)
        rendering = run_driver(folder, args.seconds, None)
        r = rendering.summary()
        log(
            f"driver, shoulder camera on: RTF {r['real_time_factor']:.2f}, {r['shoulder_fps']:.1f} frames/s, "
            f"render {r['render_seconds'] * 1000:.0f} ms, joint states {r['joint_state_hz']:.0f} Hz"
        )
        quiet = run_driver(folder, args.seconds, 0.0)
        q = quiet.summary("_no_render")
        log(f"driver, no rendering: RTF {q['real_time_factor_no_render']:.2f}, joint states {q['joint_state_hz_no_render']:.0f} Hz")
    bare_after = bare_rtf(args.bare_seconds, physics_hz)
    log(f"bare pybullet loop again: real-time factor {bare_after:.1f}")
    bare = (bare_before + bare_after) / 2
    result: dict[str, typing.Any] = {
        **r,
        **{k: v for k, v in q.items() if not k.startswith(("shoulder_fps", "render_seconds"))},
        "bare_real_time_factor": round(bare, 3),
        "bare_real_time_factor_before": round(bare_before, 3),
        "bare_real_time_factor_after": round(bare_after, 3),
        "rtf_ratio_vs_bare": round(r["real_time_factor"] / bare, 4),
        "rtf_ratio_vs_bare_no_render": round(q["real_time_factor_no_render"] / bare, 4),
        "physics_hz": physics_hz,
        "seconds": args.seconds,
        "cpus": os.cpu_count(),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
