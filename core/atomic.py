"""Atomic saves: a reader sees the old file (or model folder) or the new one, never half of one.

A model or data file written in place can be read half-written by another
process, or left half-written by a crash or a full disk, and a model that is a
folder of files (the RCL parser's ``model.json`` + ``weights.npz``) can be read
with a new header and old weights. Every writer of models and data therefore
goes through this module:

* :func:`atomic_open` (and :func:`write_bytes` / :func:`write_text`): the data
  goes to a temporary file in the destination's own folder (so the rename never
  crosses file systems), is flushed and ``fsync``-ed, then ``os.replace``-d over
  the destination, and the folder is ``fsync``-ed so the rename itself is durable;
* :func:`atomic_directory`: a whole folder is written as a temporary sibling,
  every file in it synced, then swapped in: the old folder is renamed away, the
  new one renamed in, the old one removed. An existing destination holding
  files the writer does not write is never replaced, so saving into a folder of
  other things cannot delete them;
* :func:`read_folder`: a reader opens a folder's files one after another, so a
  swap between two opens would hand it the old header and the new weights.
  It reads, then checks that the folder is still the one it started with
  (same device and inode) and reads again if not (a failed read during a swap
  is retried the same way), so it returns one model, never a mix.

A failure leaves the destination as it was and removes the temporary; the
errors are the ``OSError`` the file system raised. Permissions are those a plain
``open`` would give (the umask's), or the replaced file's own, or what the
caller asks for (``permissions=0o600`` for a secret): the temporary is created
owner-only, so a secret is never readable by others even for a moment.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
import typing
import uuid
from pathlib import Path

__all__ = ["atomic_directory", "atomic_open", "fsync_directory", "read_folder", "write_bytes", "write_text"]

T = typing.TypeVar("T")
_READ_ATTEMPTS = 5


def _read_umask() -> int:
    mask = os.umask(0o022)  # the only way to read it; set back at once (at import, before threads write files)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _mode_for(target: Path, default: int, permissions: int | None) -> int:
    """The mode a new file or folder at ``target`` gets: asked for, else the old one's, else ``default`` less the umask."""
    if permissions is not None:
        return permissions
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return default & ~_UMASK


def fsync_directory(path: str | os.PathLike[str]) -> None:
    """Make a rename in folder ``path`` durable (a no-op where folders cannot be opened, as on Windows)."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on a folder; the data itself is synced
        pass
    finally:
        os.close(fd)


def _parent(path: Path) -> Path:
    parent = path.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    return parent


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str], mode: str = "wb", *, encoding: str | None = None, permissions: int | None = None
) -> typing.Iterator[typing.IO[typing.Any]]:
    """A file object to write ``path``'s new content to; it replaces ``path`` only when the block ends without error.

    ``mode`` is ``"wb"`` or ``"w"`` (text, UTF-8 unless ``encoding`` says otherwise);
    ``permissions`` (e.g. ``0o600``) overrides the file mode.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode 'w' or 'wb', not {mode!r}")
    target = Path(path)
    parent = _parent(target)
    fd, temporary = tempfile.mkstemp(dir=parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        stream: typing.IO[typing.Any] = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline="") if mode == "w" else os.fdopen(fd, "wb")
        with stream as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(temporary, _mode_for(target, 0o666, permissions))
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    fsync_directory(parent)


def write_bytes(path: str | os.PathLike[str], data: bytes, *, permissions: int | None = None) -> None:
    """Replace ``path`` with ``data`` atomically (``permissions``: see :func:`atomic_open`)."""
    with atomic_open(path, "wb", permissions=permissions) as f:
        f.write(data)


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Replace ``path`` with ``text`` atomically (written as given: no newline translation)."""
    with atomic_open(path, "w", encoding=encoding) as f:
        f.write(text)


def _sync_tree(folder: Path) -> None:
    """fsync every file and folder under ``folder`` (files its writer wrote with plain ``open``)."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_directory(root)


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike[str], *, replaces: typing.Collection[str] | None = None) -> typing.Iterator[Path]:
    """A fresh folder to write ``path``'s new content into; swapped in as a whole when the block ends without error.

    ``replaces`` names the entries an existing ``path`` may hold (the files the
    writer writes; None means whatever the new folder holds): an existing folder
    with anything else in it, or an existing file, is left alone and
    ``FileExistsError`` raised before anything is written.
    """
    target = Path(os.path.abspath(path))  # "." or "out/" name the folder itself
    parent = _parent(target)
    if target.is_symlink():  # swapping would replace the link, not the folder it points to
        raise FileExistsError(errno.EEXIST, "is a symbolic link; not replacing it (save to the folder it points to)", str(target))
    if target.exists() and not target.is_dir():
        raise FileExistsError(errno.EEXIST, "exists and is not a folder; not replacing it", str(target))
    temporary = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.", suffix=".new"))
    try:
        yield temporary
        allowed = set(os.listdir(temporary)) if replaces is None else set(replaces)
        if target.is_dir():
            others = sorted(set(os.listdir(target)) - allowed)
            if others:
                raise FileExistsError(errno.EEXIST, f"holds other files ({', '.join(others[:3])}); not replacing it", str(target))
        _sync_tree(temporary)
        os.chmod(temporary, _mode_for(target, 0o777, None))
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    _swap_in(temporary, target, parent)


def _swap_in(new: Path, target: Path, parent: Path) -> None:
    """Rename ``target`` away (if present), ``new`` in, then remove the old folder."""
    old = parent / f".{target.name}.{uuid.uuid4().hex[:12]}.old"
    moved = False
    try:
        if target.exists():
            os.rename(target, old)
            moved = True
        os.rename(new, target)
    except BaseException:
        if moved and not target.exists():
            os.rename(old, target)  # put the old model back
        shutil.rmtree(new, ignore_errors=True)
        raise
    fsync_directory(parent)
    if moved:
        shutil.rmtree(old, ignore_errors=True)


def _identity(path: str | os.PathLike[str]) -> tuple[int, int] | None:
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino


def read_folder(path: str | os.PathLike[str], read: typing.Callable[[], T]) -> T:
    """``read()`` (which reads files in folder ``path``), repeated until no swap of the folder happened during it.

    A failure of ``read`` while the folder was not swapped is raised as it is;
    a folder swapped during every one of several attempts is a ``ValueError``.
    """
    for attempt in range(_READ_ATTEMPTS):
        before = _identity(path)
        try:
            result = read()
        except Exception:
            if attempt + 1 < _READ_ATTEMPTS and _identity(path) != before:
                continue
            raise
        if before is not None and _identity(path) == before:
            return result
    raise ValueError(f"{os.fspath(path)}: the folder was replaced while it was read, {_READ_ATTEMPTS} times running")
