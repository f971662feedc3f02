"""What ``groundling security init DIR`` writes: a CA, a key pair, password and config per role.

The deployment is two machines and a client: the **arm** listens on
``tls/<arm-host>:<arm-port>``; the **learner** (``groundling daemon``) listens on
``tls/<learner-host>:<learner-port>`` and connects to the arm; the
**operator** (``groundling task submit``) listens nowhere and connects to the
learner. Every config turns multicast scouting off (peers are named, not
discovered), uses mutual TLS with the one CA, authenticates with its own user
and password, and carries the same role-based access control
(:mod:`.policy`), so every end of every link enforces it.

Layout of ``DIR`` (paths in the configs are relative to the config file, so
the folder can be copied anywhere)::

    ca.pem                 the CA certificate every peer trusts (public)
    ca.key                 the CA's key: signs new certificates; keep it off the robots
    <role>.pem <role>.key  each role's certificate and key (key 0600)
    <role>.password        each role's password (0600)
    users.txt              the user:password dictionary listeners check (0600)
    arm.yaml learner.yaml operator.yaml   the configs
"""

from __future__ import annotations

import dataclasses
import secrets
import typing
from pathlib import Path

import yaml

from groundling.config import ROBOT_NAME, ConfigError, load_config
from groundling.security import certificates
from groundling.security.files import PRIVATE, PUBLIC, refuse_existing, write_atomically
from groundling.security.policy import DEFAULT_ROLES, ROLES

__all__ = ["SECRET_FILES", "Deployment", "plan", "write"]

ARM_PORT, LEARNER_PORT = 7447, 7448
LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")  # every certificate also serves a peer on its own machine


@dataclasses.dataclass(frozen=True)
class Deployment:
    """The settings of one ``security init``."""

    robot: str = "gambit"
    arm_host: str = "127.0.0.1"
    learner_host: str = "127.0.0.1"
    arm_port: int = ARM_PORT
    learner_port: int = LEARNER_PORT

    def __post_init__(self) -> None:
        if not ROBOT_NAME.match(self.robot):
            raise ValueError(f"robot must be letters, digits, '-' or '_', not {self.robot!r}")
        for name in ("arm_host", "learner_host"):
            host = getattr(self, name)
            if not host or any(c in host for c in "/[]# ?") or host in ("0.0.0.0", "::"):
                raise ValueError(f"--{name.replace('_', '-')} must be the host name or address peers dial, not {host!r}")
        for name in ("arm_port", "learner_port"):
            if not 1 <= getattr(self, name) <= 65535:
                raise ValueError(f"--{name.replace('_', '-')} must be a port 1-65535, not {getattr(self, name)}")
        if (self.arm_host, self.arm_port) == (self.learner_host, self.learner_port):
            raise ValueError("the arm and the learner cannot listen on the same host and port")

    def endpoint(self, role: str) -> str:
        host, port = (self.arm_host, self.arm_port) if role == "arm" else (self.learner_host, self.learner_port)
        return f"tls/{'[' + host + ']' if ':' in host else host}:{port}"

    def hosts(self, role: str) -> list[str]:
        """The names a role's certificate is valid for: the host peers dial, and loopback."""
        own = {"arm": [self.arm_host], "learner": [self.learner_host]}.get(role, [])
        return list(dict.fromkeys([*own, *LOCAL_NAMES]))


SECRET_FILES = ("ca.key", "users.txt", *(f"{r}.{ext}" for r in ROLES for ext in ("key", "password")))


def _bus(deployment: Deployment, role: str) -> dict[str, typing.Any]:
    listen = {"arm": [deployment.endpoint("arm")], "learner": [deployment.endpoint("learner")]}.get(role, [])
    connect = {"learner": [deployment.endpoint("arm")], "operator": [deployment.endpoint("learner")]}.get(role, [])
    auth: dict[str, typing.Any] = {"user": role, "password_file": f"{role}.password"}
    if listen:
        auth["users_file"] = "users.txt"
    return {
        "mode": "peer",
        "listen": listen,
        "connect": connect,
        "multicast_scouting": False,
        "tls": {"ca": "ca.pem", "cert": f"{role}.pem", "key": f"{role}.key", "verify_name": True},
        "auth": auth,
        "acl": {r: list(names) for r, names in DEFAULT_ROLES.items()},
    }


WHAT = {
    "arm": "the arm's side: groundling arm --config {dir}/arm.yaml  (needs ca.pem arm.pem arm.key arm.password users.txt)",
    "learner": "the learner's side: groundling daemon --config {dir}/learner.yaml  (needs ca.pem learner.pem learner.key learner.password users.txt)",
    "operator": "a client that submits tasks: groundling task submit TREE --config {dir}/operator.yaml  (needs ca.pem operator.pem operator.key operator.password)",
}


def _config_text(deployment: Deployment, role: str, folder: Path) -> bytes:
    header = (
        f"# written by `groundling security init` for robot {deployment.robot!r}: {WHAT[role].format(dir=folder)}\n"
        "# file paths are relative to this file; see docs/security.md\n"
    )
    body = yaml.safe_dump({"robot": deployment.robot, "bus": _bus(deployment, role)}, sort_keys=False, default_flow_style=None)
    return (header + body).encode()


def plan(deployment: Deployment, folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file to write, name -> (content, mode); keys and passwords are made here, fresh."""
    ca = certificates.make_ca(f"groundling {deployment.robot} CA")
    files: dict[str, tuple[bytes, int]] = {"ca.pem": (ca.cert_pem, PUBLIC), "ca.key": (ca.key_pem, PRIVATE)}
    passwords = {role: secrets.token_urlsafe(24) for role in ROLES}  # no ':' or newline: safe in users.txt
    for role in ROLES:
        identity = certificates.issue(ca, role, deployment.hosts(role))
        files[f"{role}.pem"] = (identity.cert_pem, PUBLIC)
        files[f"{role}.key"] = (identity.key_pem, PRIVATE)
        files[f"{role}.password"] = (passwords[role].encode() + b"\n", PRIVATE)
    files["users.txt"] = ("".join(f"{role}:{passwords[role]}\n" for role in ROLES).encode(), PRIVATE)
    for role in ROLES:
        files[f"{role}.yaml"] = (_config_text(deployment, role, folder), PUBLIC)
    return files


def write(deployment: Deployment, folder: Path, force: bool = False) -> list[Path]:
    """Write the deployment into ``folder`` (made 0700 if new); all or nothing unless ``force``.

    Raises :class:`FileExistsError` if a file exists and ``force`` is false,
    :class:`OSError` if the folder cannot be written. The written configs are
    loaded back, so a broken one is caught here and not on the robot.
    """
    folder = folder.expanduser()
    files = plan(deployment, folder)
    targets = [folder / name for name in files]
    if not force:
        refuse_existing(targets)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    for name, (content, mode) in files.items():
        write_atomically(folder / name, content, mode)
    for role in ROLES:
        try:
            load_config(folder / f"{role}.yaml")
        except ConfigError as exc:  # a bug here, not the user's input
            raise RuntimeError(f"the written {role}.yaml does not load: {exc}") from None
    return targets
