"""Writing secrets: atomically, owner-only, and never over an existing file unless asked.

A private key or password file goes through :mod:`groundling.atomic`: a
temporary file in the same folder, owner-only from the start (so the secret is
never readable by others even for a moment), synced, given its final mode and
renamed into place: a crash leaves the old file or the new one, never half of
either. :func:`refuse_existing` is checked for a whole set of files
*before* any is written, so ``groundling security init`` without ``--force``
either writes everything or nothing.
"""

from __future__ import annotations

import typing
from pathlib import Path

from groundling import atomic

__all__ = ["PRIVATE", "PUBLIC", "refuse_existing", "write_atomically"]

PRIVATE = 0o600  # keys, passwords, the user dictionary
PUBLIC = 0o644  # certificates and configs: nothing secret in them


def refuse_existing(paths: typing.Iterable[Path]) -> None:
    """Raise :class:`FileExistsError` naming the first of ``paths`` that exists."""
    for path in paths:
        if path.exists() or path.is_symlink():
            raise FileExistsError(f"{path} exists; pass --force to replace it")


def write_atomically(path: Path, data: bytes, mode: int = PRIVATE) -> None:
    """Write ``data`` to ``path`` with permissions ``mode``: temp file (owner-only from the start), fsync, rename."""
    atomic.write_bytes(path, data, permissions=mode)
