"""A third-party plugin distribution, built and pip-installed, drives a YAML tree with no change to the core; the groundling_beliefs hook."""

from __future__ import annotations

import dataclasses
import json
import textwrap
import types

import pytest
from conftest import pip_install, run_cli

from groundling import hookimpl
from groundling.beliefs import Belief, BeliefError, from_any_dict
from groundling.plugin_manager import PluginManager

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
"""A third-party actuator: waves, one swing per tick; announces a belief type of its own."""
import dataclasses

import py_trees
from groundling import hookimpl
from groundling.beliefs import Belief, register


@register
@dataclasses.dataclass(frozen=True)
class SwingsBelief(Belief):
    KIND = "myarm.swings"
    VERSION = 1

    swings: int


class Wave(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, times: int = 1, key: str = "/wave/swings") -> None:
        super().__init__(name)
        self.times = times
        self.swings = 0
        self.key = key
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=key, access=py_trees.common.Access.WRITE)

    def initialise(self) -> None:
        self.swings = 0

    def update(self) -> py_trees.common.Status:
        self.swings += 1
        self.bb.set(self.key, self.swings, overwrite=True)
        if self.swings < self.times:
            return py_trees.common.Status.RUNNING
        return py_trees.common.Status.SUCCESS


@hookimpl
def groundling_behaviours():
    return {"wave": Wave}


@hookimpl
def groundling_beliefs():
    return [SwingsBelief]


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
    site = pip_install(source, tmp_path)
    tree = tmp_path / "wave.yaml"
    tree.write_text(textwrap.dedent(TREE), encoding="utf-8")
    env = {"PYTHONPATH": str(site)}

    listed = run_cli("plugins", "--json", env=env)
    plugin = {p["name"]: p for p in json.loads(listed.stdout.splitlines()[-1])["plugins"]}["myarm"]
    assert (plugin["distribution"], plugin["version"], plugin["status"], plugin["behaviours"]) == ("groundling-wave", "0.3.0", "ok", ["wave"])
    assert plugin["beliefs"] == ["myarm.swings"]

    shown = run_cli("tree", "show", str(tree), "--json", env=env)
    assert shown.returncode == 0, shown.stderr
    keys = json.loads(shown.stdout.splitlines()[-1])["keys"]
    assert keys["/wave/swings"] == {"readers": ["check /wave/swings == 3"], "writers": ["myarm.wave"]}  # declared on its client

    result = run_cli("run", str(tree), "--json", "--rate", "0", env=env)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["status"] == "success"
    assert [(n["name"], n["status"]) for n in report["nodes"]] == [("sequence", "success"), ("myarm.wave", "success"), ("check /wave/swings == 3", "success")]
    assert report["ticks"] == 3  # one swing per tick: the behaviour really ran

    command = run_cli("wave", "--times", "2", "--robot", "rook", "-p", "no:console", env=env)
    assert (command.returncode, command.stdout.strip()) == (0, "rook waves 2x"), command.stderr

    without = run_cli("run", str(tree), env={**env, "GROUNDLING_DISABLE_PLUGINS": "myarm"})
    assert without.returncode == 2
    assert "unknown behaviour 'myarm.wave': plugin 'myarm' is disabled" in without.stderr


# -- the groundling_beliefs hook, in process ---------------------------------------------


@dataclasses.dataclass(frozen=True)
class BlobsBelief(Belief):
    """A belief type a third-party perceiver might announce."""

    KIND = "thirdparty.blobs"
    VERSION = 1

    stamp: float
    count: int


def _plugin(answer: object) -> types.ModuleType:
    module = types.ModuleType("thirdparty_plugin")

    @hookimpl
    def groundling_beliefs() -> object:
        return answer

    vars(module)["groundling_beliefs"] = groundling_beliefs
    return module


def test_announced_beliefs_are_listed_and_decode_by_kind():
    plugins = PluginManager()
    record = plugins.register("thirdparty", _plugin([BlobsBelief]), kind="perception")
    assert (record.status, record.as_dict()["beliefs"]) == ("ok", ["thirdparty.blobs"])
    assert plugins.beliefs() == {"thirdparty.blobs": BlobsBelief}
    logged = BlobsBelief(stamp=2.5, count=3).to_dict()
    assert logged == {"kind": "thirdparty.blobs", "version": 1, "stamp": 2.5, "count": 3}
    assert from_any_dict(logged) == BlobsBelief(stamp=2.5, count=3)
    with pytest.raises(BeliefError, match=r"thirdparty\.blobs: version 2 is not one this build reads"):
        from_any_dict({**logged, "version": 2})


@pytest.mark.parametrize(
    "answer, reason",
    [
        ({"blobs": BlobsBelief}, "groundling_beliefs returned dict, expected a list of Belief subclasses"),
        ([dict], "groundling_beliefs returned <class 'dict'> is not a Belief subclass with a KIND"),
    ],
)
def test_a_bad_beliefs_answer_fails_the_whole_plugin(answer, reason):
    plugins = PluginManager()
    record = plugins.register("thirdparty", _plugin(answer), kind="perception")
    assert (record.status, record.reason) == ("failed", reason)
    assert plugins.beliefs() == {}


def test_a_belief_kind_taken_by_another_class_fails_the_plugin():
    @dataclasses.dataclass(frozen=True)
    class Impostor(Belief):
        KIND = "core.objects"  # groundling.beliefs.ObjectsBelief's

    plugins = PluginManager()
    record = plugins.register("thirdparty", _plugin([Impostor]), kind="perception")
    assert record.status == "failed" and "belief kind 'core.objects' is already taken" in record.reason
