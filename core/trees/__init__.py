"""YAML behaviour trees on py_trees.

* :mod:`groundling.trees.source` — safe YAML loading that remembers line numbers;
* :mod:`groundling.trees.errors` — :class:`TreeError`, always ``FILE:LINE: reason``;
* :mod:`groundling.trees.parameters` — checking ``with:`` against a behaviour's constructor;
* :mod:`groundling.trees.nodes` — the built-in behaviours py_trees lacks (``say``, ``check ... exists: false``);
* :mod:`groundling.trees.loader` — YAML -> py_trees, every node form of docs/trees.md;
* :mod:`groundling.trees.runner` — ticking a loaded tree to its end, cleanly interruptible.
"""

from groundling.trees.errors import TreeError
from groundling.trees.loader import LoadedTree, load_tree
from groundling.trees.runner import RunResult, TreeRunner

__all__ = ["LoadedTree", "RunResult", "TreeError", "TreeRunner", "load_tree"]
