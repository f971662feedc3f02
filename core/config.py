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
      zenoh: {"transport/link/tx/lease": 5000}   # raw zenoh settings, key path -> value
"""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path

import yaml

ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
DEFAULT_ROBOT = "gambit"


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is one line naming the file."""


@dataclasses.dataclass
class BusConfig:
    """How the zenoh session is opened. The default is a loopback peer that finds others by scouting."""

    mode: str = "peer"
    listen: list[str] = dataclasses.field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = dataclasses.field(default_factory=list)
    multicast_scouting: bool = True
    zenoh: dict[str, typing.Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ConfigError(f"bus.mode must be peer, client or router, not {self.mode!r}")
        for field in ("listen", "connect"):
            value = getattr(self, field)
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ConfigError(f"bus.{field} must be a list of zenoh endpoints such as 'tcp/127.0.0.1:7447'")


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
    values = dict(data)
    if cls is Config and "bus" in values:
        values["bus"] = _build(BusConfig, values["bus"], f"{where}: bus")
    return cls(**values)


def load_config(path: str | Path | None) -> Config:
    """Read a config file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{line}: invalid YAML: {getattr(exc, 'problem', exc)}") from None
    try:
        config = _build(Config, data or {}, str(path))
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    except TypeError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    config.source = str(path)
    return config
