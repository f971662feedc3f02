"""The distribution's layout: every package folder is installed under the right name."""

from __future__ import annotations

import tomllib

from conftest import REPO


def test_every_package_folder_is_listed_in_pyproject():
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = setuptools["package-dir"]
    listed = set(setuptools["packages"])
    found = set()
    for prefix, folder in mapping.items():
        base = REPO / folder
        for init in base.rglob("__init__.py"):
            relative = init.parent.relative_to(base)
            name = ".".join([prefix, *relative.parts]) if relative.parts else prefix
            if not any(name != p and name.startswith(p + ".") and mapping[p] != folder for p in mapping):
                found.add(name)
    assert found - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"
    assert "groundling" in listed and "groundling.plugins" in listed
