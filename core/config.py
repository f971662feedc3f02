"""Runtime configuration: which robot, how to reach the bus, where trees live.

A config file is YAML (loaded safely) with the keys of :class:`Config`; every
key is optional and unknown keys are an error, so a typo never silently falls
back to a default::

    robot: gambit
    tick_rate_hz: 30
    trees_path: [~/my-trees]
    disable_plugins: [speech]
    plugins:                       # one section per plugin, read and checked by that plugin
      simarm: {realtime: true}
    bus:
      mode: peer
      listen: ["tcp/127.0.0.1:0"]
      connect: ["tcp/192.168.1.20:7447"]
      multicast_scouting: true
      multicast_interface: lo      # scouting stays on this host (the default); "auto" lets zenoh pick the LAN
      zenoh: {"transport/link/tx/lease": 5000}   # raw zenoh settings, key path -> value

The secure bus (written by ``groundling security init DIR``; see docs/security.md)
adds TLS with mutual certificates, user/password authentication and access
control by role; file paths are relative to the config file::

    bus:
      listen: ["tls/192.168.1.20:7447"]
      multicast_scouting: false
      tls: {ca: ca.pem, cert: arm.pem, key: arm.key}          # verify_name: true by default
      auth: {user: arm, password_file: arm.password, users_file: users.txt}
      acl: {arm: [arm], learner: [learner], operator: [operator]}   # certificate common names per role
      insecure: false              # true (or --insecure) allows plain endpoints off loopback

A bus whose endpoints reach past loopback without ``tls`` and ``auth`` is refused
when it opens (see :mod:`groundling.security.exposure`); ``--insecure`` on the
command line or ``insecure: true`` here allows it (either is enough: the flag
can only loosen, never tighten, what the file says).
"""

from __future__ import annotations

import dataclasses
import os
import re
import sys
import typing
from pathlib import Path

from groundling.trees.errors import TreeError
from groundling.trees.source import plain, read_yaml

MAX_CONFIG_BYTES = 256 * 1024  # a config is a page of settings
ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
USER_NAME = re.compile(r"^[A-Za-z0-9_.@-]+$")
DEFAULT_ROBOT = "gambit"
LOOPBACK_INTERFACE = "lo0" if sys.platform == "darwin" else "lo"


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is one line naming the file."""


def _path(section: str, field: str, value: typing.Any, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise ConfigError(f"bus.{section}.{field} must be a file path")
    return os.fspath(value)


def _resolve(base: Path, value: str) -> str:
    path = (base / Path(value).expanduser()).resolve()
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    return str(path)


@dataclasses.dataclass
class TlsConfig:
    """zenoh's TLS transport with mutual certificates: the CA every peer must be signed by, and our own pair."""

    ca: str
    cert: str
    key: str
    verify_name: bool = True  # a peer we connect to must hold a certificate for the host we dialled

    def __post_init__(self) -> None:
        for field in ("ca", "cert", "key"):
            setattr(self, field, _path("tls", field, getattr(self, field)))
        if not isinstance(self.verify_name, bool):
            raise ConfigError(f"bus.tls.verify_name must be true or false, not {self.verify_name!r}")

    def resolved(self, base: Path) -> TlsConfig:
        """Paths made absolute from ``base`` (the config file's folder), each checked to exist and to hold PEM that fits."""
        resolved = dataclasses.replace(self, ca=_resolve(base, self.ca), cert=_resolve(base, self.cert), key=_resolve(base, self.key))
        from groundling.security.certificates import CertificateError, check_files  # cryptography only for TLS configs

        try:
            check_files(resolved.ca, resolved.cert, resolved.key)
        except CertificateError as exc:
            raise ConfigError(f"bus.tls: {exc}") from None
        return resolved


@dataclasses.dataclass
class AuthConfig:
    """zenoh's user/password authentication: who we are, and (where we listen) whom we admit."""

    user: str
    password_file: str
    users_file: str | None = None  # "user:password" lines of the peers we admit; needed to listen off loopback

    def __post_init__(self) -> None:
        if not isinstance(self.user, str) or not USER_NAME.match(self.user):
            raise ConfigError(f"bus.auth.user must be letters, digits, '.', '@', '-' or '_', not {self.user!r}")
        self.password_file = typing.cast(str, _path("auth", "password_file", self.password_file))
        self.users_file = _path("auth", "users_file", self.users_file, optional=True)

    def resolved(self, base: Path) -> AuthConfig:
        """Paths made absolute from ``base`` (the config file's folder), each checked to exist."""
        users = _resolve(base, self.users_file) if self.users_file is not None else None
        return dataclasses.replace(self, password_file=_resolve(base, self.password_file), users_file=users)

    def password(self) -> str:
        """The password: the first line of ``password_file``."""
        try:
            text = Path(self.password_file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{self.password_file}: cannot read the bus password: {getattr(exc, 'strerror', None) or exc}") from None
        password = text.splitlines()[0].strip() if text.strip() else ""
        if not password:
            raise ConfigError(f"{self.password_file}: the bus password file is empty")
        return password


@dataclasses.dataclass
class BusConfig:
    """How the zenoh session is opened. The default is a loopback peer that finds others by scouting on this host."""

    mode: str = "peer"
    listen: list[str] = dataclasses.field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = dataclasses.field(default_factory=list)
    multicast_scouting: bool = True
    multicast_interface: str = LOOPBACK_INTERFACE  # "auto": zenoh's choice, i.e. the LAN
    tls: TlsConfig | None = None
    auth: AuthConfig | None = None
    acl: dict[str, list[str]] | None = None  # role -> certificate common names; see groundling.security.policy
    insecure: bool = False
    zenoh: dict[str, typing.Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ConfigError(f"bus.mode must be peer, client or router, not {self.mode!r}")
        for field in ("listen", "connect"):
            value = getattr(self, field)
            if not isinstance(value, list) or not all(isinstance(v, str) and "/" in v for v in value):
                raise ConfigError(f"bus.{field} must be a list of zenoh endpoints such as 'tcp/127.0.0.1:7447'")
        for field in ("multicast_scouting", "insecure"):
            if not isinstance(getattr(self, field), bool):
                raise ConfigError(f"bus.{field} must be true or false, not {getattr(self, field)!r}")
        if not isinstance(self.multicast_interface, str) or not self.multicast_interface.strip():
            raise ConfigError(f"bus.multicast_interface must be an interface name such as {LOOPBACK_INTERFACE!r} or 'auto'")
        if not isinstance(self.zenoh, dict) or not all(isinstance(k, str) for k in self.zenoh):
            raise ConfigError("bus.zenoh must map zenoh setting paths (such as 'scouting/timeout') to values")
        if isinstance(self.tls, dict):
            self.tls = _build(TlsConfig, self.tls, "bus.tls")
        if isinstance(self.auth, dict):
            self.auth = _build(AuthConfig, self.auth, "bus.auth")
        if self.tls is not None and not isinstance(self.tls, TlsConfig):
            raise ConfigError("bus.tls must be a mapping with ca, cert and key")
        if self.auth is not None and not isinstance(self.auth, AuthConfig):
            raise ConfigError("bus.auth must be a mapping with user and password_file")
        if self.acl is not None:
            from groundling.security.policy import check_roles  # the roles live with the rules made from them

            try:
                self.acl = check_roles(self.acl)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
            if self.tls is None:
                raise ConfigError("bus.acl names peers by their certificates, so it needs bus.tls")
        encrypted = [e for e in self.listen + self.connect if e.partition("/")[0].lower() in ("tls", "quic")]
        if encrypted and self.tls is None:
            raise ConfigError(f"bus endpoint {encrypted[0]!r} needs bus.tls (ca, cert, key)")

    def resolved(self, base: Path) -> BusConfig:
        """File paths made absolute from ``base`` (the config file's folder), each checked to exist."""
        return dataclasses.replace(self, tls=self.tls.resolved(base) if self.tls else None, auth=self.auth.resolved(base) if self.auth else None)


@dataclasses.dataclass
class Config:
    """Everything the runtime, the daemon and the CLI read from configuration."""

    robot: str = DEFAULT_ROBOT
    bus: BusConfig = dataclasses.field(default_factory=BusConfig)
    trees_path: list[str] = dataclasses.field(default_factory=list)
    tick_rate_hz: float = 30.0
    disable_plugins: list[str] = dataclasses.field(default_factory=list)
    plugins: dict[str, dict[str, typing.Any]] = dataclasses.field(default_factory=dict)  # per-plugin sections, each checked by its plugin
    source: str | None = None  # the file this came from, for messages

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not ROBOT_NAME.match(self.robot):
            raise ConfigError(f"robot must be letters, digits, '-' or '_', not {self.robot!r}")
        if not isinstance(self.plugins, dict) or not all(isinstance(v, dict) for v in self.plugins.values()):
            raise ConfigError("plugins must map a plugin name to a mapping of its settings")
        if isinstance(self.tick_rate_hz, bool) or not isinstance(self.tick_rate_hz, (int, float)) or self.tick_rate_hz < 0:
            raise ConfigError(f"tick_rate_hz must be a number >= 0 (0 ticks as fast as possible), not {self.tick_rate_hz!r}")

    def tree_dirs(self) -> list[Path]:
        """The configured tree folders, relative ones taken from the config file's folder."""
        base = Path(self.source).parent if self.source else Path.cwd()
        return [(base / Path(p).expanduser()).resolve() for p in self.trees_path]


def _build(cls: type, data: typing.Any, where: str) -> typing.Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping of settings, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "source"}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown setting {unknown[0]!r}; expected one of: {', '.join(sorted(fields))}")
    required = [name for name, f in fields.items() if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and name not in data]
    if required:
        raise ConfigError(f"{where}: missing setting {required[0]!r}")
    values = dict(data)
    if cls is Config and "bus" in values:
        values["bus"] = _build(BusConfig, values["bus"], f"{where}: bus")
    return cls(**values)


def load_config(path: str | Path | None) -> Config:
    """Read a config file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    path = Path(path)
    try:  # bounded, with the tree files' limits: a config may have been handed over from another machine
        data = read_yaml(path, max_bytes=MAX_CONFIG_BYTES, what="config")
    except TreeError as exc:
        raise ConfigError(f"{exc.file}: {exc.message}" if exc.line == 0 else str(exc)) from None
    data = plain(data)
    try:
        config = _build(Config, data or {}, str(path))
        config.bus = config.bus.resolved(path.parent)
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    except TypeError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    config.source = str(path)
    return config
