"""The zenoh session wrapper every part of groundling reuses.

:class:`Bus` opens one zenoh session from a :class:`~groundling.config.BusConfig`
(peer mode on loopback with multicast scouting confined to this host by
default, so processes on one machine find each other with no router and
nothing is offered to the network), adds TLS, authentication and access
control when the config has them, refuses to open a bus that reaches past
loopback without them (see :mod:`groundling.security.exposure`), scopes every key under
``groundling/<robot>/``, and guards every callback: a handler that raises, or a
message that does not decode, is counted and logged once per kind and then
dropped, so no bad peer can stop a process.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import re
import threading
import time
import typing

import zenoh

from groundling.bus import keys
from groundling.bus.codec import DEFAULT_MAX_BYTES, MessageError, decode
from groundling.config import DEFAULT_ROBOT, LOOPBACK_INTERFACE, BusConfig, ConfigError
from groundling.security import exposure
from groundling.security.policy import access_control

log = logging.getLogger("groundling.bus")

T = typing.TypeVar("T")
Handler = typing.Callable[[str, bytes], None]


def _security_settings(bus: BusConfig, robot: str) -> dict[str, typing.Any]:
    """zenoh settings for TLS (mutual), user/password and access control, as the config asks."""
    settings: dict[str, typing.Any] = {}
    if bus.tls is not None:
        settings["transport/link/tls"] = {
            "root_ca_certificate": bus.tls.ca,
            "listen_certificate": bus.tls.cert,
            "listen_private_key": bus.tls.key,
            "connect_certificate": bus.tls.cert,
            "connect_private_key": bus.tls.key,
            "enable_mtls": True,  # both ends present a certificate signed by the deployment's CA
            "verify_name_on_connect": bus.tls.verify_name,
        }
    if bus.auth is not None:
        usrpwd: dict[str, typing.Any] = {"user": bus.auth.user, "password": bus.auth.password()}
        if bus.auth.users_file is not None:
            usrpwd["dictionary_file"] = bus.auth.users_file
        settings["transport/auth/usrpwd"] = usrpwd
    if bus.acl is not None:
        settings["access_control"] = access_control(robot, bus.acl)
    return settings


def zenoh_config(bus: BusConfig, robot: str = DEFAULT_ROBOT) -> zenoh.Config:
    """Translate our settings into a zenoh configuration (``robot`` scopes the access control rules).

    Raw ``bus.zenoh`` settings are applied last, so they override ours.
    """
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(bus.mode))
    config.insert_json5("listen/endpoints", json.dumps(bus.listen))
    config.insert_json5("connect/endpoints", json.dumps(bus.connect))
    config.insert_json5("scouting/multicast/enabled", json.dumps(bus.multicast_scouting))
    if bus.multicast_scouting and bus.multicast_interface != "auto":
        config.insert_json5("scouting/multicast/interface", json.dumps(bus.multicast_interface))
        if bus.multicast_interface == LOOPBACK_INTERFACE:
            config.insert_json5("scouting/multicast/ttl", "0")  # the packets never leave this host
    for path, value in {**_security_settings(bus, robot), **bus.zenoh}.items():
        config.insert_json5(path, json.dumps(value))
    return config


def _one_line(message: str) -> str:
    """A zenoh error as one line, without the Rust source locations it appends."""
    message = re.sub(r"\s+at \S+\.rs:\d+\.?", "", " ".join(message.split()))
    return message.strip() or "unknown error"


def _setting(config: zenoh.Config, path: str) -> typing.Any:
    try:
        return json.loads(config.get_json(path))
    except (zenoh.ZError, ValueError):
        return None


def check_exposure(bus: BusConfig, config: zenoh.Config) -> None:
    """Refuse (:class:`~groundling.security.exposure.InsecureBus`) a bus that reaches past loopback unprotected.

    The endpoints are read back from the final zenoh configuration, so raw
    ``bus.zenoh`` overrides are judged too. With ``bus.insecure`` the bus
    opens, with one warning.
    """
    mode = _setting(config, "mode") or bus.mode
    listen, connect = _setting(config, "listen/endpoints"), _setting(config, "connect/endpoints")
    if isinstance(listen, dict):  # zenoh's per-mode defaults: only this mode's apply
        listen = listen.get(mode, [])
    scouting = bool(_setting(config, "scouting/multicast/enabled"))
    interface = _setting(config, "scouting/multicast/interface") if scouting else None
    found = exposure.exposures(listen, connect, (interface or "auto") if scouting else None)
    if not found:
        return
    if bus.insecure:
        log.warning("insecure bus: %s reach(es) beyond this host without protection (--insecure / bus.insecure)", ", ".join(e.what for e in found))
        return
    for item in found:
        missing = exposure.missing_protection(
            item, tls=bus.tls is not None, auth=bus.auth is not None, users=bus.auth is not None and bus.auth.users_file is not None
        )
        if missing:
            raise exposure.InsecureBus(exposure.refusal(item, ", ".join(missing)))


class Bus:
    """One zenoh session, scoped to a robot's keys. Use as a context manager."""

    def __init__(self, config: BusConfig | None = None, robot: str = "gambit", *, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.config = config or BusConfig()
        self.robot = robot
        self.max_bytes = max_bytes
        self.dropped: collections.Counter[str] = collections.Counter()
        self._logged: set[str] = set()
        self._lock = threading.Lock()
        self._session: zenoh.Session | None = None
        self._entities: list[typing.Any] = []

    # -- lifecycle -----------------------------------------------------------

    def open(self) -> Bus:
        """Open the session (idempotent).

        Raises :class:`ConnectionError` with a one-line reason: the session
        cannot open, a secret cannot be read, or the bus would reach past
        loopback without TLS and authentication
        (:class:`~groundling.security.exposure.InsecureBus`).
        """
        if self._session is None:
            try:
                config = zenoh_config(self.config, self.robot)
            except ConfigError as exc:
                raise ConnectionError(str(exc)) from None
            except zenoh.ZError as exc:
                raise ConnectionError(f"invalid zenoh settings: {exc}") from None
            check_exposure(self.config, config)
            try:
                self._session = zenoh.open(config)
            except zenoh.ZError as exc:
                raise ConnectionError(f"cannot open the zenoh session: {_one_line(str(exc))}") from None
        return self

    def close(self) -> None:
        """Undeclare everything this bus declared and close the session."""
        for entity in reversed(self._entities):
            with contextlib.suppress(Exception):  # already gone with the session
                entity.undeclare()
        self._entities.clear()
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> Bus:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def session(self) -> zenoh.Session:
        """The underlying zenoh session, for what this wrapper does not cover."""
        return self.open()._session  # type: ignore[return-value]

    def key(self, suffix: str) -> str:
        """``groundling/<robot>/<suffix>``."""
        return keys.key(self.robot, suffix)

    # -- errors --------------------------------------------------------------

    def drop(self, kind: str, detail: str) -> None:
        """Count a dropped message; log the first of each kind only."""
        with self._lock:
            self.dropped[kind] += 1
            first = kind not in self._logged
            self._logged.add(kind)
        if first:
            log.warning("dropped a message (%s); further %s messages are counted, not logged", detail, kind)

    def _guard(self, handler: Handler) -> typing.Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            try:
                handler(str(sample.key_expr), sample.payload.to_bytes())
            except MessageError as exc:
                self.drop(exc.kind, str(exc))
            except Exception as exc:
                self.drop("handler-error", f"handler for {sample.key_expr} raised {type(exc).__name__}: {exc}")

        return callback

    # -- publish / subscribe ---------------------------------------------------

    def put(self, suffix: str, payload: bytes) -> None:
        """Publish one payload on ``groundling/<robot>/<suffix>``."""
        self.session.put(self.key(suffix), payload)

    def publisher(self, suffix: str) -> zenoh.Publisher:
        """A declared publisher, cheaper than :meth:`put` for streams."""
        pub = self.session.declare_publisher(self.key(suffix))
        self._entities.append(pub)
        return pub

    def subscribe(self, suffix: str, handler: Handler) -> zenoh.Subscriber:
        """Call ``handler(key, payload)`` for each sample on the key expression."""
        sub = self.session.declare_subscriber(self.key(suffix), self._guard(handler))
        self._entities.append(sub)
        return sub

    def subscribe_messages(self, suffix: str, cls: type[T], handler: typing.Callable[[str, T], None]) -> zenoh.Subscriber:
        """Like :meth:`subscribe`, decoding each payload as ``cls``; bad ones are dropped."""
        return self.subscribe(suffix, lambda k, payload: handler(k, decode(payload, cls, max_bytes=self.max_bytes)))

    # -- queries -------------------------------------------------------------

    def queryable(self, suffix: str, handler: typing.Callable[[str, bytes], list[tuple[str, bytes]]]) -> zenoh.Queryable:
        """Answer queries on a key expression: ``handler(key, payload)`` returns (key, reply) pairs."""

        def callback(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                replies = handler(str(query.key_expr), payload)
            except Exception as exc:
                self.drop("handler-error", f"query handler for {query.key_expr} raised {type(exc).__name__}: {exc}")
                return
            for reply_key, reply in replies:
                try:
                    query.reply(reply_key, reply)
                except zenoh.ZError as exc:
                    self.drop("reply-error", f"cannot reply on {reply_key}: {exc}")

        q = self.session.declare_queryable(self.key(suffix), callback)
        self._entities.append(q)
        return q

    def query(self, suffix: str, payload: bytes = b"", *, timeout: float = 2.0, wait_for_answer: float = 0.0) -> list[tuple[str, bytes]]:
        """Query a key expression and collect the replies.

        With ``wait_for_answer`` > 0 the query is repeated until someone answers
        or that many seconds pass: a peer that has just started may not have
        discovered the answerer yet.
        """
        deadline = time.monotonic() + wait_for_answer
        while True:
            replies = [
                (str(reply.ok.key_expr), reply.ok.payload.to_bytes())
                for reply in self.session.get(self.key(suffix), payload=payload or None, timeout=timeout)
                if reply.ok is not None
            ]
            if replies or time.monotonic() >= deadline:
                return replies
            time.sleep(0.1)
