"""Finding task trees and data by name: the configured folders, then what groundling ships."""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def shipped_trees_dir() -> Path:
    """The folder of trees installed with groundling (the repository's trees/)."""
    return Path(str(importlib.resources.files("groundling.shipped.trees")))


def shipped_data_dir() -> Path:
    """The folder of data installed with groundling (the repository's data/: maps, corpora)."""
    return Path(str(importlib.resources.files("groundling.shipped.data")))


def find_data(name_or_path: str, kind: str, suffix: str = ".yaml") -> Path | None:
    """Resolve data: an existing file path, else ``data/<kind>/NAME`` or ``NAME<suffix>`` shipped with groundling."""
    given = Path(name_or_path).expanduser()
    if given.is_file():
        return given.resolve()
    folder = shipped_data_dir() / kind
    for candidate in (folder / name_or_path, folder / f"{name_or_path}{suffix}"):
        if candidate.is_file():
            return candidate.resolve()
    return None


def find_tree(name_or_path: str, search: list[Path] | None = None) -> Path | None:
    """Resolve a tree: an existing file path, else ``NAME`` or ``NAME.yaml`` in the search folders."""
    given = Path(name_or_path).expanduser()
    if given.is_file():
        return given.resolve()
    for folder in [*(search or []), shipped_trees_dir()]:
        for candidate in (folder / name_or_path, folder / f"{name_or_path}.yaml"):
            if candidate.is_file():
                return candidate.resolve()
    return None


def available_trees(search: list[Path] | None = None) -> list[str]:
    """Names of the trees found in the search folders (for error messages and listings)."""
    names: set[str] = set()
    for folder in [*(search or []), shipped_trees_dir()]:
        if folder.is_dir():
            names.update(p.stem for p in folder.glob("*.yaml"))
    return sorted(names)
