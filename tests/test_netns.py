"""Arm and learner in two network namespaces joined by a veth pair, talking over zenoh TCP only.

This is the two-machine set-up (the driver on the robot, the learner elsewhere)
in miniature: each process has its own network stack, so they share no
loopback, no multicast and no shared memory path; the only way between them is
the explicit ``tcp/`` endpoint across the veth. Needs root and iproute2; it
skips with the reason where the machine does not allow it.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import typing
import uuid
from pathlib import Path

import pytest
from conftest import REPO

pytestmark = pytest.mark.slow

PORT = 7447


class Namespaces(typing.NamedTuple):
    arm: str  # namespace names
    learner: str
    arm_dev: str  # the veth end inside each namespace
    learner_dev: str
    arm_ip: str
    learner_ip: str

    @property
    def endpoint(self) -> str:
        return f"tcp/{self.arm_ip}:{PORT}"


class Driver(typing.NamedTuple):
    process: subprocess.Popen[bytes]
    robot: str
    log: Path


def _ip(*args: str, timeout: float = 10) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=timeout)


def _first_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[0] if lines else "(no message)"


def in_namespace(namespace: str, *command: str) -> list[str]:
    return ["ip", "netns", "exec", namespace, *command]


@pytest.fixture(scope="module")
def netns() -> typing.Iterator[Namespaces]:
    """Two fresh namespaces, a veth pair between them on a random 10.231.X.0/30, links and loopbacks up."""
    if sys.platform != "linux":
        pytest.skip("network namespaces are Linux only")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (run the tests as root to include this one)")
    if shutil.which("ip") is None:
        pytest.skip("the 'ip' command (iproute2) is not installed")
    tag = uuid.uuid4().hex[:6]
    subnet = random.randint(0, 255)
    ns = Namespaces(
        arm=f"gl-arm-{tag}",
        learner=f"gl-learn-{tag}",
        arm_dev=f"glA{tag}",
        learner_dev=f"glL{tag}",
        arm_ip=f"10.231.{subnet}.1",
        learner_ip=f"10.231.{subnet}.2",
    )
    steps = [
        ("netns", "add", ns.arm),
        ("netns", "add", ns.learner),
        ("link", "add", ns.arm_dev, "type", "veth", "peer", "name", ns.learner_dev),
        ("link", "set", ns.arm_dev, "netns", ns.arm),
        ("link", "set", ns.learner_dev, "netns", ns.learner),
        ("-n", ns.arm, "addr", "add", f"{ns.arm_ip}/30", "dev", ns.arm_dev),
        ("-n", ns.learner, "addr", "add", f"{ns.learner_ip}/30", "dev", ns.learner_dev),
        ("-n", ns.arm, "link", "set", ns.arm_dev, "up"),
        ("-n", ns.learner, "link", "set", ns.learner_dev, "up"),
        ("-n", ns.arm, "link", "set", "lo", "up"),
        ("-n", ns.learner, "link", "set", "lo", "up"),
        ("netns", "exec", ns.arm, "true"),  # exec needs more than add (it remounts /sys)
        ("netns", "exec", ns.learner, "true"),
    ]
    try:
        for step in steps:
            try:
                result = _ip(*step)
            except (OSError, subprocess.TimeoutExpired) as exc:
                pytest.skip(f"network namespaces not permitted here: 'ip {' '.join(step)}': {exc}")
            if result.returncode != 0:
                pytest.skip(f"network namespaces not permitted here: 'ip {' '.join(step)}': {_first_line(result.stderr)}")
        yield ns
    finally:
        # Deleting a namespace destroys the veth end in it, and with it the pair;
        # the link delete covers a pair that never left the root namespace.
        for name in (ns.arm, ns.learner):
            _ip("netns", "delete", name)
        _ip("link", "delete", ns.arm_dev)


@pytest.fixture(scope="module")
def driver(netns: Namespaces, tmp_path_factory: pytest.TempPathFactory) -> typing.Iterator[Driver]:
    """`groundling arm` inside the arm namespace, listening only on its veth address."""
    folder = tmp_path_factory.mktemp("netns-arm")
    robot = f"netns-{uuid.uuid4().hex[:8]}"
    config = {
        "robot": robot,
        "bus": {
            "listen": [netns.endpoint],
            "connect": [],
            "multicast_scouting": False,
            "insecure": True,
        },  # plain tcp on a private veth between namespaces (docs/security.md)
        "plugins": {"simarm": {"shoulder": {"rate_hz": 0}, "seed": 3, "realtime": True}},
    }
    (folder / "arm.yaml").write_text(json.dumps(config))  # JSON is YAML
    log = folder / "arm.log"
    with log.open("wb") as sink:  # a file, not a pipe nobody reads, so the driver can never block on its log
        process = subprocess.Popen(
            in_namespace(netns.arm, sys.executable, "-m", "groundling.cli.main", "arm", "--config", str(folder / "arm.yaml")),
            stdout=sink,
            stderr=subprocess.STDOUT,
            cwd=REPO,
            env=dict(os.environ),
        )
    try:
        yield Driver(process, robot, log)
    finally:
        # `ip netns exec` execs the command, so this signal goes straight to the driver.
        running = process.poll() is None
        if running:
            process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)
            pytest.fail(f"the arm driver ignored SIGTERM for 15 s\n{arm_log(Driver(process, robot, log))}")
        if running:
            assert process.returncode == 0, f"the arm driver exited {process.returncode} on SIGTERM\n{arm_log(Driver(process, robot, log))}"


CLIENT = textwrap.dedent('''
    """The learner: connects to the arm across the veth, moves it, asks for a frame; prints one JSON line."""
    import json
    import sys
    import time

    import numpy as np

    from groundling.bus.session import Bus
    from groundling.config import BusConfig
    from groundling.robot.client import Arm, ArmTimeout
    from groundling.robot.kinematics import PANDA

    endpoint, robot, mode, wait = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    config_file = sys.argv[5] if len(sys.argv) > 5 else ""
    started = time.monotonic()
    result = {"mode": mode}
    try:
        if config_file:  # a secure config (TLS, a password): its own endpoints
            from groundling.config import load_config
            bus = Bus(load_config(config_file).bus, robot).open()
        else:
            bus = Bus(BusConfig(listen=[], connect=[endpoint], multicast_scouting=False, insecure=True), robot).open()
    except ConnectionError as exc:
        result.update(reached=False, error=str(exc))
        print(json.dumps(result))
        sys.exit(0)
    arm = Arm(bus)
    try:
        try:
            arm.state(timeout=wait)
        except ArmTimeout as exc:
            result.update(reached=False, error=str(exc))
        else:
            result.update(reached=True, first_state_s=round(time.monotonic() - started, 3),
                          peers=len(list(bus.session.info.peers_zid())))
            if mode == "full":
                target = PANDA.rest + np.array([0.3, 0.15, -0.2, 0.25, 0.1, -0.15, 0.2])
                moving = time.monotonic()
                result["moved"] = bool(arm.move_joints(target, timeout=15))
                result["move_s"] = round(time.monotonic() - moving, 3)
                errors = []
                for _ in range(5):  # several published states after the move, not just the one that ended it
                    state = arm.state(timeout=5, newer_than=time.monotonic())
                    errors.append(float(np.max(np.abs(state.position - target))))
                result["error_rad"] = max(errors)
                # the first request also waits for the renderer process to start
                frame = arm.request_frame("shoulder", timeout=20)
                result["frame"] = {"camera": frame.camera, "rgb": list(frame.rgb.shape), "rgb_dtype": str(frame.rgb.dtype),
                                   "depth": None if frame.depth is None else list(frame.depth.shape),
                                   "finite_depth": 0.0 if frame.depth is None else float(np.isfinite(frame.depth).mean())}
    finally:
        arm.close()
        bus.close()
    result["total_s"] = round(time.monotonic() - started, 3)
    print(json.dumps(result))
''')


def run_learner(
    netns: Namespaces, driver: Driver, folder: Path, mode: str, wait: float, timeout: float = 40, endpoint: str | None = None, config: str = ""
) -> dict[str, typing.Any]:
    script = folder / "client.py"
    script.write_text(CLIENT)
    try:
        done = subprocess.run(
            in_namespace(netns.learner, sys.executable, str(script), endpoint or netns.endpoint, driver.robot, mode, str(wait), config),
            capture_output=True,
            text=True,
            cwd=REPO,
            env=dict(os.environ),
            timeout=timeout,
        )
    except subprocess.TimeoutExpired as exc:
        stderr = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else exc.stderr
        pytest.fail(f"the learner did not finish within {timeout:g}s\n--- learner stderr:\n{stderr}\n--- arm log:\n{arm_log(driver)}")
    assert driver.process.poll() is None, f"the arm driver exited ({driver.process.returncode})\n{arm_log(driver)}"
    assert done.returncode == 0, f"learner exited {done.returncode}\n--- stderr:\n{done.stderr}\n--- arm log:\n{arm_log(driver)}"
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    assert lines, f"no JSON from the learner\n--- stdout:\n{done.stdout}\n--- stderr:\n{done.stderr}"
    return json.loads(lines[-1])


def arm_log(driver: Driver) -> str:
    try:
        return driver.log.read_text(errors="replace")[-4000:]
    except OSError:
        return "(no log)"


def test_learner_drives_the_arm_across_namespaces(netns, driver, tmp_path):
    result = run_learner(netns, driver, tmp_path, "full", wait=20)
    print("learner:", json.dumps(result))
    assert result["reached"], f"{result}\n--- arm log:\n{arm_log(driver)}"
    assert result["peers"] >= 1
    assert result["moved"], result
    assert result["error_rad"] < 0.01, result
    frame = result["frame"]
    assert frame["camera"] == "shoulder" and frame["rgb"] == [480, 640, 3] and frame["rgb_dtype"] == "uint8"
    assert frame["depth"] == [480, 640] and frame["finite_depth"] > 0.5


def test_learner_cannot_reach_the_arm_with_the_veth_down(netns, driver, tmp_path):
    assert _ip("-n", netns.learner, "link", "set", netns.learner_dev, "down").returncode == 0
    try:
        cut = run_learner(netns, driver, tmp_path, "probe", wait=3)
    finally:
        assert _ip("-n", netns.learner, "link", "set", netns.learner_dev, "up").returncode == 0
    print("link down:", json.dumps(cut))
    assert not cut["reached"], cut
    # and it was the link: plugged back in, the same learner finds the arm again
    again = run_learner(netns, driver, tmp_path, "probe", wait=20)
    print("link up again:", json.dumps(again))
    assert again["reached"], f"{again}\n--- arm log:\n{arm_log(driver)}"


# -- a live link cut mid-task ------------------------------------------------------------

REST = [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
SWEEP_TREE = {
    "name": "netns_sweep",
    "description": "two slow joint moves, long enough to cut the link in the middle of one",
    "root": {
        "sequence": [
            {"do": "arm.move_to", "with": {"joints": [1.2, *REST[1:]], "speed": 0.12, "timeout": 40}},
            {"do": "arm.move_to", "with": {"joints": REST, "speed": 0.12, "timeout": 40}},
        ]
    },
}

OBSERVER = textwrap.dedent('''
    """On the arm's side of the link: every joint target that reaches the arm and the driver's mode, stamped."""
    import json, sys, threading, time
    from groundling.bus.codec import decode
    from groundling.bus.commands import JointTargets
    from groundling.bus.sensors import JointState
    from groundling.bus.session import Bus
    from groundling.config import BusConfig

    endpoint, robot, out, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    lock = threading.Lock()
    commands, modes = [], []
    last_mode = [None]
    announced = [False]

    def on_target(_k, payload):
        msg = decode(payload, JointTargets)
        with lock:
            commands.append([time.time(), msg.stamp])

    def on_state(_k, payload):
        state = decode(payload, JointState)
        with lock:
            speed = float(abs(state.velocity).max())
            if state.mode != last_mode[0] or not modes or time.time() - modes[-1][0] > 0.05:
                modes.append([time.time(), state.mode, speed])
                last_mode[0] = state.mode
            if state.mode == "streaming" and not announced[0]:
                announced[0] = True
                print("streaming", flush=True)  # the task's first move has reached the arm

    bus = Bus(BusConfig(listen=[], connect=[endpoint], multicast_scouting=False, insecure=True), robot).open()
    bus.subscribe("cmd/joint_targets", on_target)
    bus.subscribe("sensor/joint_state", on_state)
    print("observing", flush=True)
    time.sleep(seconds)
    bus.close()
    with lock, open(out, "w") as f:
        json.dump({"commands": commands, "modes": modes}, f)
''')

WATCHER = textwrap.dedent('''
    """On the learner's side: the learner's own events (event/learner/**), stamped."""
    import json, sys, time
    from groundling.bus.session import Bus
    from groundling.config import BusConfig
    from groundling.bus.codec import decode
    from groundling.plugins.actuators.arm.link import LinkEvent

    endpoint, robot, out, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    events = []
    bus = Bus(BusConfig(listen=[], connect=[endpoint], multicast_scouting=False, insecure=True), robot).open()
    bus.subscribe("event/learner/link", lambda _k, p: events.append([time.time(), decode(p, LinkEvent).state]))
    print("watching", flush=True)
    time.sleep(seconds)
    bus.close()
    with open(out, "w") as f:
        json.dump(events, f)
''')


def _started(process: subprocess.Popen[str], word: str, timeout: float = 20) -> None:
    """Wait for a helper script's first line (it prints once its session is open)."""
    assert process.stdout is not None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if word in line:
            return
        if process.poll() is not None:
            break
    pytest.fail(f"helper did not start (exit {process.poll()}): {process.stderr.read() if process.stderr else ''}")


def _first_after(rows: list[list[typing.Any]], t: float, predicate: typing.Callable[[list[typing.Any]], bool]) -> list[typing.Any] | None:
    return next((row for row in rows if row[0] >= t and predicate(row)), None)


def test_a_live_link_cut_mid_task_holds_the_arm_reports_the_outage_and_ends_cleanly(netns, driver, tmp_path):
    """The learner's daemon runs a task that streams joint targets across the veth; mid-move the link
    goes down for 2 s and comes back. The arm must hold within 0.5 s of the cut (dead-man), the learner
    must say so on event/learner/link, the task must end (succeeded, or failed with a reason) after the
    link returns, and no joint target may reach the arm twice."""
    trees = tmp_path / "trees"
    trees.mkdir()
    (trees / "netns_sweep.yaml").write_text(json.dumps(SWEEP_TREE))
    local = f"tcp/127.0.0.1:{PORT + 1}"  # the daemon's own listener, for clients inside the learner's namespace
    learner_config = {
        "robot": driver.robot,
        "trees_path": [str(trees)],
        "bus": {"listen": [local], "connect": [netns.endpoint], "multicast_scouting": False, "insecure": True},
    }
    client_config = {"robot": driver.robot, "bus": {"listen": [], "connect": [local], "multicast_scouting": False}}
    (tmp_path / "learner.yaml").write_text(json.dumps(learner_config))
    (tmp_path / "client.yaml").write_text(json.dumps(client_config))
    (tmp_path / "observer.py").write_text(OBSERVER)
    (tmp_path / "watcher.py").write_text(WATCHER)
    env = dict(os.environ)
    log = (tmp_path / "daemon.log").open("wb")
    daemon = subprocess.Popen(
        in_namespace(netns.learner, sys.executable, "-m", "groundling.cli.main", "daemon", "--config", str(tmp_path / "learner.yaml")),
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=REPO,
        env=env,
    )
    helpers: list[subprocess.Popen[str]] = []
    try:
        observer = subprocess.Popen(
            in_namespace(netns.arm, sys.executable, str(tmp_path / "observer.py"), netns.endpoint, driver.robot, str(tmp_path / "arm_side.json"), "40"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            env=env,
        )
        helpers.append(observer)
        watcher = subprocess.Popen(
            in_namespace(netns.learner, sys.executable, str(tmp_path / "watcher.py"), local, driver.robot, str(tmp_path / "learner_side.json"), "40"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            env=env,
        )
        helpers.append(watcher)
        _started(observer, "observing")
        _started(watcher, "watching")
        submit = subprocess.Popen(
            in_namespace(
                netns.learner,
                sys.executable,
                "-m",
                "groundling.cli.main",
                "task",
                "submit",
                "netns_sweep",
                "--wait",
                "--json",
                "--connect-timeout",
                "20",
                "--timeout",
                "90",
                "--config",
                str(tmp_path / "client.yaml"),
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            env=env,
        )
        helpers.append(submit)
        _started(observer, "streaming", timeout=60)  # the task started (late on a loaded machine) and its move reached the arm
        time.sleep(1.5)  # well into the first, 10-second move
        t_cut = time.time()
        assert _ip("-n", netns.learner, "link", "set", netns.learner_dev, "down").returncode == 0
        time.sleep(2.0)
        t_restore = time.time()
        assert _ip("-n", netns.learner, "link", "set", netns.learner_dev, "up").returncode == 0
        try:
            out, err = submit.communicate(timeout=100)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the task did not end within 100 s of the link coming back\n{(tmp_path / 'daemon.log').read_text()[-3000:]}")
        for helper in helpers[:2]:
            helper.wait(timeout=60)
    finally:
        for helper in helpers:
            if helper.poll() is None:
                helper.kill()
                helper.wait(timeout=5)
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.wait(timeout=20)
        except subprocess.TimeoutExpired:
            daemon.kill()
        log.close()
    daemon_log = (tmp_path / "daemon.log").read_text(errors="replace")
    assert submit.returncode in (0, 1), f"submit exited {submit.returncode}: {err}\n{daemon_log[-3000:]}"
    final = json.loads([line for line in out.splitlines() if line.startswith("{")][-1])
    assert final["state"] in ("succeeded", "failed"), final
    assert final["state"] == "succeeded" or final["reason"], final  # a failure says why

    arm_side = json.loads((tmp_path / "arm_side.json").read_text())
    commands, modes = arm_side["commands"], arm_side["modes"]
    streaming_before = [m for m in modes if t_cut - 0.5 <= m[0] <= t_cut and m[1] == "streaming"]
    assert streaming_before, f"the arm was not streaming when the link was cut: {[m for m in modes if abs(m[0] - t_cut) < 1]}"
    held = _first_after(modes, t_cut, lambda m: m[1] == "holding")
    assert held is not None, f"the arm never held after the cut: {[m for m in modes if t_cut <= m[0] <= t_restore]}"
    last_command = max((c[0] for c in commands if c[0] <= held[0]), default=t_cut)
    hold_after_cut = held[0] - t_cut
    hold_after_last_command = held[0] - last_command
    still = _first_after(modes, held[0] + 0.5, lambda m: True)
    print(
        f"link cut: holding {hold_after_cut:.3f} s after the cut, {hold_after_last_command:.3f} s after the last "
        f"command received; joint speed 0.5 s later {still[2] if still else float('nan'):.4f} rad/s; task {final['state']}"
    )
    assert hold_after_cut <= 0.5 + 0.02, f"held {hold_after_cut:.3f} s after the cut"  # one joint-state period and a little
    assert still is not None and still[1] == "holding" and still[2] < 0.05, still
    stamps = [c[1] for c in commands]
    assert len(stamps) == len(set(stamps)), "a joint target reached the arm twice"

    learner_side = json.loads((tmp_path / "learner_side.json").read_text())
    lost = _first_after(learner_side, t_cut, lambda e: e[1] == "lost")
    assert lost is not None, f"the learner never reported the outage: {learner_side}"
    assert lost[0] - t_cut <= 1.0, f"the outage was reported {lost[0] - t_cut:.2f} s after the cut"
    assert _first_after(learner_side, t_restore, lambda e: e[1] == "restored") is not None, learner_side


# -- the secure deployment across the link ---------------------------------------------------

SECURE_MOVE = {
    "name": "netns_secure_move",
    "root": {
        "sequence": [
            {"do": "arm.move_to", "with": {"joints": [0.4, *REST[1:]], "speed": 0.5, "timeout": 30}},
            {"do": "arm.home"},
        ]
    },
}


def test_the_secure_deployment_runs_a_task_across_the_link_and_keeps_strangers_out(netns, tmp_path):
    """`groundling security init` for the two namespaces' addresses: the arm on TLS in one, the daemon in the
    other, an operator submitting a task that moves the arm; and a stranger on the learner's side (plain tcp,
    or TLS with a certificate of another CA) cannot reach the arm at all."""
    import yaml

    secure = tmp_path / "secure"
    robot = f"netns-tls-{uuid.uuid4().hex[:6]}"
    init = subprocess.run(
        [
            sys.executable,
            "-m",
            "groundling.cli.main",
            "security",
            "init",
            str(secure),
            "--robot",
            robot,
            "--arm-host",
            netns.arm_ip,
            "--learner-host",
            netns.learner_ip,
            "--arm-port",
            "7460",
            "--learner-port",
            "7461",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert init.returncode == 0, init.stderr
    arm_config = yaml.safe_load((secure / "arm.yaml").read_text())
    arm_config["plugins"] = {"simarm": {"shoulder": {"rate_hz": 0}, "realtime": True}}
    (secure / "arm-run.yaml").write_text(json.dumps(arm_config))
    trees = tmp_path / "trees"
    trees.mkdir()
    (trees / "netns_secure_move.yaml").write_text(json.dumps(SECURE_MOVE))
    learner_config = yaml.safe_load((secure / "learner.yaml").read_text())
    learner_config["trees_path"] = [str(trees)]
    (secure / "learner-run.yaml").write_text(json.dumps(learner_config))
    env = dict(os.environ)
    cli = [sys.executable, "-m", "groundling.cli.main"]
    logs = {name: (tmp_path / f"{name}.log").open("wb") for name in ("arm", "daemon")}
    arm = subprocess.Popen(
        in_namespace(netns.arm, *cli, "arm", "--config", str(secure / "arm-run.yaml")), stdout=logs["arm"], stderr=subprocess.STDOUT, cwd=REPO, env=env
    )
    daemon = subprocess.Popen(
        in_namespace(netns.learner, *cli, "daemon", "--config", str(secure / "learner-run.yaml")),
        stdout=logs["daemon"],
        stderr=subprocess.STDOUT,
        cwd=REPO,
        env=env,
    )
    try:
        submit = subprocess.run(
            in_namespace(
                netns.learner,
                *cli,
                "task",
                "submit",
                "netns_secure_move",
                "--wait",
                "--json",
                "--connect-timeout",
                "30",
                "--timeout",
                "90",
                "--config",
                str(secure / "operator.yaml"),
            ),
            capture_output=True,
            text=True,
            cwd=REPO,
            env=env,
            timeout=150,
        )
        # a stranger on the learner's side: plain tcp to the arm's TLS port, then TLS with its own CA
        stranger = tmp_path / "stranger"
        assert (
            subprocess.run(
                [*cli, "security", "init", str(stranger), "--robot", robot, "--arm-host", netns.arm_ip, "--learner-host", netns.learner_ip],
                capture_output=True,
                cwd=REPO,
                timeout=60,
            ).returncode
            == 0
        )
        plain = run_learner(netns, Driver(arm, robot, tmp_path / "arm.log"), tmp_path, "probe", wait=4, endpoint=f"tcp/{netns.arm_ip}:7460")
        forged = run_learner(netns, Driver(arm, robot, tmp_path / "arm.log"), tmp_path, "probe", wait=4, config=str(stranger / "learner.yaml"))
    finally:
        for process in (daemon, arm):
            process.send_signal(signal.SIGTERM)
        for process in (daemon, arm):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        for log in logs.values():
            log.close()
    daemon_log = (tmp_path / "daemon.log").read_text(errors="replace")[-3000:]
    assert submit.returncode == 0, f"{submit.stdout}\n{submit.stderr}\n--- daemon:\n{daemon_log}\n--- arm:\n{(tmp_path / 'arm.log').read_text()[-3000:]}"
    final = json.loads([line for line in submit.stdout.splitlines() if line.startswith("{")][-1])
    assert final["state"] == "succeeded", final
    print("secure task:", final["state"], "| plain tcp stranger:", plain, "| other-CA stranger:", forged)
    assert not plain["reached"] and not forged["reached"], (plain, forged)
