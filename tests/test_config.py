"""Configuration files: defaults, strict keys, one-line errors."""

from __future__ import annotations

import pytest

from groundling.config import Config, ConfigError, load_config


def test_defaults_are_an_embedded_loopback_peer():
    config = load_config(None)
    assert config.robot == "gambit"
    assert (config.bus.mode, config.bus.listen, config.bus.connect, config.bus.multicast_scouting) == ("peer", ["tcp/127.0.0.1:0"], [], True)
    assert config.bus.multicast_interface in ("lo", "lo0")  # scouting stays on this host
    assert (config.bus.tls, config.bus.auth, config.bus.acl, config.bus.insecure) == (None, None, None, False)


def test_a_full_config_file(write, tmp_path):
    path = write(
        "c.yaml",
        """
        robot: rook
        tick_rate_hz: 50
        trees_path: [mytrees]
        disable_plugins: [speech]
        bus:
          connect: ["tcp/10.0.0.2:7447"]
          zenoh: {"scouting/timeout": 1000}
    """,
    )
    config = load_config(path)
    assert (config.robot, config.tick_rate_hz, config.disable_plugins) == ("rook", 50, ["speech"])
    assert config.bus.connect == ["tcp/10.0.0.2:7447"] and config.bus.zenoh == {"scouting/timeout": 1000}
    assert config.tree_dirs() == [(tmp_path / "mytrees").resolve()]  # relative to the config file


@pytest.mark.parametrize(
    "text, message",
    [
        ("robot: gam bit\n", "robot must be letters, digits"),
        ("robto: x\n", "unknown setting 'robto'"),
        ("tick_rate_hz: -1\n", "tick_rate_hz must be a number >= 0"),
        ("bus:\n  mode: broker\n", "bus.mode must be peer, client or router"),
        ("bus:\n  listen: tcp/1.2.3.4:1\n", "bus.listen must be a list"),
        ("- a\n", "expected a mapping of settings"),
        ("robot: [unclosed\n", "invalid YAML"),
    ],
)
def test_bad_configs_say_what_is_wrong(write, text, message):
    path = write("bad.yaml", text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match=r"none\.yaml: no such config file$"):
        load_config(tmp_path / "none.yaml")


def test_config_objects_validate_themselves():
    with pytest.raises(ConfigError):
        Config(robot="a/b")


@pytest.mark.parametrize(
    "text, message",
    [
        ('a: &a ["x","x"]\nb: &b [*a,*a]\nc: [*b,*b]\n', "anchors and aliases are not allowed"),
        ("robot: " + "[" * 200 + "]" * 200 + "\n", "nested too deeply"),
        ("tick_rate_hz: " + "9" * 400 + "\n", "integer too large"),
        ("robot: gam\x07bit\n", "control character"),
    ],
)
def test_a_hostile_config_is_one_line_and_builds_nothing(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert message in str(caught.value) and "\n" not in str(caught.value)
    assert str(caught.value).startswith(str(path))


def test_a_huge_config_is_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("# padding\n" * 100_000)
    with pytest.raises(ConfigError, match=r"huge\.yaml: config file too large \(1000000 bytes; the limit is 256 KiB\)$"):
        load_config(path)


def test_a_config_is_read_by_the_tree_files_bounded_reader(tmp_path):
    """A folder, a special file or a bad byte is one line naming the file, as for a tree file (trees.source.read_text)."""
    with pytest.raises(ConfigError, match=r": is a folder, not a config file$"):
        load_config(tmp_path)
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("robot: gambit\n# café\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1\.yaml:2: not UTF-8 text \(a config file is UTF-8 YAML\)$"):
        load_config(latin1)
