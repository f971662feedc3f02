"""The embedded default: one command, no set-up, and nothing offered to the network.

Default buses listen on an ephemeral loopback port and find each other by
multicast scouting confined to the loopback interface with TTL 0; the arm
driver listens on tcp/127.0.0.1:7447 (tls/ when the config has TLS).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
import uuid
from pathlib import Path

import pytest

from groundling.bus.session import Bus, zenoh_config
from groundling.config import LOOPBACK_INTERFACE, BusConfig, TlsConfig
from groundling.plugins.actuators.simarm.plugin import driver_bus_config


def _get(config, path: str):
    return json.loads(config.get_json(path))


def test_the_default_bus_is_a_loopback_peer_scouting_only_on_this_host():
    config = zenoh_config(BusConfig())
    assert _get(config, "mode") == "peer"
    assert _get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"] and _get(config, "connect/endpoints") == []
    assert _get(config, "scouting/multicast/enabled") is True
    assert _get(config, "scouting/multicast/interface") == LOOPBACK_INTERFACE
    assert _get(config, "scouting/multicast/ttl") == 0
    assert _get(config, "access_control/enabled") in (None, False)  # nothing to configure for the embedded default


def test_multicast_interface_auto_leaves_the_choice_to_zenoh():
    config = zenoh_config(BusConfig(multicast_interface="auto", insecure=True))
    assert _get(config, "scouting/multicast/interface") is None and _get(config, "scouting/multicast/ttl") is None


def _listening_addresses(pid: int) -> list[str]:
    """Local addresses of the TCP sockets process ``pid`` listens on (Linux /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("tcp", "tcp6"):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                found.append(fields[1].split(":")[0])
    return found


def _is_loopback_hex(address: str) -> bool:
    if len(address) == 8:  # IPv4, little-endian hex: 0100007F is 127.0.0.1
        return address[-2:] == "7F"
    return address in ("00000000000000000000000001000000", "0000000000000000FFFF00000100007F") or address.endswith("0100007F")


def test_two_default_buses_find_each_other_and_listen_only_on_loopback():
    robot = f"defaults-{uuid.uuid4().hex[:8]}"
    got: list[bytes] = []
    with Bus(BusConfig(), robot) as a, Bus(BusConfig(), robot) as b:
        a.subscribe("event/hello", lambda _k, payload: got.append(payload))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:  # scouting takes a moment; keep saying it
            b.put("event/hello", b"hi")
            time.sleep(0.1)
        if sys.platform.startswith("linux"):
            listening = _listening_addresses(os.getpid())
            assert listening and all(_is_loopback_hex(address) for address in listening), listening
    assert got and got[0] == b"hi", "two default buses on one machine did not find each other by scouting"


def test_the_driver_listens_on_7447_by_default_and_over_tls_when_configured(tmp_path):
    assert driver_bus_config(BusConfig()).listen == ["tcp/127.0.0.1:7447"]
    tls = TlsConfig(ca="ca.pem", cert="arm.pem", key="arm.key")
    assert driver_bus_config(BusConfig(tls=tls)).listen == ["tls/127.0.0.1:7447"]
    chosen = BusConfig(listen=["tcp/127.0.0.1:9000"])
    assert driver_bus_config(chosen).listen == ["tcp/127.0.0.1:9000"]


@pytest.mark.parametrize("field, value", [("multicast_scouting", "yes"), ("multicast_interface", ""), ("listen", ["7447"])])
def test_bad_bus_defaults_are_refused(field, value):
    from groundling.config import ConfigError

    with pytest.raises(ConfigError, match=f"bus.{field}"):
        dataclasses.replace(BusConfig(), **{field: value})
