"""The one error a tree file can cause, located by file and line."""

from __future__ import annotations

import os
from pathlib import Path


def display_path(path: str | Path) -> str:
    """A path as a user would write it: relative to the working folder when inside it."""
    text = str(path)
    try:
        relative = os.path.relpath(text)
    except ValueError:  # another drive
        return text
    return text if relative.startswith("..") else relative


class TreeError(ValueError):
    """A tree that cannot be loaded. ``str()`` is one line: ``FILE:LINE: what was expected``."""

    def __init__(self, file: str | Path, line: int, message: str) -> None:
        self.file = display_path(file)
        self.line = line
        self.message = message
        super().__init__(f"{self.file}:{self.line}: {message}")
