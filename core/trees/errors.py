"""The one error a tree file can cause, located by file and line.

A tree may name a file it should not (``/etc/passwd``), and its error can travel
to every subscriber of a task event, so errors say what was expected and quote
the file only in short clips (:func:`quote`), never a whole value; the message
is always a single line.
"""

from __future__ import annotations

import os
import typing
from pathlib import Path

QUOTE_LIMIT = 40
"""The most characters of a file's text an error quotes."""
MESSAGE_LIMIT = 400
"""The longest message a :class:`TreeError` carries (messages are ours; this is a backstop)."""


def display_path(path: str | Path) -> str:
    """A path as a user would write it: relative to the working folder when inside it; ``<inline>`` names as they are."""
    text = str(path)
    if text.startswith("<") and text.endswith(">"):  # not a path: an inline tree's origin
        return text
    try:
        relative = os.path.relpath(text)
    except ValueError:  # another drive
        return text
    return text if relative.startswith("..") else relative


def quote(value: typing.Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` clipped to about ``limit`` characters with ``...``; never the whole of a long value."""
    if isinstance(value, (str, bytes)) and len(value) > limit:
        return repr(value[:limit]) + "..."
    if isinstance(value, (dict, list, tuple, set)):
        text = repr(type(value)()) if not value else f"{type(value).__name__} of {len(value)}"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def one_line(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` with line breaks folded to spaces and clipped to ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


class TreeError(ValueError):
    """A tree that cannot be loaded. ``str()`` is one line: ``FILE:LINE: what was expected``."""

    def __init__(self, file: str | Path, line: int, message: str) -> None:
        self.file = display_path(file).replace("\n", "\\n")
        self.line = line
        self.message = one_line(message)
        super().__init__(f"{self.file}:{self.line}: {self.message}")
