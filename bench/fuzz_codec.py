"""A seeded mutation fuzzer of the bus codec: 0 escapes is the target.

Every registered message type is imported (the modules that declare one are
found by reading the sources for ``@message(``), encoded from valid examples
(:mod:`groundling.bus.examples`), and mutated the ways a buggy or hostile peer
could (:mod:`groundling.bus.mutations`: header values swapped for other types,
huge numbers, NaN, deep nesting, missing and extra keys, other types' names,
array descriptions, truncation, bit flips, length fields, NaN in buffers,
random bytes). Each case is decoded; the outcome is:

* ``refused``: :func:`~groundling.bus.codec.decode` raised ``MessageError``
  (counted by kind in ``refused_by_kind``);
* ``accepted``: it returned a message that passes the field checks again and
  encodes and decodes once more (counted by type in ``accepted_by_type``);
* an escape: anything else, counted by exception type in ``escapes``. The
  codec's own last line of defence (an unexpected exception turned into
  ``MessageError("internal")``) is counted as an escape too, as
  ``internal:<ExceptionType>`` — the aim is that it is never reached.

Run from the repository root: ``python bench/fuzz_codec.py [--cases N] [--seed S]``.
Progress goes to stderr; the last line of stdout is one JSON object
``{"cases", "escapes", "refused", "accepted", "seconds", ...}``. Exit status 1
when there were escapes.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import sys
import time

from groundling.bus.codec import boundary_escapes, encode
from groundling.bus.examples import examples, import_message_modules
from groundling.bus.mutations import mutate, outcome


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=100_000, help="number of mutated inputs (default 100000)")
    p.add_argument("--seed", type=int, default=14, help="random seed (default 14)")
    p.add_argument("--show", type=int, default=3, help="escaping inputs to print to stderr, per exception type (default 3)")
    args = p.parse_args(argv)
    if args.cases < 1:
        p.error("--cases must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    modules = import_message_modules(["groundling", "groundling.plugins"])
    by_type, missing = examples()
    frames = [encode(m) for msgs in by_type.values() for m in msgs]
    print(
        f"fuzzing {len(by_type)} message types ({len(frames)} examples) from {len(modules)} modules; no example for: {', '.join(missing) or 'none'}",
        file=sys.stderr,
    )
    rng = random.Random(args.seed)
    escapes: collections.Counter[str] = collections.Counter()
    refused: collections.Counter[str] = collections.Counter()
    accepted: collections.Counter[str] = collections.Counter()
    shown: collections.Counter[str] = collections.Counter()
    before = boundary_escapes()
    start = time.perf_counter()
    for case in range(1, args.cases + 1):
        data = mutate(rng, rng.choice(frames), frames)
        result, detail = outcome(data)
        if result == "refused":
            refused[detail] += 1
            if detail == "internal":
                escapes["internal"] += 1
        elif result == "accepted":
            accepted[detail] += 1
        else:
            escapes[detail] += 1
            if shown[detail] < args.show:
                shown[detail] += 1
                print(f"escape {detail} on case {case}: {data[:300]!r}", file=sys.stderr)
        if case % 10_000 == 0:
            print(f"{case} cases, {sum(escapes.values())} escapes, {time.perf_counter() - start:.1f} s", file=sys.stderr)
    seconds = time.perf_counter() - start
    after = boundary_escapes()
    for name, count in after.items():  # which exceptions the codec's last line of defence caught
        if count - before.get(name, 0):
            escapes[f"internal:{name}"] += count - before.get(name, 0)
    if escapes.get("internal"):
        del escapes["internal"]  # named by exception type above
    report = {
        "cases": args.cases,
        "escapes": dict(sorted(escapes.items())),
        "refused": sum(refused.values()),
        "accepted": sum(accepted.values()),
        "seconds": round(seconds, 2),
        "seed": args.seed,
        "types": len(by_type),
        "types_without_example": missing,
        "refused_by_kind": dict(sorted(refused.items())),
        "accepted_by_type": dict(sorted(accepted.items())),
    }
    print(json.dumps(report))
    return 1 if escapes else 0


if __name__ == "__main__":
    sys.exit(main())
