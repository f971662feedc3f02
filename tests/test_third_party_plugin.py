"""A third-party plugin distribution, built and pip-installed, drives a YAML tree with no change to the core."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from conftest import run_cli

PYPROJECT = """
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "groundling-wave"
version = "0.3.0"

[project.entry-points."groundling.actuators"]
myarm = "myarm_plugin"

[tool.setuptools]
py-modules = ["myarm_plugin"]
"""

PLUGIN = '''
"""A third-party actuator: waves, one swing per tick."""
import py_trees
from groundling import hookimpl


class Wave(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, times: int = 1) -> None:
        super().__init__(name)
        self.times = times
        self.swings = 0

    def initialise(self) -> None:
        self.swings = 0

    def update(self) -> py_trees.common.Status:
        self.swings += 1
        py_trees.blackboard.Blackboard.set("/wave/swings", self.swings)
        if self.swings < self.times:
            return py_trees.common.Status.RUNNING
        return py_trees.common.Status.SUCCESS


@hookimpl
def groundling_behaviours():
    return {"wave": Wave}


@hookimpl
def groundling_add_commands(subparsers):
    p = subparsers.add_parser("wave", help="wave at the robot's operator")
    p.add_argument("--times", type=int, default=1)
    p.set_defaults(func=lambda args, runtime: print(f"{runtime.config.robot} waves {args.times}x") or 0)
'''

TREE = """
name: greet_visitor
root:
  sequence:
    - do: myarm.wave
      with: {times: 3}
    - check: /wave/swings
      equals: 3
"""


@pytest.mark.slow
def test_pip_installed_plugin_runs_in_a_tree(tmp_path):
    source = tmp_path / "groundling-wave"
    source.mkdir()
    (source / "pyproject.toml").write_text(textwrap.dedent(PYPROJECT), encoding="utf-8")
    (source / "myarm_plugin.py").write_text(textwrap.dedent(PLUGIN), encoding="utf-8")
    site = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-deps",
         "--no-build-isolation", "--no-index", "--target", str(site), str(source)],
        capture_output=True, text=True, timeout=300,
    )
    assert install.returncode == 0, install.stderr
    tree = tmp_path / "wave.yaml"
    tree.write_text(textwrap.dedent(TREE), encoding="utf-8")
    env = {"PYTHONPATH": str(site)}

    listed = run_cli("plugins", "--json", env=env)
    plugin = {p["name"]: p for p in json.loads(listed.stdout.splitlines()[-1])["plugins"]}["myarm"]
    assert (plugin["distribution"], plugin["version"], plugin["status"], plugin["behaviours"]) == ("groundling-wave", "0.3.0", "ok", ["wave"])

    result = run_cli("run", str(tree), "--json", "--rate", "0", env=env)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["status"] == "success"
    assert [(n["name"], n["status"]) for n in report["nodes"]] == [
        ("sequence", "success"), ("myarm.wave", "success"), ("check /wave/swings == 3", "success")]
    assert report["ticks"] == 3  # one swing per tick: the behaviour really ran

    command = run_cli("wave", "--times", "2", "--robot", "rook", "-p", "no:console", env=env)
    assert (command.returncode, command.stdout.strip()) == (0, "rook waves 2x"), command.stderr

    without = run_cli("run", str(tree), env={**env, "GROUNDLING_DISABLE_PLUGINS": "myarm"})
    assert without.returncode == 2
    assert "unknown behaviour 'myarm.wave': plugin 'myarm' is disabled" in without.stderr
