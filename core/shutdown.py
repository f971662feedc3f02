"""Turning Ctrl-C and SIGTERM into a stop event that tick loops watch.

A behaviour tree must never be killed mid-tick: the loop finishes its tick,
stops the root (so every running behaviour's ``terminate`` runs), shuts the
tree down and only then exits. Signal handlers therefore only set an event.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import typing


@contextlib.contextmanager
def stop_on_signals(signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> typing.Iterator[threading.Event]:
    """Yield an event set by any of ``signals``; restore the old handlers afterwards."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop  # signals are only delivered to the main thread
        return
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum: int, frame: object) -> None:
        stop.set()

    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
