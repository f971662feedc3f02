"""Soak: the arm driver and the daemon running for minutes, tasks submitted back to back, frames flowing.

What runs, all on this machine over explicit loopback endpoints (multicast
scouting off, a robot name of its own, so nothing else on the machine hears it):

* ``groundling arm --realtime`` (a subprocess) with the shoulder camera at
  ``--frame-hz`` (default 5 Hz, the rate docs/arm.md promises for 640x480
  frames on the CPU renderer);
* ``groundling daemon`` (a subprocess) connected to it, with a trees folder
  holding ``soak_moves``: two joint moves of the real arm behaviours and a
  ``say``;
* this process: a bus session that submits ``soak_moves`` again as soon as the
  previous task ends (``groundling.taskclient.submit``, as ``groundling task
  submit --wait`` does) and counts every shoulder frame it receives.

Measured:

* ``memory_growth``: resident memory of the driver (with its renderer child) and
  of the daemon, read from ``/proc`` every ``--sample-s`` seconds; growth is the
  mean of the last quarter of the samples over the mean of the first quarter
  after ``--warmup-s``, minus 1, for each process (``memory_mb`` has the
  figures). A leak grows steadily; a warm-up allocation does not count.
* ``lost_frames``: frames the driver says it sent (its ``arm/status`` query,
  read at the start and end of the counting window) minus the frames received
  in that window, after a drain; also ``seq_gaps``, frames missing from the
  received sequence numbers.
* ``tasks``, ``failed_tasks`` (with the first few reasons), ``joint_states``
  (the driver's count, as a check that the stream never stopped).

Usage: ``python bench/soak.py --minutes 30`` (the figure docs/security.md
quotes); ``--minutes 1`` for a quick look. Progress goes to stderr; the last
line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import itertools
import json
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

from groundling.bus.codec import decode
from groundling.bus.messages import TaskRequest
from groundling.bus.sensors import RGBDFrame
from groundling.bus.session import Bus
from groundling.config import BusConfig
from groundling.plugins.actuators.simarm.driver import STATUS_KEY, ArmStatus  # the driver's health query (bench only)
from groundling.taskclient import NoDaemon, submit

REST = [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
SOAK_TREE = {
    "name": "soak_moves",
    "description": "one soak task: out and back with the real arm behaviours",
    "root": {
        "sequence": [
            {"do": "arm.move_to", "with": {"joints": [0.6, *REST[1:]], "speed": 0.5, "timeout": 30}},
            {"do": "arm.move_to", "with": {"joints": REST, "speed": 0.5, "timeout": 30}},
            {"say": "soak task done"},
        ]
    },
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rss_mb(pid: int) -> float:
    """Resident memory of a process and its children (the driver's renderer), in MB."""
    total = 0.0
    pids = [pid]
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        pids += [int(c) for c in children]
    except OSError:
        pass
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024.0
        except OSError:
            continue
    return total


def _growth(samples: list[float]) -> float:
    if len(samples) < 4:
        return float("nan")
    quarter = max(1, len(samples) // 4)
    first = sum(samples[:quarter]) / quarter
    last = sum(samples[-quarter:]) / quarter
    return last / first - 1.0


def _status(bus: Bus) -> ArmStatus:
    for _key, payload in bus.query(STATUS_KEY, timeout=5.0, wait_for_answer=20.0):
        return decode(payload, ArmStatus)
    raise RuntimeError("the arm driver did not answer its status query")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--frame-hz", type=float, default=5.0)
    parser.add_argument("--warmup-s", type=float, default=30.0)
    parser.add_argument("--sample-s", type=float, default=10.0)
    args = parser.parse_args()
    if args.minutes <= 0 or args.frame_hz <= 0:
        parser.error("--minutes and --frame-hz must be > 0")

    robot = f"soak-{uuid.uuid4().hex[:8]}"
    arm_endpoint = f"tcp/127.0.0.1:{_free_port()}"
    daemon_endpoint = f"tcp/127.0.0.1:{_free_port()}"
    folder = Path(tempfile.mkdtemp(prefix="groundling-soak-"))
    (folder / "trees").mkdir()
    (folder / "trees" / "soak_moves.yaml").write_text(json.dumps(SOAK_TREE))
    (folder / "arm.yaml").write_text(
        json.dumps(
            {
                "robot": robot,
                "bus": {"listen": [arm_endpoint], "multicast_scouting": False},
                "plugins": {"simarm": {"realtime": True, "shoulder": {"rate_hz": args.frame_hz}}},
            }
        )
    )
    (folder / "learner.yaml").write_text(
        json.dumps(
            {
                "robot": robot,
                "trees_path": [str(folder / "trees")],
                "bus": {"listen": [daemon_endpoint], "connect": [arm_endpoint], "multicast_scouting": False},
            }
        )
    )
    cli = [sys.executable, "-m", "groundling.cli.main"]
    logs = {name: (folder / f"{name}.log").open("wb") for name in ("arm", "daemon")}
    arm = subprocess.Popen([*cli, "arm", "--config", str(folder / "arm.yaml"), "--quiet"], stdout=logs["arm"], stderr=subprocess.STDOUT)
    daemon = subprocess.Popen([*cli, "daemon", "--config", str(folder / "learner.yaml"), "--quiet"], stdout=logs["daemon"], stderr=subprocess.STDOUT)
    frame_seqs: list[int] = []  # every shoulder frame's sequence number, in arrival order
    lock = threading.Lock()

    def on_frame(_key: str, payload: bytes) -> None:
        frame = decode(payload, RGBDFrame)
        with lock:
            frame_seqs.append(frame.seq)

    tasks = failed = 0
    reasons: list[str] = []
    memory: dict[str, list[float]] = {"arm": [], "daemon": []}
    bus = Bus(BusConfig(listen=[], connect=[arm_endpoint, daemon_endpoint], multicast_scouting=False), robot).open()
    try:
        bus.subscribe("sensor/camera/shoulder/rgbd", on_frame)
        start_status = _status(bus)  # also waits for the driver to come up
        with lock:
            frame_seqs.clear()
        started = time.monotonic()
        end = started + args.minutes * 60.0
        next_sample = started + args.warmup_s
        stop = threading.Event()

        def sampler() -> None:
            nonlocal next_sample
            while not stop.wait(0.5):
                if time.monotonic() >= next_sample:
                    next_sample += args.sample_s
                    memory["arm"].append(_rss_mb(arm.pid))
                    memory["daemon"].append(_rss_mb(daemon.pid))

        threading.Thread(target=sampler, daemon=True).start()
        while time.monotonic() < end:
            if arm.poll() is not None or daemon.poll() is not None:
                reasons.append(f"a process exited: arm {arm.poll()}, daemon {daemon.poll()}")
                failed += 1
                break
            try:
                event = submit(bus, TaskRequest(tree="soak_moves"), wait=True, connect_timeout=20, timeout=120)
            except (NoDaemon, TimeoutError) as exc:
                event = None
                reason = str(exc)
            tasks += 1
            if event is None or event.state != "succeeded":
                failed += 1
                if len(reasons) < 5:
                    reasons.append(reason if event is None else f"{event.state}: {event.reason}")
            elapsed = time.monotonic() - started
            print(
                f"soak: {elapsed / 60:5.1f} min, {tasks} tasks ({failed} failed), {len(frame_seqs)} frames, "
                f"arm {memory['arm'][-1] if memory['arm'] else 0:.0f} MB, daemon {memory['daemon'][-1] if memory['daemon'] else 0:.0f} MB",
                file=sys.stderr,
                flush=True,
            )
        stop.set()
        end_status = _status(bus)
        time.sleep(1.0)  # drain frames in flight
        with lock:
            received, seqs = len(frame_seqs), sorted(frame_seqs)
    finally:
        bus.close()
        for process in (daemon, arm):
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in (daemon, arm):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        for log in logs.values():
            log.close()
    sent = end_status.frames["shoulder"] - start_status.frames["shoulder"]
    gaps = sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b - a > 1)
    result = {
        "minutes": args.minutes,
        "frame_hz": args.frame_hz,
        "tasks": tasks,
        "failed_tasks": failed,
        "failure_reasons": reasons,
        "frames_sent": sent,
        "frames_received": received,
        "lost_frames": max(0, sent - received),
        "seq_gaps": gaps,
        "joint_states": end_status.joint_states - start_status.joint_states,
        "memory_mb": {name: [round(v, 1) for v in (samples[0], samples[-1])] if samples else [] for name, samples in memory.items()},
        "memory_growth": {name: round(_growth(samples), 4) for name, samples in memory.items()},
        "exit_codes": {"arm": arm.returncode, "daemon": daemon.returncode},
        "logs": str(folder),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
