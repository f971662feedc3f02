"""End-to-end route following: parse each sentence, run the programs on the navigator, compare paths.

With held-out authors (the default) the route cases are split by author into
folds; for each fold a parser is trained on the corpus sentences of the other
authors only, and the fold's cases are followed with it — the parser never saw
how those people write. Cases that name no authors (a user's own route file)
cannot be held out by author: they are followed with the default model
instead, provided none of their sentences is in that model's training data
(the model file records what it was trained on); otherwise the command refuses
in one line, since the figure would not be a held-out one. Success is reported
with recovery (next-best readings when a sentence fails) and without (best
reading only, as the original system).
"""

from __future__ import annotations

import random
import typing
from pathlib import Path

from groundling.plugins.actuators.navigator.routes import RouteCase, collapse, follow, load_cases, maps_of, split_sentences
from groundling.plugins.parsers.rcl.evaluation.parses import load_corpus
from groundling.plugins.parsers.rcl.ordinals import tokenize
from groundling.progress import Progress


def _words(sentence: str) -> tuple[str, ...]:
    """A sentence as the parser reads it (case and punctuation aside), to find it in a corpus."""
    return tuple(tokenize(sentence)[0])


def training_sentences(parser: typing.Any) -> set[tuple[str, ...]]:
    """The sentences ``parser`` was trained on, from the record its model file keeps; ValueError if it cannot be known."""
    from groundling.models import file_digest
    from groundling.resources import shipped_data_dir

    record = getattr(parser, "info_", {}).get("trained_on")
    if not isinstance(record, dict) or not record.get("shipped"):
        raise ValueError("the default model does not record training data this command can read, so it cannot show the cases are held out")
    corpus = shipped_data_dir() / str(record.get("data"))
    if not corpus.is_file() or file_digest(corpus) != record.get("sha256"):
        raise ValueError(f"the default model was trained on a version of {record.get('data')} that is not the shipped one")
    return {_words(e.text) for e in load_corpus(corpus)}


def _check_held_out(parser: typing.Any, sets: dict[str, list[RouteCase]]) -> None:
    """ValueError (one line) unless no sentence of the cases is in the parser's training data."""
    seen = training_sentences(parser)
    sentences = [s for cases in sets.values() for c in cases for s in split_sentences(c.instruction)]
    inside = sum(_words(s) in seen for s in sentences)
    if inside:
        raise ValueError(
            f"{inside} of the {len(sentences)} sentences of route cases without authors are in the default model's training corpus, "
            "so its success on them would not be held out: give every case its authors (held-out author folds) or pass --model "
            "with a model trained without them"
        )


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


def evaluate_routes(
    paths: typing.Sequence[Path], *, model: str | None, folds: int, nbest: int, seed: int, corpus: Path, learner_name: str | None = None
) -> dict[str, typing.Any]:
    """Route success per file and overall; per-fold parsers are of learner ``learner_name`` (default learner)."""
    from groundling.plugins.parsers.rcl.learners import DEFAULT, learner
    from groundling.plugins.parsers.rcl.plugin import load_model

    make_parser = learner(learner_name or DEFAULT)
    sets = {Path(p).stem: load_cases(p) for p in paths}
    results: dict[str, dict[str, int]] = {name: {"n": 0, "success": 0, "success_no_recovery": 0, "fallbacks": 0} for name in sets}
    cases_all = [c for cases in sets.values() for c in cases]
    authorless = [c for c in cases_all if not c.authors]
    protocol = "model" if model is not None else "author_folds"
    if model is None and authorless:
        if len(authorless) < len(cases_all):
            raise ValueError(
                f"{len(authorless)} of the {len(cases_all)} route cases name no authors: give every case its authors "
                "(held-out author folds) or none (the default model, if the cases are not in its training data)"
            )
        protocol = "default_model"
    if protocol != "author_folds":
        parser = load_model(model)
        if protocol == "default_model":
            _check_held_out(parser, sets)
        for name, cases in sets.items():
            results[name] = _follow_all(parser, cases, nbest, f"routes {name}")
        held_out = protocol == "default_model"
    else:
        examples = load_corpus(corpus)
        authors = sorted({e.author for e in examples})
        random.Random(seed).shuffle(authors)
        groups = [set(authors[i::folds]) for i in range(min(folds, len(authors)))]
        for number, group in enumerate(groups, 1):
            train = [e for e in examples if e.author not in group]
            parser = make_parser().fit([e.text for e in train], [e.rcl for e in train])
            for name, cases in sets.items():
                mine = [c for c in cases if c.authors and set(c.authors) <= group]
                fold = _follow_all(parser, mine, nbest, f"fold {number}/{len(groups)} routes {name}")
                results[name] = {k: results[name][k] + fold[k] for k in fold}
        held_out = True

    def rates(counts: dict[str, int]) -> dict[str, typing.Any]:
        n = counts["n"]
        return {
            "success": round(counts["success"] / n, 4) if n else 0.0,
            "success_no_recovery": round(counts["success_no_recovery"] / n, 4) if n else 0.0,
            "fallbacks": counts["fallbacks"],
            "n": n,
        }

    total = {k: sum(r[k] for r in results.values()) for k in ("n", "success", "success_no_recovery", "fallbacks")}
    return {
        **rates(total),
        "held_out_authors": held_out and protocol == "author_folds",
        "held_out": held_out,
        "protocol": protocol,
        "learner": (learner_name or DEFAULT) if protocol == "author_folds" else None,
        **{name: rates(r) for name, r in results.items()},
    }
