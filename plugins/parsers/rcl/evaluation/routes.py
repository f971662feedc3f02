"""End-to-end route following: parse each sentence, run the programs on the navigator, compare paths.

With held-out authors (the default) the route cases are split by author into
folds; for each fold a parser is trained on the corpus sentences of the other
authors only, and the fold's cases are followed with it — the parser never saw
how those people write. Success is reported with recovery (next-best readings
when a sentence fails) and without (best reading only, as the original system).
"""

from __future__ import annotations

import random
import typing
from pathlib import Path

from groundling.plugins.actuators.navigator.routes import RouteCase, collapse, follow, load_cases, maps_of, split_sentences
from groundling.plugins.parsers.rcl.evaluation.parses import load_corpus
from groundling.progress import Progress


def _follow_all(parser: typing.Any, cases: typing.Sequence[RouteCase], nbest: int, label: str) -> dict[str, int]:
    worlds = maps_of(cases)
    counts = {"n": 0, "success": 0, "success_no_recovery": 0, "fallbacks": 0}
    cache: dict[str, list] = {}
    with Progress(len(cases), label) as bar:
        for case in cases:
            readings = []
            for sentence in split_sentences(case.instruction):
                if sentence not in cache:
                    cache[sentence] = [program for program, _ in parser.parse(sentence, nbest)]
                readings.append(cache[sentence])
            world = worlds[case.map]
            recovered = follow(world, case.start, case.heading, readings, recover=True)
            plain = follow(world, case.start, case.heading, readings, recover=False)
            counts["n"] += 1
            counts["success"] += collapse(recovered.path) == case.path
            counts["success_no_recovery"] += collapse(plain.path) == case.path
            counts["fallbacks"] += recovered.fallbacks
            bar.advance()
    return counts


def evaluate_routes(paths: typing.Sequence[Path], *, model: str | None, folds: int, nbest: int, seed: int,
                    corpus: Path, learner_name: str | None = None) -> dict[str, typing.Any]:
    """Route success per file and overall; per-fold parsers are of learner ``learner_name`` (default learner)."""
    from groundling.plugins.parsers.rcl.learners import DEFAULT, learner
    from groundling.plugins.parsers.rcl.plugin import load_model

    make_parser = learner(learner_name or DEFAULT)
    sets = {Path(p).stem: load_cases(p) for p in paths}
    results: dict[str, dict[str, int]] = {name: {"n": 0, "success": 0, "success_no_recovery": 0, "fallbacks": 0} for name in sets}
    if model is not None:
        parser = load_model(model)
        for name, cases in sets.items():
            results[name] = _follow_all(parser, cases, nbest, f"routes {name}")
        held_out = False
    else:
        examples = load_corpus(corpus)
        authors = sorted({e.author for e in examples})
        random.Random(seed).shuffle(authors)
        groups = [set(authors[i::folds]) for i in range(min(folds, len(authors)))]
        for number, group in enumerate(groups, 1):
            parser = make_parser().fit([(e.text, e.rcl) for e in examples if e.author not in group])
            for name, cases in sets.items():
                mine = [c for c in cases if c.authors and set(c.authors) <= group]
                fold = _follow_all(parser, mine, nbest, f"fold {number}/{len(groups)} routes {name}")
                results[name] = {k: results[name][k] + fold[k] for k in fold}
        held_out = True

    def rates(counts: dict[str, int]) -> dict[str, typing.Any]:
        n = counts["n"]
        return {"success": round(counts["success"] / n, 4) if n else 0.0,
                "success_no_recovery": round(counts["success_no_recovery"] / n, 4) if n else 0.0,
                "fallbacks": counts["fallbacks"], "n": n}

    total = {k: sum(r[k] for r in results.values()) for k in ("n", "success", "success_no_recovery", "fallbacks")}
    return {**rates(total), "held_out_authors": held_out, "learner": None if model else (learner_name or DEFAULT), **{name: rates(r) for name, r in results.items()}}
