"""Plugin discovery: isolation of broken plugins, disabling by name, the core's independence."""

from __future__ import annotations

import importlib.metadata
import json
import logging
import re
import sys
from pathlib import Path

import pytest
from conftest import REPO, Record, install_fake_plugin, run_cli

from groundling import hookimpl
from groundling.plugin_manager import PluginManager, disabled_from_env

GOOD = """
import py_trees
from groundling import hookimpl

class Blink(py_trees.behaviour.Behaviour):
    def update(self):
        return py_trees.common.Status.SUCCESS

@hookimpl
def groundling_behaviours():
    return {"blink": Blink}
"""


def _entry(name: str, module: str, group: str = "groundling.actuators") -> importlib.metadata.EntryPoint:
    return importlib.metadata.EntryPoint(name=name, value=module, group=group)


@pytest.fixture
def modules(tmp_path, monkeypatch):
    """Write plugin modules into an importable folder; returns a writer."""
    monkeypatch.syspath_prepend(str(tmp_path))

    def _module(name: str, code: str) -> str:
        (tmp_path / f"{name}.py").write_text(code, encoding="utf-8")
        sys.modules.pop(name, None)
        return name

    yield _module


def _discover(*entries: importlib.metadata.EntryPoint, disabled: tuple[str, ...] = ()) -> PluginManager:
    return PluginManager(disabled).discover(entries)


def test_good_plugin_offers_its_behaviours(modules):
    pm = _discover(_entry("lamp", modules("lamp_plugin", GOOD)))
    assert pm.records["lamp"].status == "ok"
    assert list(pm.behaviours()) == ["lamp.blink"]


def test_a_plugin_that_fails_to_import_is_reported_and_skipped(modules, caplog):
    broken = modules("broken_plugin", "import nonexistent_dependency_xyz\n")
    with caplog.at_level(logging.WARNING):
        pm = _discover(_entry("broken", broken), _entry("lamp", modules("lamp_plugin2", GOOD)))
    record = pm.records["broken"]
    assert record.status == "failed"
    assert record.reason == "import failed: ModuleNotFoundError: No module named 'nonexistent_dependency_xyz'"
    assert "plugin 'broken' (actuators) skipped" in caplog.text
    assert pm.records["lamp"].status == "ok"  # the others still load
    assert "broken" in pm.unavailable()


def test_syntax_errors_and_exits_at_import_are_contained(modules):
    pm = _discover(_entry("syn", modules("syn_plugin", "def (:\n")), _entry("quit", modules("quit_plugin", "raise SystemExit(3)\n")))
    assert pm.records["syn"].status == "failed" and "SyntaxError" in pm.records["syn"].reason
    assert pm.records["quit"].status == "failed" and "SystemExit" in pm.records["quit"].reason


def test_a_raising_behaviours_hook_fails_only_that_plugin(modules):
    raising = modules("raising_plugin", "from groundling import hookimpl\n@hookimpl\ndef groundling_behaviours():\n    raise RuntimeError('no arm found')\n")
    pm = _discover(_entry("raising", raising), _entry("lamp", modules("lamp_plugin3", GOOD)))
    assert pm.records["raising"].status == "failed"
    assert pm.records["raising"].reason == "groundling_behaviours raised RuntimeError: no arm found"
    assert list(pm.behaviours()) == ["lamp.blink"]


def test_bad_behaviour_answers_are_refused(modules):
    not_behaviour = modules("notb_plugin", "from groundling import hookimpl\n@hookimpl\ndef groundling_behaviours():\n    return {'go': dict}\n")
    bad_key = modules("badkey_plugin", GOOD.replace('{"blink": Blink}', '{"blink.fast": Blink}'))
    pm = _discover(_entry("notb", not_behaviour), _entry("badkey", bad_key))
    assert "expected a py_trees.behaviour.Behaviour subclass" in pm.records["notb"].reason
    assert "bad behaviour key 'blink.fast'" in pm.records["badkey"].reason


def test_unknown_and_mis_signed_hooks_are_refused(modules):
    typo = modules("typo_plugin", "from groundling import hookimpl\n@hookimpl\ndef groundling_behavior():\n    return {}\n")
    wrong_args = modules("args_plugin", "from groundling import hookimpl\n@hookimpl\ndef groundling_say(words):\n    pass\n")
    pm = _discover(_entry("typo", typo), _entry("args", wrong_args, "groundling.dialogue"))
    assert pm.records["typo"].reason == "implements unknown hook(s) groundling_behavior"
    assert pm.records["args"].status == "failed" and pm.records["args"].reason.startswith("invalid hooks:")
    assert not pm.implements("groundling_say")


def test_two_plugins_cannot_share_a_name(modules):
    pm = _discover(_entry("lamp", modules("lamp_a", GOOD)), _entry("lamp", modules("lamp_b", GOOD), "groundling.perception"))
    failed = [r for r in pm.records.values() if r.status == "failed"]
    assert len(failed) == 1 and "name already taken" in failed[0].reason
    assert list(pm.behaviours()) == ["lamp.blink"]


def test_disabled_plugins_are_never_imported(modules, tmp_path):
    marker = tmp_path / "imported"
    noisy = modules("noisy_plugin", f"open({str(marker)!r}, 'w').close()\n" + GOOD)
    pm = _discover(_entry("noisy", noisy), disabled=("noisy",))
    assert pm.records["noisy"].status == "disabled"
    assert not marker.exists() and pm.behaviours() == {}


def test_disable_list_from_environment():
    assert disabled_from_env({"GROUNDLING_DISABLE_PLUGINS": "speech, console,,"}) == {"speech", "console"}
    assert disabled_from_env({}) == set()


def test_a_raising_hook_at_call_time_costs_only_its_own_answer(caplog):
    said: list[str] = []

    class Loud:
        @staticmethod
        @hookimpl
        def groundling_say(text: str) -> None:
            raise OSError("speaker unplugged")

    class Quiet:
        @staticmethod
        @hookimpl
        def groundling_say(text: str) -> None:
            said.append(text)

    pm = PluginManager()
    pm.register("loud", Loud, "dialogue")
    pm.register("quiet", Quiet, "dialogue")
    with caplog.at_level(logging.WARNING):
        pm.call("groundling_say", text="hello")
    assert said == ["hello"]
    assert "plugin 'loud': groundling_say raised OSError: speaker unplugged; skipped" in caplog.text


def test_a_plugin_whose_hook_raised_is_listed_degraded_not_ok():
    class Loud:
        @staticmethod
        @hookimpl
        def groundling_say(text: str) -> None:
            raise OSError("speaker unplugged")

        @staticmethod
        @hookimpl
        def groundling_behaviours() -> dict:
            return {"blink": Record}

    pm = PluginManager()
    pm.register("loud", Loud, "dialogue")
    assert pm.records["loud"].status == "ok"
    pm.call("groundling_say", text="hello")
    record = pm.records["loud"].as_dict()
    assert record["status"] == "degraded"
    assert record["reason"] == "groundling_say raised OSError: speaker unplugged"
    assert record["hook_errors"] == {"groundling_say": "OSError: speaker unplugged"}
    assert "loud.blink" in pm.behaviours()  # one hook's fault leaves the rest usable
    assert "loud" not in pm.unavailable()


def test_firstresult_hooks_take_the_first_answer():
    class Passes:
        @staticmethod
        @hookimpl
        def groundling_parse(text: str, target: str, nbest: int):
            return None

    class Answers:
        @staticmethod
        @hookimpl
        def groundling_parse(text: str, target: str, nbest: int):
            return [("(turn-left)", 0.9)] if target == "rcl" else None

    pm = PluginManager()
    pm.register("answers", Answers, "parsers")
    pm.register("passes", Passes, "parsers")
    assert pm.call_first("groundling_parse", text="turn left", target="rcl", nbest=1) == [("(turn-left)", 0.9)]
    assert pm.call_first("groundling_parse", text="turn left", target="sql", nbest=1) is None


# -- through the command line, with plugins installed as distributions ------------


@pytest.fixture
def site(tmp_path):
    site = tmp_path / "site"
    install_fake_plugin(site, "lamp-plugin", "groundling.actuators", "lamp", "lamp_dist_plugin", GOOD)
    install_fake_plugin(site, "broken-plugin", "groundling.perception", "broken", "broken_dist_plugin", "raise ImportError('camera driver missing')\n")
    return site


def _plugins_json(site: Path, *args: str, env: dict[str, str] | None = None) -> dict[str, dict]:
    result = run_cli("plugins", "--json", *args, env={"PYTHONPATH": str(site), **(env or {})})
    assert result.returncode == 0, result.stderr
    return {p["name"]: p for p in json.loads(result.stdout.splitlines()[-1])["plugins"]}


def test_plugins_command_lists_kind_distribution_behaviours_and_failures(site):
    plugins = _plugins_json(site)
    assert (plugins["lamp"]["kind"], plugins["lamp"]["distribution"], plugins["lamp"]["status"], plugins["lamp"]["behaviours"]) == (
        "actuators",
        "lamp-plugin",
        "ok",
        ["blink"],
    )
    assert plugins["broken"]["status"] == "failed"
    assert plugins["broken"]["reason"] == "import failed: ImportError: camera driver missing"
    assert plugins["console"]["distribution"] == "groundling" and plugins["console"]["behaviours"] == ["ask"]


def test_plugins_are_disabled_by_option_or_environment(site):
    assert _plugins_json(site, "-p", "no:lamp")["lamp"]["status"] == "disabled"
    assert _plugins_json(site, "--disable-plugin", "lamp,console")["console"]["status"] == "disabled"
    from_env = _plugins_json(site, env={"GROUNDLING_DISABLE_PLUGINS": "broken"})
    assert from_env["broken"]["status"] == "disabled" and from_env["lamp"]["status"] == "ok"


def test_bad_disable_option_is_bad_input():
    result = run_cli("plugins", "-p", "lamp")
    assert result.returncode == 2
    assert result.stderr.strip() == "groundling: error: -p expects no:NAME to disable a plugin, got 'lamp'"


def test_the_core_imports_no_plugin_by_name():
    offenders = []
    for path in (REPO / "core").rglob("*.py"):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.match(r"\s*(from|import)\s+groundling\.plugins\b", line):
                offenders.append(f"{path.relative_to(REPO)}:{number}: {line.strip()}")
    assert offenders == []


def test_plugins_share_the_train_and_eval_command_groups(tmp_path):
    site = tmp_path / "site"
    for name in ("alpha", "beta"):
        install_fake_plugin(
            site,
            f"{name}-plugin",
            "groundling.parsers",
            name,
            f"{name}_cmd_plugin",
            f"""
from groundling import hookimpl

@hookimpl
def groundling_add_commands(subparsers, groups):
    p = groups["eval"].add_parser("{name}", help="evaluate {name}")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=lambda args, runtime: print('{{"{name}": 1}}') or 0)
""",
        )
    env = {"PYTHONPATH": str(site)}
    for name in ("alpha", "beta"):
        result = run_cli("eval", name, "--json", "--robot", "r2", env=env)
        assert result.returncode == 0, result.stderr
        assert json.loads(result.stdout.splitlines()[-1]) == {name: 1}
