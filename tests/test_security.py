"""Zenoh security: `groundling security init`, mutual TLS + passwords + role ACLs on real sessions, and refusals.

Every access test has a positive control in the same test (the rightful role's
message does arrive), so a test whose attacker is refused only because nothing
works at all fails.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import stat
import subprocess
import threading
import time
import typing
import uuid
from pathlib import Path

import pytest
import zenoh
from conftest import REPO, free_port, groundling_cmd, run_cli
from cryptography import x509
from cryptography.x509.verification import PolicyBuilder, Store

from groundling.bus.session import Bus, check_exposure, zenoh_config
from groundling.config import AuthConfig, BusConfig, ConfigError, load_config
from groundling.security import certificates, profiles
from groundling.security.exposure import InsecureBus, is_local_endpoint
from groundling.security.files import PRIVATE

ROLES = ("arm", "learner", "operator")


# -- helpers -------------------------------------------------------------------------


def _init(folder: Path, robot: str) -> profiles.Deployment:
    deployment = profiles.Deployment(robot=robot, arm_port=free_port(), learner_port=free_port())
    profiles.write(deployment, folder)
    return deployment


def _bus(folder: Path, role: str, **changes: typing.Any) -> BusConfig:
    return dataclasses.replace(load_config(folder / f"{role}.yaml").bus, **changes)


def _wait(condition: typing.Callable[[], bool], timeout: float = 15.0) -> bool:  # generous: returns as soon as true
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def _read_until(process: subprocess.Popen[str], text: str, seconds: float = 60.0) -> list[str]:
    """Standard error lines of ``process`` up to the first holding ``text``; the process is killed after ``seconds``."""
    assert process.stderr is not None
    watchdog = threading.Timer(seconds, process.kill)  # a hung process ends the read instead of the test run
    watchdog.start()
    lines: list[str] = []
    try:
        for line in process.stderr:
            lines.append(line)
            if text in line:
                break
    finally:
        watchdog.cancel()
    return lines


def _peers(bus: Bus) -> int:
    return len(list(bus.session.info.peers_zid()))


class RawPeer:
    """An attacker's own zenoh session: whatever settings it likes, none of our code."""

    def __init__(self, settings: dict[str, typing.Any]) -> None:
        config = zenoh.Config()
        for path, value in {"mode": "peer", "listen/endpoints": [], "scouting/multicast/enabled": False, **settings}.items():
            config.insert_json5(path, json.dumps(value))
        self.session = zenoh.open(config)

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)

    def close(self) -> None:
        self.session.close()


@pytest.fixture
def deployment(tmp_path: Path) -> tuple[Path, profiles.Deployment]:
    folder = tmp_path / "secure"
    return folder, _init(folder, f"sec-{uuid.uuid4().hex[:8]}")


@pytest.fixture
def rogue(tmp_path: Path) -> Path:
    """Another deployment's files: certificates named like ours, signed by a CA the robot does not trust."""
    folder = tmp_path / "rogue"
    _init(folder, "rogue")
    return folder


def _attackers(folder: Path, rogue: Path, endpoint: str) -> dict[str, typing.Callable[[], typing.Any]]:
    """Peers without the learner's credentials, each dialling ``endpoint``: name -> opener of a session.

    Those holding a real role's files run without its access control, as an
    attacker with stolen files would: only the far end's rules stop them.
    """
    wrong = folder.parent / "wrong.password"
    wrong.write_text("not-the-password\n")
    os.chmod(wrong, PRIVATE)
    learner = load_config(folder / "learner.yaml").bus
    dial = {"listen": [], "connect": [endpoint]}
    ca = str(folder / "ca.pem")
    return {
        "no certificate": lambda: RawPeer(
            {
                "connect/endpoints": [endpoint],
                "transport/link/tls": {"root_ca_certificate": ca, "verify_name_on_connect": False},
                "transport/auth/usrpwd": {"user": "learner", "password": learner.auth.password()},
            }
        ),
        "plain tcp": lambda: RawPeer({"connect/endpoints": [endpoint.replace("tls/", "tcp/")]}),
        "wrong password": lambda: Bus(dataclasses.replace(learner, auth=dataclasses.replace(learner.auth, password_file=str(wrong)), **dial)).open(),
        "no password": lambda: Bus(dataclasses.replace(learner, auth=None, **dial)).open(),
        "other CA": lambda: Bus(
            dataclasses.replace(
                load_config(rogue / "learner.yaml").bus, tls=dataclasses.replace(load_config(rogue / "learner.yaml").bus.tls, verify_name=False), **dial
            )
        ).open(),
        "operator": lambda: Bus(_bus(folder, "operator", acl=None, **dial)).open(),
        "arm": lambda: Bus(_bus(folder, "arm", acl=None, **dial)).open(),
    }


# -- security init ---------------------------------------------------------------------


def test_security_init_writes_verifiable_certificates_private_keys_and_loadable_configs(tmp_path):
    folder = tmp_path / "site"
    done = run_cli("security", "init", str(folder), "--robot", "rook", "--arm-host", "10.1.2.3", "--learner-host", "learner.lan", "--json")
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout.splitlines()[-1])
    assert set(answer["configs"]) == set(ROLES) and "ca.key" in answer["files"]
    ca_pem = (folder / "ca.pem").read_bytes()
    ca = x509.load_pem_x509_certificate(ca_pem)
    for role in ROLES:
        cert = certificates.verify(ca_pem, (folder / f"{role}.pem").read_bytes())
        assert certificates.common_name(cert) == role
        certificates.load_identity(role, (folder / f"{role}.pem").read_bytes(), (folder / f"{role}.key").read_bytes())
    for role, host in (("arm", x509.IPAddress(__import__("ipaddress").ip_address("10.1.2.3"))), ("learner", x509.DNSName("learner.lan"))):
        cert = x509.load_pem_x509_certificate((folder / f"{role}.pem").read_bytes())
        verifier = PolicyBuilder().store(Store([ca])).build_server_verifier(host)
        verifier.verify(cert, [])  # a TLS client dialling that host accepts it (raises otherwise)
    for name in profiles.SECRET_FILES:
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o600, name
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]  # no temporary file left behind
    arm, learner, operator = (load_config(folder / f"{role}.yaml") for role in ROLES)
    assert {arm.robot, learner.robot, operator.robot} == {"rook"}
    assert arm.bus.listen == ["tls/10.1.2.3:7447"] and learner.bus.connect == ["tls/10.1.2.3:7447"]
    assert learner.bus.listen == ["tls/learner.lan:7448"] and operator.bus.connect == ["tls/learner.lan:7448"]
    assert operator.bus.listen == [] and operator.bus.auth.users_file is None
    assert arm.bus.tls.cert == str((folder / "arm.pem").resolve())  # relative to the config file
    assert not any(c.bus.multicast_scouting for c in (arm, learner, operator))
    users = dict(line.split(":", 1) for line in (folder / "users.txt").read_text().splitlines())
    assert users == {role: load_config(folder / f"{role}.yaml").bus.auth.password() for role in ROLES}
    assert len(set(users.values())) == 3


def test_security_init_refuses_to_overwrite_without_force(tmp_path):
    folder = tmp_path / "site"
    assert run_cli("security", "init", str(folder)).returncode == 0
    before = (folder / "ca.pem").read_bytes()
    again = run_cli("security", "init", str(folder))
    assert again.returncode == 2 and len(again.stderr.strip().splitlines()) == 1
    assert "exists; pass --force" in again.stderr and (folder / "ca.pem").read_bytes() == before
    forced = run_cli("security", "init", str(folder), "--force")
    assert forced.returncode == 0 and (folder / "ca.pem").read_bytes() != before


@pytest.mark.parametrize(
    "args, message",
    [
        (["--arm-host", "0.0.0.0"], "--arm-host must be the host name or address peers dial"),
        (["--learner-port", "70000"], "--learner-port must be a port 1-65535"),
        (["--arm-port", "7448"], "cannot listen on the same host and port"),
    ],
)
def test_security_init_refuses_bad_settings(tmp_path, args, message):
    done = run_cli("security", "init", str(tmp_path / "x"), *args)
    assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_a_certificate_from_another_ca_does_not_verify(deployment, rogue):
    folder, _ = deployment
    with pytest.raises(certificates.CertificateError, match="not signed by"):
        certificates.verify((folder / "ca.pem").read_bytes(), (rogue / "learner.pem").read_bytes())
    with pytest.raises(certificates.CertificateError, match="does not belong"):
        certificates.load_identity("mixed", (folder / "learner.pem").read_bytes(), (rogue / "learner.key").read_bytes())


# -- access control on real sessions ------------------------------------------------------


def test_only_the_learner_can_command_the_arm(deployment, rogue):
    folder, site = deployment
    arm = Bus(_bus(folder, "arm"), site.robot).open()
    got: list[bytes] = []
    arm.subscribe("cmd/**", lambda _k, payload: got.append(payload))
    learner = Bus(_bus(folder, "learner", listen=[]), site.robot).open()
    attackers: list[typing.Any] = []
    try:
        assert _wait(lambda: _peers(arm) >= 1), "the learner never connected to the arm"
        learner.put("cmd/gripper", b"learner-1")
        assert _wait(lambda: b"learner-1" in got), "positive control: the learner's command did not arrive"
        for name, opener in _attackers(folder, rogue, site.endpoint("arm")).items():
            attackers.append((name, opener()))
        # those holding a CA-signed certificate and a password (operator's, arm's) are admitted: the ACL must stop them
        assert _wait(lambda: _peers(arm) >= 3), "the operator's and the arm's credentials were not admitted"
        time.sleep(0.5)
        for name, peer in attackers:
            for suffix in ("cmd/gripper", "cmd/joint_targets"):
                (peer.put if isinstance(peer, RawPeer) else peer.session.put)(f"groundling/{site.robot}/{suffix}", name.encode())
        learner.put("cmd/gripper", b"learner-2")
        assert _wait(lambda: b"learner-2" in got), "positive control: the learner's second command did not arrive"
        time.sleep(0.5)
    finally:
        for _name, peer in attackers:
            peer.close()
        learner.close()
        arm.close()
    assert got == [b"learner-1", b"learner-2"], f"commands from peers without the learner's credentials arrived: {got}"


def test_only_learner_and_operator_can_submit_tasks(deployment, rogue):
    folder, site = deployment
    learner = Bus(_bus(folder, "learner", connect=[]), site.robot).open()
    puts: list[bytes] = []
    learner.subscribe("task", lambda _k, payload: puts.append(payload))
    learner.queryable("task", lambda key, payload: [(key, b"queued:" + payload)])
    endpoint = site.endpoint("learner")
    operator = Bus(_bus(folder, "operator"), site.robot).open()
    other_learner = Bus(_bus(folder, "learner", listen=[], connect=[endpoint]), site.robot).open()
    arm = Bus(_bus(folder, "arm", listen=[], connect=[endpoint], acl=None), site.robot).open()  # stolen arm files
    intruders = {name: opener() for name, opener in _attackers(folder, rogue, endpoint).items() if name not in ("operator", "arm")}
    try:
        assert _wait(lambda: _peers(learner) >= 3), "operator, second learner and arm did not all connect"
        time.sleep(0.5)
        operator.put("task", b"operator")
        other_learner.put("task", b"learner")
        arm.put("task", b"arm")
        arm.put("task/cancel", b"arm-cancel")
        for name, peer in intruders.items():
            (peer.put if isinstance(peer, RawPeer) else peer.session.put)(f"groundling/{site.robot}/task", name.encode())
        assert operator.query("task", b"op", timeout=2, wait_for_answer=2) == [(f"groundling/{site.robot}/task", b"queued:op")]
        assert arm.query("task", b"arm", timeout=1) == []  # the arm may not submit tasks, not even as a query
        assert _wait(lambda: {b"operator", b"learner"} <= set(puts)), f"positive control: submissions missing: {puts}"
        time.sleep(0.5)
    finally:
        for peer in intruders.values():
            peer.close()
        for bus in (arm, other_learner, operator, learner):
            bus.close()
    assert sorted(puts) == [b"learner", b"operator"], f"tasks from peers without the right credentials arrived: {puts}"


def test_only_the_arm_publishes_sensor_data_and_its_events(deployment):
    """Both ends enforce: the learner drops sensor data from the operator; the operator drops arm events from the learner."""
    folder, site = deployment
    arm = Bus(_bus(folder, "arm"), site.robot).open()
    learner = Bus(_bus(folder, "learner"), site.robot).open()
    sensed: list[bytes] = []
    heard: list[bytes] = []
    learner.subscribe("sensor/**", lambda _k, p: sensed.append(p))
    operator = Bus(_bus(folder, "operator"), site.robot).open()
    operator.subscribe("event/**", lambda _k, p: heard.append(p))
    try:
        assert _wait(lambda: _peers(learner) >= 2 and _peers(operator) >= 2), "the three did not all connect"
        time.sleep(0.5)
        operator.put("sensor/joint_state", b"operator")
        learner.put("event/arm", b"learner-spoof")
        learner.put("event/task/1", b"learner-task")
        arm.put("sensor/joint_state", b"arm")
        arm.put("event/arm", b"arm-event")
        assert _wait(lambda: b"arm" in sensed and {b"arm-event", b"learner-task"} <= set(heard)), (sensed, heard)
        time.sleep(0.5)
    finally:
        for bus in (operator, learner, arm):
            bus.close()
    assert sensed == [b"arm"] and sorted(heard) == [b"arm-event", b"learner-task"]


# -- refusal of exposed plain endpoints ---------------------------------------------------


@pytest.mark.parametrize(
    "endpoint, local",
    [
        ("tcp/127.0.0.1:7447", True),
        ("tcp/127.9.9.9:1", True),
        ("tcp/[::1]:7447", True),
        ("tcp/localhost:7447", True),
        ("unixsock-stream//tmp/zenoh.sock", True),
        ("tcp/127.0.0.1:7447#iface=lo", True),
        ("tcp/0.0.0.0:7447", False),
        ("tcp/[::]:7447", False),
        ("tcp/192.168.1.20:7447", False),
        ("udp/10.0.0.1:7447", False),
        ("tls/arm.lan:7447", False),
        ("tcp/[fe80::1%eth0]:7447", False),
    ],
)
def test_loopback_endpoints_are_told_from_network_ones(endpoint, local):
    assert is_local_endpoint(endpoint) is local


@pytest.mark.parametrize(
    "changes, what",
    [
        ({"listen": ["tcp/0.0.0.0:7447"]}, "to listen on tcp/0.0.0.0:7447"),
        ({"listen": [], "connect": ["tcp/192.168.1.20:7447"]}, "to connect to tcp/192.168.1.20:7447"),
        ({"multicast_interface": "auto"}, "multicast scouting on every interface"),
        ({"listen": [], "zenoh": {"listen/endpoints": ["tcp/[::]:0"]}}, "to listen on tcp/[::]:0"),  # raw settings are judged too
    ],
)
def test_a_bus_reaching_the_network_in_plain_text_is_refused(changes, what):
    bus = Bus(BusConfig(**changes), "gambit")
    with pytest.raises(InsecureBus) as caught:
        bus.open()
    message = str(caught.value)
    assert message.startswith(f"refusing {what}:") and "docs/security.md" in message and "\n" not in message
    assert bus._session is None  # nothing was opened


def test_insecure_allows_it_and_tls_with_auth_needs_no_flag(deployment):
    folder, _ = deployment
    exposed = BusConfig(listen=["tcp/0.0.0.0:7447"])
    check_exposure(dataclasses.replace(exposed, insecure=True), zenoh_config(exposed))  # no refusal
    secure = _bus(folder, "arm", listen=["tls/0.0.0.0:7447"])
    check_exposure(secure, zenoh_config(secure))  # TLS and a users file: may listen on every interface
    no_users = dataclasses.replace(secure, auth=dataclasses.replace(secure.auth, users_file=None))
    with pytest.raises(InsecureBus, match=r"no bus\.auth\.users_file"):
        check_exposure(no_users, zenoh_config(no_users))
    no_auth = _bus(folder, "operator", auth=None, connect=["tls/10.0.0.2:7448"])
    with pytest.raises(InsecureBus, match=r"to connect to tls/10\.0\.0\.2:7448: .* no bus\.auth"):
        check_exposure(no_auth, zenoh_config(no_auth))


def _write_config(path: Path, bus: dict[str, typing.Any]) -> Path:
    path.write_text(json.dumps({"robot": f"exp-{uuid.uuid4().hex[:8]}", "bus": bus}))
    return path


def test_the_daemon_refuses_a_plain_listener_on_every_interface(tmp_path):
    config = _write_config(tmp_path / "open.yaml", {"listen": [f"tcp/0.0.0.0:{free_port()}"], "multicast_scouting": False})
    done = run_cli("daemon", "--config", str(config), timeout=30)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "refusing to listen on tcp/0.0.0.0:" in lines[0] and "docs/security.md" in lines[0] and "--insecure" in lines[0]


def test_task_submit_refuses_a_plain_connection_to_another_host(tmp_path):
    config = _write_config(tmp_path / "client.yaml", {"listen": [], "connect": ["tcp/192.0.2.1:7447"], "multicast_scouting": False})
    done = run_cli("task", "submit", "demo", "--config", str(config), timeout=30)
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert done.returncode == 2 and len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    assert errors[0].startswith("groundling: error: refusing to connect to tcp/192.0.2.1:7447")


@pytest.mark.parametrize("how", ["flag", "config"])
def test_with_insecure_the_plain_listener_starts_and_stops_on_sigterm(tmp_path, how):
    bus = {"listen": [f"tcp/0.0.0.0:{free_port()}"], "multicast_scouting": False, **({"insecure": True} if how == "config" else {})}
    config = _write_config(tmp_path / "open.yaml", bus)
    args = ["daemon", "--config", str(config), *(["--insecure"] if how == "flag" else [])]
    process = subprocess.Popen(groundling_cmd(*args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO, env=dict(os.environ))
    lines: list[str] = []
    try:
        lines = _read_until(process, "serving on")
        assert any("serving on" in line for line in lines), "".join(lines)
        assert any("insecure bus" in line for line in lines)  # it says what it allowed
        process.send_signal(signal.SIGTERM)
        _out, rest = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, "".join(lines) + rest


# -- the secure config itself -----------------------------------------------------------


@pytest.mark.parametrize(
    "bus, message",
    [
        ({"tls": {"ca": "ca.pem", "cert": "c.pem"}}, "bus.tls: missing setting 'key'"),
        ({"tls": {"ca": "nowhere.pem", "cert": "c.pem", "key": "c.key"}}, "nowhere.pem: no such file"),
        ({"tls": {"ca": "ca.pem", "cert": "c.pem", "key": "c.key", "verfy_name": True}}, "unknown setting 'verfy_name'"),
        ({"listen": ["tls/127.0.0.1:1"]}, "needs bus.tls"),
        ({"acl": {"arm": ["arm"], "learner": ["learner"]}}, "bus.acl names peers by their certificates, so it needs bus.tls"),
        ({"tls": {"ca": "ca.pem", "cert": "c.pem", "key": "c.key"}, "acl": {"arm": ["a"], "learner": ["l"], "boss": ["b"]}}, "unknown role 'boss'"),
        ({"tls": {"ca": "ca.pem", "cert": "c.pem", "key": "c.key"}, "acl": {"arm": [], "learner": ["l"]}}, "at least one arm and one learner"),
        ({"auth": {"user": "a:b", "password_file": "p"}}, "bus.auth.user must be"),
        ({"insecure": "yes"}, "bus.insecure must be true or false"),
    ],
)
def test_bad_security_settings_are_one_line_config_errors(tmp_path, bus, message):
    for name in ("ca.pem", "c.pem", "c.key", "p"):
        (tmp_path / name).write_text("x")
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps({"bus": bus}))
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value) and "\n" not in str(caught.value)


def test_an_unreadable_password_is_refused_when_the_bus_opens(tmp_path):
    auth = AuthConfig(user="arm", password_file=str(tmp_path / "gone.password"))
    with pytest.raises(ConnectionError, match="cannot read the bus password"):
        Bus(BusConfig(listen=[], multicast_scouting=False, auth=auth)).open()


def test_the_documented_rules_are_the_generated_ones():
    from groundling.security.policy import FLOWS

    text = (REPO / "docs" / "security.md").read_text(encoding="utf-8")
    for flow in FLOWS:
        assert f"`{flow.key}`" in text, f"docs/security.md does not list {flow.key}"


def test_the_generated_configs_just_work_through_the_commands(deployment, rogue):
    """`groundling daemon --config learner.yaml` takes a task from `task submit --config operator.yaml`; another CA's operator is not heard."""
    folder, site = deployment
    daemon = subprocess.Popen(
        groundling_cmd("daemon", "--config", str(folder / "learner.yaml")),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=dict(os.environ),
    )
    try:
        assert any("serving on" in line for line in _read_until(daemon, "serving on")), "the secure daemon did not start"
        done = run_cli("task", "submit", "demo", "--wait", "--json", "--config", str(folder / "operator.yaml"), timeout=60)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout.splitlines()[-1])["state"] == "succeeded"
        impostor = folder.parent / "impostor.yaml"  # another deployment's operator files, dialling our learner
        other = load_config(rogue / "operator.yaml").bus
        impostor.write_text(
            json.dumps(
                {
                    "robot": site.robot,
                    "bus": {
                        "listen": [],
                        "connect": [site.endpoint("learner")],
                        "multicast_scouting": False,
                        "tls": {"ca": other.tls.ca, "cert": other.tls.cert, "key": other.tls.key, "verify_name": False},
                        "auth": {"user": "operator", "password_file": other.auth.password_file},
                    },
                }
            )
        )
        refused = run_cli("task", "submit", "demo", "--connect-timeout", "2", "--config", str(impostor), timeout=60)
        assert refused.returncode == 1 and "no daemon answered" in refused.stderr, refused.stderr
    finally:
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            daemon.kill()
            daemon.communicate()


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda f, r: (f / "ca.pem").write_text("junk\n"), "ca.pem: not a PEM certificate"),
        (lambda f, r: (f / "learner.key").write_bytes((f / "arm.key").read_bytes()), "learner.key: not the private key of"),
        (lambda f, r: (f / "learner.key").write_text("junk\n"), "learner.key: not an unencrypted PEM private key"),
        (lambda f, r: (f / "learner.pem").write_bytes((r / "learner.pem").read_bytes()), "learner.pem: 'learner' is not signed by CA"),
    ],
)
def test_damaged_or_mixed_up_tls_files_are_one_line_config_errors(deployment, rogue, damage, message):
    folder, _ = deployment
    damage(folder, rogue)
    with pytest.raises(ConfigError) as caught:
        load_config(folder / "learner.yaml")
    assert message in str(caught.value) and "\n" not in str(caught.value)
