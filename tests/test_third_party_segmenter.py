"""A third party's segmenter (tests/third_party/segmenter), pip-installed and found by its entry point, replaces
``tabletop.segment`` in a copy of trees/pick_and_place.yaml, and pick-and-place runs end to end in simulation with
it: the described objects end in the bin, nothing else does. No core module nor shipped plugin knows it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import pip_install, run_cli

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "tests" / "third_party" / "segmenter"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The package installed as a user would (pip, from its source folder) into a folder put on PYTHONPATH."""
    return pip_install(PACKAGE, tmp_path_factory.mktemp("plainseg"))


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_a_third_party_segmenter_stands_in_for_tabletop_segment_end_to_end(site: Path, tmp_path: Path) -> None:
    env = {"PYTHONPATH": str(site)}
    shipped = (REPO / "trees" / "pick_and_place.yaml").read_text(encoding="utf-8")
    assert shipped.count("do: tabletop.segment") == 2
    tree = tmp_path / "pick_and_place_plainseg.yaml"
    tree.write_text(shipped.replace("do: tabletop.segment", "do: plainseg.segment").replace("name: pick_and_place", "name: plainseg_pick"), encoding="utf-8")
    scene = tmp_path / "scene.json"
    scene.write_text(
        json.dumps(
            {
                "objects": [
                    {"id": "o1", "shape": "cube", "color": "red", "xy": [0.02, 0.05], "yaw": 0.2},
                    {"id": "o2", "shape": "cylinder", "color": "blue", "xy": [0.10, -0.06]},
                    {"id": "o3", "shape": "cube", "color": "green", "xy": [-0.07, 0.13]},
                ]
            }
        ),
        encoding="utf-8",
    )

    result = run_cli(
        "tabletop",
        "run",
        "--scene",
        str(scene),
        "--say",
        "put the red cube and the blue cylinder in the bin",
        "--tree",
        str(tree),
        "--json",
        env=env,
        timeout=170,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.splitlines()[-1])
    assert sorted(report["selected"]) == ["o1", "o2"], report
    assert sorted(report["in_bin"]) == ["o1", "o2"], report
    assert report["said"][-1] == "Done.", report
