"""The dependency rules of the source tree, read from the imports with ``ast`` (nothing is imported).

The runtime path is every module the daemon, the runtime or a plugin's entry
module imports at module level, followed transitively. On it:

- core imports no plugin; parsers, perception and dialogue import only core
  and plugins of their own kind; actuators import those and other actuators;
  the plugin graph has no cycle;
- nothing imports the world side (the simulator plugin: world, scenes, chess
  sets, the simulated person), nor evaluation, training, corpus or scenario
  code, which only commands reach, by importing them inside the function that
  runs them in a plugin's entry module;

and everywhere: no module-level import cycle, and no module imports another
package's private (``_name``) names.
"""

from __future__ import annotations

import ast
import dataclasses
import pathlib
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PLUGINS = "groundling.plugins."
WORLD = ("groundling.plugins.actuators.simarm",)
OFF_PATH = {"evaluation", "training", "corpus", "scenarios"}
LAYER = {"core": 0, "parsers": 1, "perception": 1, "dialogue": 1, "actuators": 2}


@dataclasses.dataclass(frozen=True)
class Import:
    source: str
    target: str
    names: tuple[str, ...]
    line: int
    lazy: bool  # inside a function: runs only when that function does


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for folder, package in (("core", "groundling"), ("plugins", "groundling.plugins")):
        for path in (ROOT / folder).rglob("*.py"):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join([package, *parts])] = path
    return found


MODULES = _modules()


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(module: str, path: pathlib.Path) -> list[Import]:
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[Import] = []

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                continue  # annotations only: never executed
            inner = lazy or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    found.append(Import(module, _known(alias.name), (), child.lineno, lazy))
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                for alias in child.names:
                    submodule = f"{base}.{alias.name}"
                    if submodule in MODULES:
                        found.append(Import(module, submodule, (), child.lineno, lazy))
                    else:
                        found.append(Import(module, _known(base), (alias.name,), child.lineno, lazy))
            visit(child, inner)

    visit(ast.parse(path.read_text(), str(path)), False)
    return [i for i in found if i.target in MODULES and i.target != module]


def _known(name: str) -> str:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name


IMPORTS = [i for m, p in MODULES.items() for i in _imports(m, p)]


def _unit(module: str) -> str:
    """The plugin a module belongs to (``perception.chess``), or ``core``."""
    if module.startswith(PLUGINS):
        return ".".join(module[len(PLUGINS) :].split(".")[:2])
    return "core"


def _layer(module: str) -> int:
    return LAYER[_unit(module).split(".")[0]]


def _world(module: str) -> bool:
    return any(module == w or module.startswith(w + ".") for w in WORLD)


def _off_path(module: str) -> bool:
    return bool(OFF_PATH & set(module.split(".")[3:]))


def _entry_modules() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {value.split(":")[0] for group, points in project["entry-points"].items() if group.startswith("groundling.") for value in points.values()}


ENTRY = _entry_modules()


def _runtime_path() -> set[str]:
    roots = {m for m in ENTRY if not _world(m)} | {"groundling.daemon", "groundling.runtime", "groundling.cli.main"}
    seen, todo = set(), [m for m in roots if m in MODULES]
    eager: dict[str, set[str]] = {}
    for i in IMPORTS:
        if not i.lazy:
            eager.setdefault(i.source, set()).add(i.target)
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        parts = module.split(".")
        todo.extend(".".join(parts[:k]) for k in range(2, len(parts)) if ".".join(parts[:k]) in MODULES)  # packages run first
        todo.extend(eager.get(module, ()))
    return seen


RUNTIME = _runtime_path()


def _fmt(i: Import) -> str:
    names = f" ({', '.join(i.names)})" if i.names else ""
    return f"{MODULES[i.source].relative_to(ROOT)}:{i.line} imports {i.target}{names}"


def test_the_entry_modules_and_the_runtime_path_are_found():
    assert {"groundling.plugins.perception.tabletop.plugin", "groundling.plugins.actuators.chessplay.plugin"} <= ENTRY
    assert "groundling.daemon" in RUNTIME and len(RUNTIME) > 40


def test_core_imports_no_plugin():
    bad = [_fmt(i) for i in IMPORTS if _unit(i.source) == "core" and _unit(i.target) != "core"]
    assert not bad, "\n".join(bad)


def test_the_runtime_path_does_not_reach_the_world_side_or_evaluation_code():
    bad = [m for m in sorted(RUNTIME) if _world(m) or _off_path(m)]
    assert not bad, "on the runtime path:\n" + "\n".join(bad)


def test_runtime_modules_reach_evaluation_code_only_from_a_command_in_an_entry_module():
    bad = [_fmt(i) for i in IMPORTS if i.source in RUNTIME and (_world(i.target) or (_off_path(i.target) and not (i.lazy and i.source in ENTRY)))]
    assert not bad, "\n".join(bad)


def test_dependencies_on_the_runtime_path_point_down_the_layers():
    bad = [_fmt(i) for i in IMPORTS if i.source in RUNTIME and _unit(i.source) != _unit(i.target) and _layer(i.target) > _layer(i.source)]
    assert not bad, "core <- parsers, perception, dialogue <- actuators:\n" + "\n".join(bad)


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` (as a path), or []."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        stack.pop()
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def test_the_plugin_graph_of_the_runtime_path_has_no_cycle():
    graph: dict[str, set[str]] = {}
    for i in IMPORTS:
        if i.source in RUNTIME and i.target in RUNTIME and _unit(i.source) != _unit(i.target):
            graph.setdefault(_unit(i.source), set()).add(_unit(i.target))
    assert not _cycle(graph), " -> ".join(_cycle(graph))


def test_no_module_level_import_cycle():
    graph: dict[str, set[str]] = {}
    for i in IMPORTS:
        if not i.lazy:
            graph.setdefault(i.source, set()).add(i.target)
    assert not _cycle(graph), " -> ".join(_cycle(graph))


def test_no_module_imports_another_packages_private_names():
    bad = [_fmt(i) for i in IMPORTS if _unit(i.source) != _unit(i.target) and any(n.startswith("_") and not n.startswith("__") for n in i.names)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("rule", [_world, _off_path])
def test_the_rules_recognise_what_they_guard(rule):
    examples = {_world: "groundling.plugins.actuators.simarm.chess_sets", _off_path: "groundling.plugins.perception.chess.evaluation.pieces"}
    assert rule(examples[rule]) and not rule("groundling.plugins.perception.chess.board")
