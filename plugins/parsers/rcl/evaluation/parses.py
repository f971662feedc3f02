"""Measuring a parser: exact-match precision, recall and F1, cross-validated or split by author.

A parse is correct when its best program equals the gold program (canonical
trees equal, docs/formats.md). Precision counts over the sentences that got a parse,
recall over all of them: a parser that says "no parse" loses recall, not
precision. Folds are seeded; a split by author keeps every author's sentences
on one side, so the test sentences come from people the learner never read.
"""

from __future__ import annotations

import dataclasses
import json
import random
import typing
from pathlib import Path

from groundling.plugins.parsers.rcl.language import equal, read_program
from groundling.progress import Progress


@dataclasses.dataclass(frozen=True)
class Example:
    text: str
    rcl: str
    author: str = ""


@dataclasses.dataclass
class Scores:
    correct: int = 0
    parsed: int = 0
    n: int = 0

    def add(self, other: Scores) -> Scores:
        return Scores(self.correct + other.correct, self.parsed + other.parsed, self.n + other.n)

    def as_dict(self) -> dict[str, typing.Any]:
        precision = self.correct / self.parsed if self.parsed else 0.0
        recall = self.correct / self.n if self.n else 0.0
        f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
        return {"precision": round(precision, 4), "recall": round(recall, 4), "f1": round(f1, 4), "n": self.n, "parsed": self.parsed, "correct": self.correct}


def load_corpus(path: str | Path) -> list[Example]:
    """The JSONL corpus; a bad line is a one-line ValueError naming it."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror}") from None
    examples = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            read_program(data["rcl"])
            examples.append(Example(str(data["text"]), str(data["rcl"]), str(data.get("author", ""))))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{number}: not a corpus pair ({exc})") from None
    if not examples:
        raise ValueError(f"{path}: no pairs")
    return examples


def score(parser: typing.Any, examples: typing.Sequence[Example], progress: Progress | None = None) -> Scores:
    """Exact-match counts of ``parser`` on ``examples``."""
    result = Scores()
    for example in examples:
        readings = parser.parse(example.text, nbest=1)
        result.n += 1
        if readings:
            result.parsed += 1
            result.correct += equal(readings[0][0], read_program(example.rcl))
        if progress is not None:
            progress.advance()
    return result


def folds(examples: typing.Sequence[Example], k: int, seed: int = 0, by_author: bool = False) -> list[list[int]]:
    """Indices of the test side of each fold."""
    indices = list(range(len(examples)))
    if by_author:
        authors = sorted({e.author for e in examples})
        if len(authors) < 2:
            raise ValueError("a split by author needs at least two authors")
        random.Random(seed).shuffle(authors)
        k = min(k, len(authors))
        groups = [authors[i::k] for i in range(k)]
        return [[i for i in indices if examples[i].author in group] for group in groups]
    random.Random(seed).shuffle(indices)
    return [sorted(indices[i::k]) for i in range(k)]


def cross_validate(
    make_parser: typing.Callable[[], typing.Any], examples: typing.Sequence[Example], k: int, seed: int = 0, by_author: bool = False
) -> dict[str, typing.Any]:
    """Train on k-1 folds, test on the held-out one, pooled over folds."""
    total = Scores()
    per_fold = []
    splits = folds(examples, k, seed, by_author)
    with Progress(len(examples), f"{len(splits)}-fold {'by-author ' if by_author else ''}cross-validation") as bar:
        for test in splits:
            held = set(test)
            train = [examples[i] for i in range(len(examples)) if i not in held]
            parser = make_parser().fit([e.text for e in train], [e.rcl for e in train])
            result = score(parser, [examples[i] for i in test], bar)
            per_fold.append(result.as_dict())
            total = total.add(result)
    return {**total.as_dict(), "folds": per_fold}
