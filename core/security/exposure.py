"""Which endpoints reach beyond this host, and the refusal to open them in plain text.

Anyone who can reach a zenoh endpoint can publish arm commands and submit
tasks unless the link is encrypted and the peer authenticated. So a bus whose
endpoints (listen *or* connect) or multicast scouting reach past loopback is
refused when it opens, unless it has TLS (``tls/`` or ``quic/`` endpoints with
``bus.tls``) and user/password authentication (``bus.auth``, with a user
dictionary wherever it listens), or ``--insecure`` / ``bus.insecure: true``
says the user means it.

Connect endpoints count as well as listen ones: a plain ``tcp/`` connection to
another machine sends commands in the clear to whoever answers at that
address, and accepts whatever it sends back. Loopback is ``127.0.0.0/8``,
``::1`` and ``localhost``; ``0.0.0.0`` and ``[::]`` listen on every interface
and so are not loopback; any other host name is taken as remote (it is not
resolved: the name could resolve elsewhere tomorrow). Unix sockets and pipes
are local by nature.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import typing

__all__ = ["DOCS", "Exposure", "InsecureBus", "endpoint_host", "exposures", "is_local_endpoint", "is_loopback_host", "missing_protection", "refusal"]

DOCS = "docs/security.md"
LOCAL_PROTOCOLS = frozenset({"unixsock-stream", "unixpipe"})
SECURE_PROTOCOLS = frozenset({"tls", "quic"})
LOOPBACK_INTERFACES = frozenset({"lo", "lo0"})


class InsecureBus(ConnectionError):
    """A bus that would reach the network without TLS and authentication; the message is one line."""


Role = typing.Literal["listen", "connect", "scouting"]


@dataclasses.dataclass(frozen=True)
class Exposure:
    """One way the bus reaches past this host: ``what`` is an endpoint or the scouting interface."""

    what: str
    role: Role
    protocol: str


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """``(protocol, host)`` of a zenoh endpoint such as ``tcp/[::1]:7447#iface=lo``; host without brackets."""
    protocol, _, address = endpoint.partition("/")
    address = address.split("?", 1)[0].split("#", 1)[0]
    if address.startswith("["):
        host = address[1 : address.find("]")] if "]" in address else address[1:]
    else:
        host = address.rsplit(":", 1)[0] if ":" in address else address
    return protocol.lower(), host


def is_loopback_host(host: str) -> bool:
    """``127.0.0.0/8``, ``::1`` or ``localhost`` (``0.0.0.0`` and ``::`` are every interface, not loopback)."""
    if host.lower() in ("localhost", "localhost."):
        return True
    try:
        return ipaddress.ip_address(host.split("%", 1)[0]).is_loopback
    except ValueError:
        return False


def is_local_endpoint(endpoint: str) -> bool:
    """True for an endpoint only this host can reach."""
    protocol, host = endpoint_host(endpoint)
    return protocol in LOCAL_PROTOCOLS or is_loopback_host(host)


def _endpoint_list(value: typing.Any) -> list[str]:
    """zenoh's endpoints setting (a list, or a mapping of mode to list) as one list."""
    if isinstance(value, dict):
        return [e for v in value.values() for e in _endpoint_list(v)]
    if isinstance(value, list):
        return [e for e in value if isinstance(e, str)]
    return []


def exposures(listen: typing.Any, connect: typing.Any, scouting_interface: str | None) -> list[Exposure]:
    """Everything that reaches past this host: remote endpoints, and multicast scouting off loopback.

    ``scouting_interface`` is ``None`` when multicast scouting is off.
    """
    sides: tuple[tuple[Role, typing.Any], ...] = (("listen", listen), ("connect", connect))
    found = [Exposure(e, role, endpoint_host(e)[0]) for role, endpoints in sides for e in _endpoint_list(endpoints) if not is_local_endpoint(e)]
    if scouting_interface is not None and scouting_interface not in LOOPBACK_INTERFACES:
        where = "every interface" if scouting_interface in ("", "auto") else f"interface {scouting_interface}"
        found.append(Exposure(f"multicast scouting on {where}", "scouting", "udp"))
    return found


def missing_protection(exposure: Exposure, *, tls: bool, auth: bool, users: bool) -> list[str]:
    """What ``exposure`` lacks to be allowed without ``--insecure`` (empty: it is protected).

    ``tls``: the bus has ``bus.tls``; ``auth``: it has ``bus.auth``; ``users``:
    that has a ``users_file`` (a listener must check who connects).
    """
    missing = []
    if exposure.role != "scouting" and exposure.protocol not in SECURE_PROTOCOLS:
        missing.append(f"plain {exposure.protocol}")
    if not tls:
        missing.append("no bus.tls")
    if not auth:
        missing.append("no bus.auth")
    elif exposure.role == "listen" and not users:
        missing.append("no bus.auth.users_file to check who connects")
    return missing


VERBS = {"listen": "to listen on", "connect": "to connect to", "scouting": ""}


def refusal(exposure: Exposure, missing: str) -> str:
    """The one-line reason a bus is refused; ``missing`` says what protection is absent."""
    what = f"{VERBS[exposure.role]} {exposure.what}".strip()
    return (
        f"refusing {what}: it reaches beyond this host with {missing}, so anyone on the network could command "
        f"the robot; use the configs of `groundling security init DIR`, or pass --insecure (see {DOCS})"
    )
