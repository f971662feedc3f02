"""The RCL parser's training time on the whole shipped corpus and its parse latency per sentence.

Training is timed once on the full corpus (one core; the learner is single
threaded); latency is measured by parsing every corpus sentence with the model
just trained (n-best 5). Targets: train_seconds < 120, parse_p50_ms < 50.
Run from the repository root: ``python bench/parser_speed.py [--learner segmental|ccg]``
(default: the default learner).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from groundling.plugins.parsers.rcl.evaluation.parses import load_corpus
from groundling.plugins.parsers.rcl.learners import DEFAULT, LEARNERS, learner
from groundling.resources import shipped_data_dir


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--learner", choices=sorted(LEARNERS), default=DEFAULT)
    args = ap.parse_args()
    examples = load_corpus(shipped_data_dir() / "corpus" / "directions.jsonl")
    began = time.perf_counter()
    parser = learner(args.learner)().fit([e.text for e in examples], [e.rcl for e in examples])
    train_seconds = time.perf_counter() - began
    print(f"trained on {len(examples)} pairs in {train_seconds:.1f} s", file=sys.stderr)
    latencies = []
    for example in examples:
        began = time.perf_counter()
        parser.parse(example.text, nbest=5)
        latencies.append((time.perf_counter() - began) * 1000)
    latencies.sort()
    p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
    print(
        json.dumps(
            {
                "train_seconds": round(train_seconds, 2),
                "parse_p50_ms": round(statistics.median(latencies), 2),
                "parse_p99_ms": round(p99, 2),
                "pairs": len(examples),
                "learner": args.learner,
                "targets_met": train_seconds < 120 and statistics.median(latencies) < 50,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
