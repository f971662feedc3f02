"""Tree files that try to exhaust or leak through the loader: each is one line ``FILE:LINE: ...``, exit 2.

The reproductions of issue 14 (billion laughs in several forms, 200- and
900-deep nesting of lists and maps, a 400-digit number, control characters, a
huge file, binary and non-UTF-8 files, /etc/passwd-like content), through
load_tree, load_tree_text and ``groundling validate``.
"""

from __future__ import annotations

import os
import random
import time

import pytest
from conftest import run_cli

from groundling.trees.errors import TreeError
from groundling.trees.loader import MAX_BEHAVIOURS, MAX_INCLUDE_DEPTH, load_tree, load_tree_text
from groundling.trees.source import MAX_DEPTH, MAX_NODES, MAX_TREE_BYTES

ALIASES = "YAML anchors and aliases are not allowed in tree files"
SECRET = "hunter2-Zq8vX3pL0-topsecret"


def _laughs_lists(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _laughs_maps(levels: int = 9) -> str:
    lines = ["m0: &m0 {a: lol, b: lol, c: lol, d: lol, e: lol, f: lol, g: lol, h: lol, i: lol}"]
    lines += [f"m{i}: &m{i} {{{', '.join(f'{k}: *m{i - 1}' for k in 'abcdefghi')}}}" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _laughs_merge(levels: int = 9) -> str:
    lines = ["m0: &m0 {a: lol, b: lol, c: lol}"]
    lines += [f"m{i}: &m{i}\n  <<: *m{i - 1}\n  k{i}: [*m{i - 1}, *m{i - 1}, *m{i - 1}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _laughs_keys(levels: int = 9) -> str:
    lines = ["k0: &k0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"k{i}: &k{i} {{? [{', '.join([f'*k{i - 1}'] * 9)}] : x}}" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _laughs_in_tree() -> str:
    return "name: t\nblackboard:\n  /x: &x [lol, lol]\n  /y: [*x, *x, *x]\nroot: succeed\n"


# (case id, text, line of the error, words)
LAUGHS = [
    ("lists", _laughs_lists(), 1, [ALIASES]),
    ("maps", _laughs_maps(), 1, [ALIASES]),
    ("merge-keys", _laughs_merge(), 1, [ALIASES]),
    ("alias-keys", _laughs_keys(), 1, [ALIASES]),
    ("in-a-tree", _laughs_in_tree(), 3, [ALIASES]),
    ("alias-before-anchor", "name: t\nroot: *nowhere\n", 2, [ALIASES]),
    ("anchor-only", "name: t\nroot: &r succeed\n", 2, [ALIASES]),
]


def _nest(kind: str, depth: int) -> str:
    if kind == "list":
        return "name: t\nblackboard:\n  /deep: " + "[" * depth + "]" * depth + "\nroot: succeed\n"
    if kind == "map":
        return "name: t\nblackboard:\n  /deep: " + "{a: " * depth + "1" + "}" * depth + "\nroot: succeed\n"
    if kind == "block-map":
        return "name: t\nblackboard:\n  /deep:\n" + "".join("  " * (i + 2) + "a:\n" for i in range(depth)) + "root: succeed\n"
    return "name: t\nblackboard:\n  /deep:\n" + "".join("  " * (i + 2) + "-\n" for i in range(depth)) + "root: succeed\n"


NESTING = [(f"{kind}-{depth}", _nest(kind, depth)) for kind in ("list", "map", "block-map", "block-list") for depth in (200, 900)]

NUMBERS = [
    ("times-400-digits", "name: t\nroot:\n  retry: succeed\n  times: " + "9" * 400 + "\n", 4, ["integer too large"]),
    ("negative-400-digits", "name: t\nroot:\n  repeat: succeed\n  times: -" + "9" * 400 + "\n", 4, ["integer too large"]),
    ("hex-huge", "name: t\nroot:\n  retry: succeed\n  times: 0x" + "f" * 100 + "\n", 4, ["integer too large"]),
    ("blackboard-5000-digits", "name: t\nblackboard:\n  /n: " + "1" * 5000 + "\nroot: succeed\n", 3, ["integer too large"]),
    ("times-over-the-bound", "name: t\nroot:\n  retry: succeed\n  times: 10000000000\n", 4, ["'times' expects an integer >= 1", "at most"]),
    ("seconds-over-the-bound", "name: t\nroot:\n  wait: 1.0e+300\n", 3, ["'wait' expects a number >= 0", "at most"]),
    ("seconds-overflow-float", "name: t\nroot:\n  wait: 1e999\n", 3, ["'wait' expects a number >= 0"]),
]

CHARACTERS = [
    ("bell", "name: t\nroot:\n  say: 'a\x07b'\n", 3, ["control character U+0007"]),
    ("nul", "name: t\nroot:\n  sequence:\n    - succeed\n    - say: x\x00y\n", 5, ["control character U+0000"]),
    ("escape", "name: t\ndescription: \x1b[31m red\nroot: succeed\n", 2, ["control character U+001B"]),
    ("in-a-comment", "name: t\n# a comment \x08\nroot: succeed\n", 2, ["control character U+0008"]),
]


def _check_one_line(exc: TreeError, origin: str, line: int, words: list[str]) -> str:
    message = str(exc)
    assert message.startswith(f"{origin}:{line}: "), message
    assert "\n" not in message and "\r" not in message
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize(("text", "line", "words"), [c[1:] for c in LAUGHS + NUMBERS + CHARACTERS], ids=[c[0] for c in LAUGHS + NUMBERS + CHARACTERS])
def test_a_hostile_tree_file_is_one_line(write, text, line, words):
    path = write("bad.yaml", "x")
    path.write_text(text, encoding="utf-8")  # as is: no dedent
    with pytest.raises(TreeError) as caught:
        load_tree(path)
    _check_one_line(caught.value, str(path), line, words)


@pytest.mark.parametrize(("text", "line", "words"), [c[1:] for c in LAUGHS + NUMBERS + CHARACTERS], ids=[c[0] for c in LAUGHS + NUMBERS + CHARACTERS])
def test_a_hostile_inline_tree_is_one_line(text, line, words):
    with pytest.raises(TreeError) as caught:
        load_tree_text(text)
    _check_one_line(caught.value, "<inline>", line, words)


@pytest.mark.parametrize("text", [c[1] for c in NESTING], ids=[c[0] for c in NESTING])
def test_deep_nesting_is_refused_before_the_recursive_constructor(tmp_path, text):
    path = tmp_path / "deep.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TreeError) as caught:  # a RecursionError would fail this test
        load_tree(path)
    # the document's mapping and the blackboard's are two levels; the limit is crossed inside /deep
    _check_one_line(caught.value, str(path), caught.value.line, [f"nested too deeply (the limit is {MAX_DEPTH} levels)"])
    assert caught.value.line >= 3


def test_nesting_up_to_the_limit_loads():
    def tree(lists: int) -> str:
        return "name: t\nblackboard:\n  /deep: " + "[" * lists + "1" + "]" * lists + "\nroot: succeed\n"

    value = load_tree_text(tree(MAX_DEPTH - 2)).blackboard["/deep"]  # document and blackboard mappings, then the lists
    lists = 0
    while isinstance(value, list):
        value, lists = value[0], lists + 1
    assert (lists, value) == (MAX_DEPTH - 2, 1)
    with pytest.raises(TreeError, match="nested too deeply"):
        load_tree_text(tree(MAX_DEPTH - 1))


def test_a_huge_file_is_refused_by_its_size(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("w", encoding="utf-8") as f:
        f.write("name: t\nroot: succeed\ndescription: '")
        f.write("x" * (MAX_TREE_BYTES + 10))
        f.write("'\n")
    with pytest.raises(TreeError) as caught:
        load_tree(path)
    _check_one_line(caught.value, str(path), 0, ["tree file too large", "1 MiB"])
    with pytest.raises(TreeError) as caught:
        load_tree_text(path.read_text(encoding="utf-8"))
    _check_one_line(caught.value, "<inline>", 0, ["tree too large"])


def test_an_inline_tree_may_have_a_smaller_limit():
    text = "name: t\nroot:\n  say: " + "a" * 500 + "\n"
    assert load_tree_text(text).name == "t"
    with pytest.raises(TreeError, match=r"^<inline>:0: tree too large \(.*256 bytes\)$"):
        load_tree_text(text, max_bytes=256)


def test_a_binary_file_is_one_line(tmp_path):
    path = tmp_path / "blob.yaml"
    path.write_bytes(random.Random(14).randbytes(4096))
    with pytest.raises(TreeError) as caught:
        load_tree(path)
    message = _check_one_line(caught.value, str(path), caught.value.line, [])
    assert "not UTF-8 text" in message or "control character" in message
    assert caught.value.line >= 1


def test_a_non_utf8_file_names_the_line_of_the_bad_byte(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: t\nroot:\n  say: café\n".encode("latin-1"))
    with pytest.raises(TreeError) as caught:
        load_tree(path)
    _check_one_line(caught.value, str(path), 3, ["not UTF-8 text"])


def test_a_lone_surrogate_inline_is_one_line():
    with pytest.raises(TreeError) as caught:
        load_tree_text("name: t\nroot:\n  say: a\udc80b\n")
    _check_one_line(caught.value, "<inline>", 3, ["not UTF-8 text"])


def test_a_folder_and_a_fifo_are_refused_without_reading(tmp_path):
    with pytest.raises(TreeError, match=r":0: is a folder, not a tree file$"):
        load_tree(tmp_path)
    if not hasattr(os, "mkfifo"):
        pytest.skip("no named pipes on this platform")
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    with pytest.raises(TreeError, match=r":0: not a regular file$"):  # opening it would block forever
        load_tree(fifo)


def test_yaml_syntax_errors_do_not_quote_the_text(write):
    for text in (
        f'name: t\nroot: [x, "{SECRET}\n',
        f"name: t\nroot:\n\t{SECRET}: 1\n",
        f"name: t\nroot: {{{SECRET}\n",
        f"name: t\nroot: !{SECRET} x\n",
        f"name: t\nroot: !!python/object:{SECRET} x\n",
    ):
        path = write("syntax.yaml", "x")
        path.write_text(text, encoding="utf-8")
        with pytest.raises(TreeError) as caught:
            load_tree(path)
        message = str(caught.value)
        assert "\n" not in message and f"{path}:" in message
        assert SECRET not in message and "topsecret" not in message, message


def _passwd(secret: str) -> str:
    return f"root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\nbackup:{secret}:34:34:backup:/var/backups:/usr/sbin/nologin\n"


SECRET_FILES = [
    ("passwd", _passwd(SECRET)),
    ("environ-like", f"PATH=/usr/bin\x00API_TOKEN={SECRET}\x00HOME=/root\x00"),
    ("dotenv", f"API_TOKEN={SECRET}\nDB_PASSWORD={SECRET}\n"),
    ("key-value", f"api_token: {SECRET}\npassword: {SECRET}\n"),
    ("secret-as-key", f"{SECRET}{SECRET}: 1\n"),
    ("pem-like", f"-----BEGIN PRIVATE KEY-----\n{SECRET * 3}\n-----END PRIVATE KEY-----\n"),
    ("list", f"- {SECRET}\n- {SECRET}\n"),
]
LONG = SECRET * 3
TREES_WITH_A_LONG_VALUE = [
    ("scalar-node", f"name: t\nroot:\n  sequence:\n    - {LONG}\n"),
    ("long-unknown-key", f"name: t\n{LONG}: 1\nroot: succeed\n"),
    ("long-parameter", f"name: t\nroot:\n  do: probe.flaky\n  with: {{fail_times: {LONG}}}\n"),
    ("long-policy", f"name: t\nroot:\n  parallel: [succeed]\n  policy: {LONG}\n"),
    ("long-times", f"name: t\nroot:\n  retry: succeed\n  times: {LONG}\n"),
    ("long-behaviour", f"name: t\nroot:\n  do: {LONG}.x\n"),
]


@pytest.mark.parametrize("text", [c[1] for c in SECRET_FILES], ids=[c[0] for c in SECRET_FILES])
def test_errors_never_quote_a_secret_file(runtime, tmp_path, text):
    path = tmp_path / "secret"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TreeError) as caught:
        load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
    message = str(caught.value)
    assert "\n" not in message
    assert "hunter2" not in message and "topsecret" not in message, message
    assert "root:x:0:0" not in message and "nologin" not in message and "PRIVATE KEY" not in message, message


@pytest.mark.parametrize("text", [c[1] for c in TREES_WITH_A_LONG_VALUE], ids=[c[0] for c in TREES_WITH_A_LONG_VALUE])
def test_errors_quote_a_tree_only_in_short_clips(runtime, tmp_path, text):
    path = tmp_path / "t.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TreeError) as caught:
        load_tree(path, runtime.behaviours(), runtime.plugins.unavailable())
    message = str(caught.value)
    assert "\n" not in message
    shown = max((n for n in range(len(LONG) + 1) if LONG[:n] in message), default=0)
    assert 0 < shown <= 40, message  # a clip, never the whole value


def test_validate_never_echoes_a_secret_file(tmp_path):
    path = tmp_path / "passwd"
    path.write_text(_passwd(SECRET), encoding="utf-8")
    for extra in ((), ("--json",)):
        result = run_cli("validate", str(path), *extra)
        assert result.returncode == 2
        assert SECRET not in result.stdout + result.stderr
        assert "root:x:0:0" not in result.stdout + result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"groundling: error: {path}:1: expected a mapping"), lines


CLI_CASES = [
    ("billion-laughs", _laughs_lists(), ALIASES),
    ("deep-900", _nest("list", 900), "nested too deeply"),
    ("400-digits", NUMBERS[0][1], "integer too large"),
    ("control-character", CHARACTERS[0][1], "control character"),
]


@pytest.mark.parametrize(("text", "words"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_validate_refuses_each_in_one_line_with_exit_2(tmp_path, text, words):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    result = run_cli("validate", "bad.yaml", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("groundling: error: bad.yaml:") and words in lines[0], lines
    assert "Traceback" not in result.stderr


def test_every_reproduction_fails_fast(tmp_path):
    """Within a second each (the issue measured 18-30 s for billion laughs); a generous bound, the figures printed."""
    texts = [c[1] for c in LAUGHS + NUMBERS + CHARACTERS] + [c[1] for c in NESTING]
    big = "name: t\nroot:\n  sequence:\n" + "    - succeed\n" * ((MAX_TREE_BYTES - 40) // 14)  # 1 MiB of valid nodes
    almost = "name: t\nroot:\n  sequence:\n" + "    - succeed\n" * (MAX_BEHAVIOURS - 2) + "    - maybe\n"  # built, then refused
    texts += [big, almost]
    worst = 0.0
    for text in texts:
        started = time.perf_counter()
        with pytest.raises(TreeError):
            load_tree_text(text)
        worst = max(worst, time.perf_counter() - started)
    print(f"slowest refusal of {len(texts)}: {worst:.3f} s")
    assert worst < 10.0


def test_too_many_values_are_refused_before_construction():
    text = "name: t\nroot:\n  sequence:\n" + "    - succeed\n" * MAX_NODES
    with pytest.raises(TreeError) as caught:
        load_tree_text(text)
    # seven values (the document, name, t, root, its mapping, sequence, the list) come before the items
    _check_one_line(caught.value, "<inline>", 3 + MAX_NODES - 6, [f"too many values in one tree file (the limit is {MAX_NODES})"])


def test_inline_trees_load_and_name_no_file(runtime):
    tree = load_tree_text(
        "name: inline\nblackboard: {/task/n: 3}\nroot:\n  sequence:\n    - do: probe.record\n      with: {label: a}\n    - succeed\n",
        runtime.behaviours(),
        runtime.plugins.unavailable(),
    )
    assert tree.name == "inline" and str(tree.file) == "<inline>" and tree.blackboard == {"/task/n": 3}
    assert {str(source) for source in tree.sources.values()} == {"<inline>:4", "<inline>:5", "<inline>:7"}
    with pytest.raises(TreeError, match=r"^task-7:3: unknown behaviour 'nobody.nothing'"):
        load_tree_text("name: t\nroot:\n  do: nobody.nothing\n", {}, origin="task-7")
    with pytest.raises(TreeError, match=r"^<task a//\.\./b>:3: "):  # an origin is a name, not a path to normalise
        load_tree_text("name: t\nroot:\n  do: nobody.nothing\n", {}, origin="<task a//../b>")


def test_inline_trees_may_not_include_files(tmp_path, monkeypatch):
    (tmp_path / "leaf.yaml").write_text("name: leaf\nroot: succeed\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    for target in ("leaf.yaml", str(tmp_path / "leaf.yaml"), "/etc/passwd"):
        with pytest.raises(TreeError) as caught:
            load_tree_text(f"name: t\nroot:\n  sequence:\n    - succeed\n    - subtree: {target}\n")
        _check_one_line(caught.value, "<inline>", 5, ["'subtree' includes are not allowed in an inline tree"])


def test_inline_trees_must_be_text():
    with pytest.raises(TreeError, match=r"^<inline>:0: a tree is text; got bytes$"):
        load_tree_text(b"name: t\nroot: succeed\n")  # type: ignore[arg-type]


def test_includes_nest_only_so_deep(tmp_path):
    count = MAX_INCLUDE_DEPTH + 4
    for i in range(count):
        (tmp_path / f"t{i}.yaml").write_text(f"name: t{i}\nroot:\n  subtree: t{i + 1}.yaml\n", encoding="utf-8")
    (tmp_path / f"t{count}.yaml").write_text("name: leaf\nroot: succeed\n", encoding="utf-8")
    with pytest.raises(TreeError) as caught:
        load_tree(tmp_path / "t0.yaml")
    _check_one_line(caught.value, str(tmp_path / f"t{MAX_INCLUDE_DEPTH}.yaml"), 3, ["subtree includes nested too deeply"])


def test_doubling_includes_cannot_grow_a_tree_without_bound(tmp_path):
    levels = 15  # 2**15 leaves, more than MAX_BEHAVIOURS
    for i in range(levels):
        (tmp_path / f"d{i}.yaml").write_text(f"name: d{i}\nroot:\n  sequence:\n    - subtree: d{i + 1}.yaml\n    - subtree: d{i + 1}.yaml\n", encoding="utf-8")
    (tmp_path / f"d{levels}.yaml").write_text("name: leaf\nroot: succeed\n", encoding="utf-8")
    assert 2**levels > MAX_BEHAVIOURS
    with pytest.raises(TreeError, match=f"too many behaviours in one tree \\(the limit is {MAX_BEHAVIOURS}"):
        load_tree(tmp_path / "d0.yaml")
    assert len(load_tree(tmp_path / "d5.yaml").nodes()) == 2**11 - 1  # a modest fan-out loads


_FRAGMENTS = [
    "!!timestamp ",
    "!!float ",
    "!!int ",
    "!!binary ",
    "!!set ",
    "!!omap ",
    "!!python/object ",
    "!foo ",
    "&a ",
    "*a ",
    "<<: ",
    "? ",
    "[",
    "]",
    "{",
    "}",
    ": ",
    "- ",
    "\n",
    "\n  ",
    "'",
    '"',
    "#",
    "%",
    "---\n",
    "2001-13-45",
    "1:2:3",
    "0x",
    "9" * 30,
    "1e999",
    ".nan",
    "~",
    "\t",
    "\\",
    "é",
    "\x00",
    "\x85",
    "\u2028",
    "\ufeff",
    "subtree: x.yaml\n",
]


def _mutate(text: str, rng: random.Random) -> str:
    for _ in range(rng.randint(1, 4)):
        at = rng.randrange(len(text) + 1)
        choice = rng.random()
        values = [i + 2 for i in range(len(text)) if text.startswith(": ", i)]
        if choice < 0.3 and values:  # a value position: where tags and odd scalars reach the constructors
            at = rng.choice(values)
            text = text[:at] + rng.choice(_FRAGMENTS) + rng.choice(_FRAGMENTS) + text[at:]
        elif choice < 0.5:
            text = text[:at] + rng.choice(_FRAGMENTS) + text[at:]
        elif choice < 0.7:
            text = text[:at] + text[at + rng.randint(1, 8) :]
        else:
            text = text[:at] + chr(rng.randrange(0x20, 0x7F)) + text[at + 1 :]
    return text


def test_mutated_shipped_trees_give_a_tree_or_one_tree_error(runtime):
    """Random edits of the shipped trees (seeded): the loader either loads or raises one TreeError line, nothing else."""
    from conftest import REPO

    originals = [p.read_text(encoding="utf-8") for p in sorted((REPO / "trees").rglob("*.yaml"))]
    assert originals
    rng = random.Random(14)
    outcomes = {"loaded": 0, "refused": 0}
    for _ in range(1500):
        text = _mutate(rng.choice(originals), rng)
        try:
            load_tree_text(text, runtime.behaviours(), runtime.plugins.unavailable())
            outcomes["loaded"] += 1
        except TreeError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("<inline>:"), exc
            outcomes["refused"] += 1
    assert outcomes["refused"] > 1000, outcomes


@pytest.mark.parametrize(
    ("value", "kind"),
    [
        ("2001-13-45", "timestamp"),
        ("2001-12-14t21:59:43.10-99:00", "timestamp"),
        ("!!timestamp 'x'", "timestamp"),
        ("!!float 'abc'", "float"),
        ("!!int 'abc'", "integer"),
        ("!!bool 'abc'", "bool"),
    ],
)
def test_scalars_pyyaml_cannot_construct_are_one_line(value, kind):
    with pytest.raises(TreeError) as caught:  # PyYAML raises ValueError / AttributeError for these
        load_tree_text(f"name: t\nroot: succeed\nblackboard:\n  /a: [1, {{b: {value}}}]\n")
    _check_one_line(caught.value, "<inline>", 4, [f"not a valid {kind}"])
