"""How fast hostile tree files are refused: issue 14's reproductions through the loader and ``groundling validate``.

Before the limits, billion-laughs files ran 18-30 s into a MemoryError, 200-900
deep nesting raised RecursionError, a 400-digit ``times:`` OverflowError. Each
case here is written to a temporary file and

* loaded in-process with ``load_tree`` ``--repeat`` times (the median and the
  slowest refusal, seconds), and
* validated once with ``groundling validate FILE`` in a subprocess (exit code,
  the number of stderr lines, and the wall time including interpreter start-up).

Run from the repository root as ``python bench/tree_limits.py``. Progress goes to
stderr; the last line of stdout is one JSON object: ``{"cases": {NAME: {...}},
"slowest_load_seconds": S, "all_one_line_exit_2": true|false}``.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
import typing
from pathlib import Path

from groundling.trees.errors import TreeError
from groundling.trees.loader import load_tree
from groundling.trees.source import MAX_TREE_BYTES


def _laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _laughs_maps(levels: int = 9) -> str:
    lines = ["m0: &m0 {a: lol, b: lol, c: lol, d: lol, e: lol, f: lol, g: lol, h: lol, i: lol}"]
    lines += [f"m{i}: &m{i} {{{', '.join(f'{k}: *m{i - 1}' for k in 'abcdefghi')}}}" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def cases() -> dict[str, bytes]:
    """Every reproduction, as the bytes of a file."""
    text = {
        "billion-laughs-lists": _laughs(),
        "billion-laughs-maps": _laughs_maps(),
        "deep-lists-200": "name: t\nroot: " + "[" * 200 + "]" * 200 + "\n",
        "deep-lists-900": "name: t\nroot: " + "[" * 900 + "]" * 900 + "\n",
        "deep-maps-900": "name: t\nroot: " + "{a: " * 900 + "1" + "}" * 900 + "\n",
        "deep-block-maps-900": "name: t\nroot:\n" + "".join("  " * (i + 1) + "a:\n" for i in range(900)),
        "times-400-digits": "name: t\nroot:\n  retry: succeed\n  times: " + "9" * 400 + "\n",
        "control-character": "name: t\nroot:\n  say: 'a\x07b'\n",
        "passwd-like": "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n",
        "many-nodes-1MiB": "name: t\nroot:\n  sequence:\n" + "    - succeed\n" * ((MAX_TREE_BYTES - 40) // 14),
    }
    out = {name: t.encode("utf-8") for name, t in text.items()}
    out["huge-2MiB"] = b"name: t\nroot: succeed\ndescription: '" + b"x" * (2 * MAX_TREE_BYTES) + b"'\n"
    out["binary"] = random.Random(14).randbytes(64 * 1024)
    out["latin-1"] = "name: t\nroot:\n  say: café\n".encode("latin-1")
    return out


def measure(name: str, data: bytes, folder: Path, repeat: int) -> dict[str, object]:
    path = folder / f"{name}.yaml"
    path.write_bytes(data)
    times: list[float] = []
    message = ""
    for _ in range(repeat):
        started = time.perf_counter()
        try:
            load_tree(path)
        except TreeError as exc:
            message = str(exc)
        times.append(time.perf_counter() - started)
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "groundling.cli.main", "validate", path.name], cwd=folder, capture_output=True, text=True, timeout=120)
    cli_seconds = time.perf_counter() - started
    lines = result.stderr.strip().splitlines()
    return {
        "load_median_seconds": round(statistics.median(times), 4),
        "load_max_seconds": round(max(times), 4),
        "validate_exit": result.returncode,
        "validate_stderr_lines": len(lines),
        "validate_seconds": round(cli_seconds, 3),
        "message": message.split(": ", 1)[1] if ": " in message else message,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="in-process loads per case (default 5)")
    args = parser.parse_args(argv)
    report: dict[str, dict[str, typing.Any]] = {}
    with tempfile.TemporaryDirectory(prefix="tree-limits-") as tmp:
        for name, data in cases().items():
            report[name] = measure(name, data, Path(tmp), max(1, args.repeat))
            print(f"{name}: {report[name]}", file=sys.stderr)
    slowest = max(float(r["load_max_seconds"]) for r in report.values())
    ok = all(r["validate_exit"] == 2 and r["validate_stderr_lines"] == 1 for r in report.values())
    print(json.dumps({"cases": report, "slowest_load_seconds": slowest, "all_one_line_exit_2": ok}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
