"""Progress bars on standard error, for long work (training, evaluation).

A bar redraws in place on a terminal and prints a line every tenth of the
way otherwise (CI logs stay readable). Standard output is never touched, so a
command's last line of JSON stays the last line.
"""

from __future__ import annotations

import sys
import time
import typing

T = typing.TypeVar("T")


class Progress:
    """``with Progress(total, "training") as bar: ... bar.advance()``."""

    def __init__(self, total: int, label: str, stream: typing.TextIO | None = None, width: int = 30) -> None:
        self.total = max(1, total)
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.done = 0
        self.started = time.monotonic()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done = min(self.total, self.done + n)
        fraction = self.done / self.total
        if self._tty:
            filled = int(fraction * self.width)
            bar = "#" * filled + "." * (self.width - filled)
            self.stream.write(f"\r{self.label} [{bar}] {self.done}/{self.total} {self._eta(fraction)} {note}".rstrip() + " ")
            self.stream.flush()
        elif int(fraction * 10) > self._last_decile:
            self._last_decile = int(fraction * 10)
            self.stream.write(f"{self.label}: {self.done}/{self.total} {self._eta(fraction)} {note}".rstrip() + "\n")
            self.stream.flush()

    def _eta(self, fraction: float) -> str:
        elapsed = time.monotonic() - self.started
        if fraction <= 0 or fraction >= 1:
            return f"{elapsed:.0f}s"
        return f"{elapsed:.0f}s, ~{elapsed * (1 - fraction) / fraction:.0f}s left"

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


def track(items: typing.Sequence[T], label: str) -> typing.Iterator[T]:
    """Iterate with a progress bar."""
    with Progress(len(items), label) as bar:
        for item in items:
            yield item
            bar.advance()
