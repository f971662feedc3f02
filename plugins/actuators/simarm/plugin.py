"""The simarm plugin: ``groundling arm``, the simulated arm driver process.

By default the driver listens on ``tcp/127.0.0.1:7447`` (with multicast
scouting on) so any groundling process on the machine finds it; a config file
moves it elsewhere (``bus.listen``), which is how arm and learner run on two
machines — with TLS, authentication and access control from ``groundling
security init`` (a listener off loopback without them is refused; see
docs/security.md). Driver settings live in the config's ``plugins: {simarm: ...}``
section (see :class:`~.settings.ArmSettings`).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import typing

from groundling import hookimpl
from groundling.bus.session import Bus
from groundling.config import BusConfig

if typing.TYPE_CHECKING:
    from groundling.runtime import Runtime

log = logging.getLogger("groundling.simarm")

DRIVER_ENDPOINT = "tcp/127.0.0.1:7447"


def driver_bus_config(bus: BusConfig) -> BusConfig:
    """The driver's bus: the configured one, listening on 7447 unless told otherwise (over TLS if it has ``tls``)."""
    if bus.listen == BusConfig().listen:
        endpoint = DRIVER_ENDPOINT.replace("tcp/", "tls/", 1) if bus.tls is not None else DRIVER_ENDPOINT
        return dataclasses.replace(bus, listen=[endpoint])
    return bus


def _run(args: argparse.Namespace, runtime: Runtime) -> int:
    # imported here so `groundling --help` and tree loading never pay for pybullet
    from groundling.cli.common import BadInput
    from groundling.plugins.actuators.simarm.driver import Driver
    from groundling.plugins.actuators.simarm.settings import ArmSettings
    from groundling.shutdown import stop_on_signals

    config = runtime.config
    try:
        settings = ArmSettings.from_mapping(config.plugins.get("simarm", {}))
        given = (("gui", args.gui or None), ("realtime", args.realtime or None), ("seed", args.seed), ("gripper", args.gripper))
        overrides = {k: v for k, v in given if v is not None}
        settings = dataclasses.replace(settings, **overrides)
    except (TypeError, ValueError) as exc:
        raise BadInput(f"{config.source or 'config'}: {exc}") from None
    try:
        bus = Bus(driver_bus_config(config.bus), config.robot).open()
    except ConnectionError as exc:
        raise BadInput(str(exc)) from None
    try:
        with stop_on_signals() as stop:
            Driver(bus, settings, stop).run()
    finally:
        bus.close()
    return 0


@hookimpl
def groundling_add_commands(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("arm", help="run the simulated arm driver (pybullet), publishing on the bus")
    p.add_argument("--gui", action="store_true", help="open pybullet's window (needs a display)")
    p.add_argument("--realtime", action="store_true", help="pace the physics clock to the wall clock")
    p.add_argument("--seed", type=int, default=None, help="seed of the sensor noise")
    p.add_argument("--gripper", default=None, help="what the arm carries: panda (Franka's hand, the default) or narrow (a narrow-fingered chess gripper)")
    p.set_defaults(func=_run)
