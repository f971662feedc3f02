"""Finding task trees and data by name: the configured folders, then what groundling ships.

Two ways in. :func:`find_tree` is for a local user at the command line: an
existing file path, else a name. :func:`find_named_tree` is for anything from
the network (the daemon's tasks): a *name* only, resolved inside the search
folders and refused if it would lead out of them (a path, ``..``, a symlink
pointing elsewhere), so a peer can never make the daemon open ``/etc/passwd``.
"""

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


def find_named_tree(name: str, search: list[Path] | None = None) -> Path | None:
    """Resolve a tree *name* (``NAME`` or ``NAME.yaml``) inside the search folders, then the shipped trees.

    Never a path: a name that is not a plain tree name raises ValueError (one
    line, quoting nothing but the name's fault), and a candidate whose real
    location lies outside its folder (a symlink out) is passed over.
    """
    from groundling.bus.messages import tree_name_problem

    problem = tree_name_problem(name)
    if problem:
        raise ValueError(problem)
    for folder in [*(search or []), shipped_trees_dir()]:
        try:
            root = folder.expanduser().resolve()
        except OSError:
            continue
        for candidate in (root / name, root / f"{name}.yaml"):
            try:
                real = candidate.resolve()
                if real.is_relative_to(root) and real.is_file() and real.suffix in (".yaml", ".yml"):
                    return real
            except OSError:
                continue
    return None


def available_trees(search: list[Path] | None = None) -> list[str]:
    """Names of the trees found in the search folders (for error messages and listings)."""
    names: set[str] = set()
    for folder in [*(search or []), shipped_trees_dir()]:
        if folder.is_dir():
            names.update(p.stem for p in folder.glob("*.yaml"))
    return sorted(names)
