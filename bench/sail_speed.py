"""The demonstration-trained RCL parser on SAIL: training time for one fold and parse latency per sentence.

Trains on two maps' single sentences (one core: the learner is single
threaded), then reads every single sentence of the third map (n-best 1),
timing each. The maps' transition tables are built inside the timed
training (they are part of what a fold costs). Targets: train_seconds < 600,
parse_p50_ms < 50. Run from the repository root:
``python bench/sail_speed.py --data DIR [--test L]`` with DIR the SAIL
corpus's directory.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from groundling.plugins.actuators.navigator.sail.corpus import load_corpus
from groundling.plugins.parsers.rcl.demonstrations.evaluation import fit_maps, pose_spec
from groundling.plugins.parsers.rcl.demonstrations.learner import Instruction


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, metavar="DIR", help="the SAIL corpus's directory")
    ap.add_argument("--test", default="L", help="the held-out map (default: %(default)s)")
    args = ap.parse_args()
    corpus = load_corpus(args.data)
    train = [m for m in sorted(corpus.maps) if m != args.test]
    began = time.perf_counter()
    model = fit_maps(corpus, train)
    train_seconds = time.perf_counter() - began
    print(f"trained on {model.info_['n_train']} sentences of {'+'.join(train)} in {train_seconds:.1f} s", file=sys.stderr)
    sail = corpus.maps[args.test]
    model.read(Instruction("go forward", sail.map, (next(iter(sail.map.nodes)), "N")))  # the test map's table, built once
    latencies = []
    for e in corpus.single:
        if e.map == args.test:
            began = time.perf_counter()
            model.read(Instruction(e.text, sail.map, pose_spec(sail, e.start)), nbest=1)
            latencies.append((time.perf_counter() - began) * 1000)
    latencies.sort()
    p50 = statistics.median(latencies)
    p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
    print(
        json.dumps(
            {
                "train_seconds": round(train_seconds, 1),
                "parse_p50_ms": round(p50, 2),
                "parse_p99_ms": round(p99, 2),
                "n_train": model.info_["n_train"],
                "n_parsed": len(latencies),
                "targets_met": train_seconds < 600 and p50 < 50,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
