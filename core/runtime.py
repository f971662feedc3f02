"""The runtime: configuration, plugins and (lazily) the bus, handed to every behaviour.

Behaviours receive it as ``setup(runtime=...)`` and reach services through it
(``runtime.say``, ``runtime.ask``, ``runtime.parse``, ``runtime.bus``), so
no behaviour needs to know which plugin provides a service.
"""

from __future__ import annotations

import logging
import sys
import threading
import typing
from collections.abc import Iterable
from concurrent.futures import Future

from groundling.bus.session import Bus
from groundling.config import Config
from groundling.hookspecs import ParseResult
from groundling.plugin_manager import PluginManager, disabled_from_env

if typing.TYPE_CHECKING:
    from groundling.beliefs import Belief

log = logging.getLogger("groundling.runtime")

T = typing.TypeVar("T")


class Runtime:
    """One process's view of groundling. Create with :meth:`create`; close when done."""

    def __init__(self, config: Config, plugins: PluginManager) -> None:
        self.config = config
        self.plugins = plugins
        self._bus: Bus | None = None
        self._lock = threading.Lock()
        self._shared: dict[str, typing.Any] = {}
        self._lent: set[str] = set()  # keys of objects the runtime shares but does not own (see lend)

    @classmethod
    def create(cls, config: Config | None = None, disable: Iterable[str] = (), discover: bool = True) -> Runtime:
        """Discover plugins, minus those disabled by config, environment or ``disable``."""
        config = config or Config()
        disabled = set(config.disable_plugins) | disabled_from_env() | set(disable)
        plugins = PluginManager(disabled)
        if discover:
            plugins.discover()
        return cls(config, plugins)

    @property
    def bus(self) -> Bus:
        """The zenoh session, opened on first use."""
        with self._lock:
            if self._bus is None:
                self._bus = Bus(self.config.bus, self.config.robot).open()
            return self._bus

    def shared(self, key: str, factory: typing.Callable[[], T]) -> T:
        """One object per runtime for ``key``, made by ``factory`` on first use (e.g. an arm client).

        Behaviours of one plugin share a connection this way; objects with a
        ``close()`` are closed with the runtime, before the bus.
        """
        with self._lock:
            if key not in self._shared:
                self._shared[key] = None  # reserve: the factory may use the bus (which takes the lock)
            elif self._shared[key] is not None:
                return typing.cast(T, self._shared[key])
        value = factory()
        with self._lock:
            self._shared[key] = value
        return value

    def lend(self, key: str, value: T) -> T:
        """Share ``value`` under ``key`` without owning it: :meth:`close` leaves it open.

        For an object that outlives this runtime, such as a simulation's arm
        client handed to one runtime per game: the lender closes it.
        """
        with self._lock:
            self._shared[key] = value
            self._lent.add(key)
        return value

    def close(self) -> None:
        """Close shared objects (not the lent ones), then the bus if it was opened."""
        with self._lock:
            shared = [v for k, v in self._shared.items() if k not in self._lent]
            self._shared, self._lent = {}, set()
        for value in reversed(shared):
            close = getattr(value, "close", None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # closing must go on for the rest
                    log.warning("closing %r failed: %s", value, exc)
        with self._lock:
            if self._bus is not None:
                self._bus.close()
                self._bus = None

    def __enter__(self) -> Runtime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- services through plugins -------------------------------------------------

    def say(self, text: str) -> None:
        """Say ``text`` through every dialogue plugin; standard error if there is none."""
        if not self.plugins.implements("groundling_say"):
            print(f"say: {text}", file=sys.stderr, flush=True)
            return
        self.plugins.call("groundling_say", text=text)

    def ask(self, prompt: str) -> Future[str] | None:
        """Ask through the first dialogue plugin that answers; ``None`` if none can."""
        return self.plugins.call_first("groundling_ask", prompt=prompt)

    def parse(self, text: str, target: str, nbest: int = 1) -> list[ParseResult]:
        """Readings of ``text`` in ``target`` from the first parser plugin for it."""
        return list(self.plugins.call_first("groundling_parse", text=text, target=target, nbest=nbest) or [])

    def belief_types(self) -> dict[str, type[Belief]]:
        """Belief classes the usable plugins announce (``groundling_beliefs``), keyed by kind; each was registered for decoding when its plugin loaded."""
        return self.plugins.beliefs()

    def behaviours(self) -> dict[str, typing.Any]:
        """Registered behaviours, keyed as trees name them."""
        return self.plugins.behaviours()
