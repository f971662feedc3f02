"""Shared fixtures: an in-process probe plugin, tree writing, fake installed plugins, free ports."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import textwrap
import types
import typing
from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from groundling import hookimpl
from groundling.config import BusConfig, Config
from groundling.plugin_manager import PluginManager
from groundling.runtime import Runtime

REPO = Path(__file__).resolve().parents[1]


# -- a probe plugin, registered in-process ------------------------------------


class Journal:
    """What the probe behaviours did, in order."""

    def __init__(self) -> None:
        self.events: list[str] = []
        self.said: list[str] = []


JOURNAL = Journal()


class Record(py_trees.behaviour.Behaviour):
    """Appends its label to the journal and succeeds."""

    def __init__(self, name: str, label: str) -> None:
        super().__init__(name)
        self.label = label

    def update(self) -> Status:
        JOURNAL.events.append(self.label)
        return Status.SUCCESS


class Flaky(py_trees.behaviour.Behaviour):
    """Fails its first ``fail_times`` runs, then succeeds."""

    def __init__(self, name: str, fail_times: int) -> None:
        super().__init__(name)
        self.fail_times = fail_times
        self.runs = 0

    def update(self) -> Status:
        self.runs += 1
        return Status.FAILURE if self.runs <= self.fail_times else Status.SUCCESS


class Busy(py_trees.behaviour.Behaviour):
    """Runs for ``ticks`` ticks (forever if negative), journaling its lifecycle."""

    def __init__(self, name: str, ticks: int = -1, label: str = "busy") -> None:
        super().__init__(name)
        self.ticks = ticks
        self.label = label
        self.count = 0

    def initialise(self) -> None:
        self.count = 0

    def update(self) -> Status:
        self.count += 1
        if 0 <= self.ticks <= self.count:
            JOURNAL.events.append(f"{self.label} done")
            return Status.SUCCESS
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            JOURNAL.events.append(f"{self.label} terminated")


class Explode(py_trees.behaviour.Behaviour):
    """Raises from update, as a buggy plugin behaviour would."""

    def update(self) -> Status:
        raise RuntimeError("gripper on fire")


class Fragile(py_trees.behaviour.Behaviour):
    """Its constructor refuses bad values."""

    def __init__(self, name: str, speed: float) -> None:
        super().__init__(name)
        if speed > 1.0:
            raise ValueError("speed above 1.0 m/s")

    def update(self) -> Status:
        return Status.SUCCESS


def _probe_module() -> types.ModuleType:
    module = types.ModuleType("probe_plugin")

    @hookimpl
    def groundling_behaviours() -> dict[str, type]:
        return {"record": Record, "flaky": Flaky, "busy": Busy, "explode": Explode, "fragile": Fragile}

    @hookimpl
    def groundling_say(text: str) -> None:
        JOURNAL.said.append(text)

    module.groundling_behaviours = groundling_behaviours  # type: ignore[attr-defined]
    module.groundling_say = groundling_say  # type: ignore[attr-defined]
    return module


@pytest.fixture(autouse=True)
def _clean_state() -> typing.Iterator[None]:
    """Every test starts with an empty blackboard and journal."""
    py_trees.blackboard.Blackboard.clear()
    JOURNAL.events.clear()
    JOURNAL.said.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture
def journal() -> Journal:
    return JOURNAL


@pytest.fixture
def runtime() -> typing.Iterator[Runtime]:
    """A runtime with only the probe plugin (no discovery), and no bus unless a test opens one."""
    plugins = PluginManager()
    plugins.register("probe", _probe_module(), kind="actuators")
    rt = Runtime(Config(), plugins)
    yield rt
    rt.close()


# -- files -------------------------------------------------------------------------


@pytest.fixture
def write(tmp_path: Path) -> typing.Callable[[str, str], Path]:
    """Write dedented text to a file under tmp_path and return its path."""

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return path

    return _write


def install_fake_plugin(site: Path, dist: str, group: str, name: str, module: str, code: str) -> None:
    """Make ``site`` look like site-packages holding an installed plugin distribution.

    A ``<dist>-1.0.dist-info`` folder with METADATA and entry_points.txt is all
    importlib.metadata needs, so this is exactly what pip would leave behind,
    minus the build.
    """
    site.mkdir(parents=True, exist_ok=True)
    (site / f"{module}.py").write_text(textwrap.dedent(code), encoding="utf-8")
    info = site / f"{dist.replace('-', '_')}-1.0.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n", encoding="utf-8")
    with (info / "entry_points.txt").open("a", encoding="utf-8") as f:
        f.write(f"[{group}]\n{name} = {module}\n\n")


# -- processes and ports ---------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bus_pair() -> tuple[BusConfig, BusConfig]:
    """A server config listening on a free loopback port and a client config connecting to it, no scouting."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = BusConfig(listen=[endpoint], multicast_scouting=False)
    client = BusConfig(listen=[], connect=[endpoint], multicast_scouting=False)
    return server, client


def groundling_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "groundling.cli.main", *args]


def run_cli(
    *args: str, env: dict[str, str] | None = None, cwd: Path | None = None, input: str | None = None, timeout: float = 60
) -> subprocess.CompletedProcess[str]:
    """Run the groundling command line in a subprocess, as a user would."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run(groundling_cmd(*args), capture_output=True, text=True, env=full_env, cwd=cwd, input=input, timeout=timeout)


# -- running in parallel ------------------------------------------------------------------
#
# `make test` runs the suite on two workers (pytest-xdist: `-n 2 --dist loadfile
# --no-loadscope-reorder -m "not serial"`): each test file runs whole on one worker, so a
# module's fixtures (a simulated arm, a trained recogniser) are built once, and files are
# handed out in the order below, the longest first, so that the two workers finish
# together. Only the order changes, never what runs. The seconds are each file's share of
# one serial run (setup, call and teardown of its tests) on the 2-core development machine
# while it was shared with other work, so only their order means much; a file not listed
# (under 10 s) keeps its place after the listed ones.
#
# The files in REAL_TIME_FILES assert real-time behaviour of a running arm (it holds within
# 0.5 s of a lost link, joint states keep coming while the renderer restarts) and are marked
# ``serial``: `make test` runs them afterwards on their own (`-m serial`), with the machine
# to themselves as a robot's computer would be.

REAL_TIME_FILES = frozenset(
    {
        "tests/test_netns.py",
        "tests/test_deadman.py",
        "tests/test_driver_safety.py",
        "tests/test_link_monitor.py",
    }
)

SERIAL_SECONDS: dict[str, float] = {
    "tests/test_chess_pieces.py": 189,
    "tests/test_rcl_cli.py": 166,
    "tests/test_security.py": 152,
    "tests/test_tree_limits.py": 148,
    "tests/test_plugins.py": 143,
    "tests/test_netns.py": 124,
    "tests/test_third_party_plugin.py": 120,
    "tests/test_chess_game.py": 100,
    "tests/test_cli.py": 91,
    "tests/test_task_cancel.py": 81,
    "tests/test_chess_perception.py": 76,
    "tests/test_chess_manipulation.py": 64,
    "tests/test_driver_safety.py": 58,
    "tests/test_chess_world.py": 57,
    "tests/test_task_safety.py": 55,
    "tests/test_servoing.py": 43,
    "tests/test_parse_cli.py": 36,
    "tests/test_tabletop_segmentation.py": 35,
    "tests/test_tabletop_scenes.py": 34,
    "tests/test_daemon.py": 31,
    "tests/test_arm.py": 30,
    "tests/test_chess_cli.py": 29,
    "tests/test_codec_properties.py": 28,
    "tests/test_parser_learning.py": 24,
    "tests/test_chess_placement.py": 24,
    "tests/test_pickplace_task.py": 23,
    "tests/test_chess_engines.py": 15,
    "tests/test_attribute_parser.py": 14,
    "tests/test_deadman.py": 13,
    "tests/test_segmental_parser.py": 12,
}


def _file_of(item: pytest.Item) -> str:
    return item.nodeid.split("::", 1)[0]  # tests/test_x.py


@pytest.hookimpl(tryfirst=True)  # before -m deselects by the marks added here
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the real-time files ``serial``; on an xdist worker, order the files longest first.

    The order is stable: tests keep their order within a file.
    """
    for item in items:
        if _file_of(item) in REAL_TIME_FILES:
            item.add_marker(pytest.mark.serial)
    if not hasattr(config, "workerinput"):
        return
    first_seen: dict[str, int] = {}
    for index, item in enumerate(items):
        first_seen.setdefault(_file_of(item), index)
    items.sort(key=lambda item: (-SERIAL_SECONDS.get(_file_of(item), 0.0), first_seen[_file_of(item)]))


def pip_install(source: Path, workdir: Path, timeout: float = 300) -> Path:
    """Install the distribution in ``source`` as a user would (pip, no index) into a folder to put on PYTHONPATH.

    It is built from a copy, so the repository's test packages never gain a
    ``build/`` or ``*.egg-info`` of a run.
    """
    copy = workdir / f"{source.name}-src"
    shutil.copytree(source, copy, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    site = workdir / f"{source.name}-site"
    command = [sys.executable, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-deps",
               "--no-build-isolation", "--no-index", "--target", str(site), str(copy)]  # fmt: skip
    install = subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=workdir)
    assert install.returncode == 0, install.stderr
    return site
