"""A third party's dialogue plugin (tests/third_party/listener), pip-installed and found by its entry point, hears
every sentence a shipped tree says, alongside the shipped console plugin, with no change to core or shipped plugins.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import pip_install, run_cli

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "tests" / "third_party" / "listener"


@pytest.mark.slow
def test_a_third_party_dialogue_plugin_hears_every_say_of_the_demo_tree(tmp_path: Path) -> None:
    site = pip_install(PACKAGE, tmp_path)
    heard = tmp_path / "heard.txt"
    env = {"PYTHONPATH": str(site), "GROUNDLING_LISTENER_FILE": str(heard)}

    listed = run_cli("plugins", "--json", env=env)
    plugin = {p["name"]: p for p in json.loads(listed.stdout.splitlines()[-1])["plugins"]}["listener"]
    assert (plugin["distribution"], plugin["status"]) == ("groundling-listener", "ok")

    result = run_cli("run", "demo", "--json", "--rate", "0", env=env)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.splitlines()[-1])["status"] == "success"
    lines = heard.read_text(encoding="utf-8").splitlines()
    # every sentence the shipped console plugin printed, in the same order, and the tree's own say nodes among them
    console = [line.split(": ", 1)[1] for line in (result.stdout + result.stderr).splitlines() if line.startswith("robot: ")]
    assert lines == console and len(lines) >= 3
    assert lines[0] == "Hello, I am gambit. Starting the groundling demo." and lines[-1] == "Calibrated. Demo complete."
    assert "Waiting a moment while my joints warm up." in lines
