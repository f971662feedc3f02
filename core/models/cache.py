"""Cache-or-train: the shipped model if this code reads it, else a cached one, else one trained now and cached.

A plugin with a default model (the RCL parser, the attribute parser) ships it
under data/models. When the code's model version moves on, or nothing is
shipped, the plugin must still answer: it trains on the shipped data once and
keeps the result under ``$XDG_CACHE_HOME/groundling/models`` (``~/.cache`` by
default), in a file named by a digest of everything the model depends on (the
data's bytes, the learner's format, version and parameters), so a changed
corpus or learner never reuses a stale cache. What was used, and why a
shipped or cached file was passed over, is one line on standard error.

The module holds :func:`load_or_train`, :func:`cache_path` and :func:`file_digest`.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import typing
from pathlib import Path

__all__ = ["cache_path", "file_digest", "load_or_train"]


class Saves(typing.Protocol):
    def save(self, path: str | os.PathLike[str]) -> None: ...


M = typing.TypeVar("M", bound=Saves)


def cache_path(name: str, key: typing.Mapping[str, typing.Any]) -> Path:
    """``$XDG_CACHE_HOME/groundling/models/<name>-<digest of key>.npz``; ``key`` is JSON-able."""
    digest = hashlib.sha256(json.dumps(dict(key), sort_keys=True, default=str).encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "groundling" / "models" / f"{name}-{digest}.npz"


def file_digest(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of a file's bytes (for a cache key or a model's record of its training data)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_or_train(
    load: typing.Callable[[Path], M],
    train: typing.Callable[[], M],
    *,
    name: str,
    key: typing.Mapping[str, typing.Any],
    shipped: Path | None = None,
    log: typing.TextIO | None = None,
) -> M:
    """The model at ``shipped`` if ``load`` reads it; else the cached one for ``key``; else ``train()``, saved to the cache.

    ``load`` raises ValueError for a file this code cannot use (another
    version, damage): the shipped file is then passed over with one line on
    ``log`` (standard error by default), and a stale or damaged cache is trained again.
    """
    stream = log if log is not None else sys.stderr
    if shipped is not None and shipped.is_file():
        try:
            return load(shipped)
        except ValueError as error:
            print(f"groundling: the shipped {name} model is not usable ({error}); training one", file=stream)
    cache = cache_path(name, key)
    if cache.is_file():
        try:
            return load(cache)
        except ValueError as error:
            print(f"groundling: the cached {name} model is not usable ({error}); training it again", file=stream)
    model = train()
    cache.parent.mkdir(parents=True, exist_ok=True)
    model.save(cache)
    print(f"groundling: cached the trained {name} model in {cache}", file=stream)
    return model
