"""The chart: CKY parsing with a beam over typed categorial derivations, scored log-linearly.

A category is the type of a meaning: ``t``, ``n`` or ``loc`` for a closed one,
and a function type (the types of ``$0``, ``$1`` ... and of the body) for a
lambda. The combinators are

* application: a function next to a closed argument of its ``$0`` type, on
  either side. Which side an item takes its argument from is a learned feature
  (``dir|entry|argument|side``) rather than a slash fixed in the lexicon;
* sequence: two adjacent closed ``t`` meanings make their ``do-sequentially``
  (the clause combination of docs/formats.md), with a feature on the two head terms;
* skipping: a word may be left out of the derivation (Zettlemoyer & Collins
  2007), with a learned per-word feature; a word is absorbed by the item to its
  right, and trailing words by the item ending before them, so each skip
  pattern has one derivation.

Each chart item is one (span, meaning) with every derivation that reaches it
(a packed forest): its log inside score sums them, and :func:`expectations`
runs the outside pass that gives expected feature counts under the
distribution over the beam's complete parses, which the gradient of the
conditional log-likelihood needs.

The module holds :class:`Item`, :func:`parse_chart` and :func:`expectations`.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Mapping, Sequence

from . import meaning as M
from .language import T

__all__ = ["Item", "expectations", "parse_chart"]

Features = Mapping[str, float]


class Item:
    """One chart entry: a meaning over a span, its log inside score and its derivations.

    A derivation is (local score, local features, children); the children are items.
    """

    __slots__ = ("applied", "derivations", "head", "meaning", "order", "score")

    def __init__(self, meaning: M.Meaning, head: int, applied: int) -> None:
        self.meaning = meaning
        self.score = -math.inf
        self.derivations: list[tuple[float, Features, tuple[Item, ...]]] = []
        self.head = head  # lexicon entry whose arguments are being filled (-1 for rule results)
        self.applied = applied  # how many of the head's arguments are filled
        self.order = 0

    def add(self, local: float, features: Features, children: tuple[Item, ...]) -> None:
        total = local + sum(child.score for child in children)
        self.derivations.append((local, features, children))
        if total > self.score:
            self.score, other = total, self.score
        else:
            other = total
        if other > -math.inf:
            self.score += math.log1p(math.exp(other - self.score))


def parse_chart(
    tokens: Sequence[str],
    lexical: Callable[[int, int], list[tuple[M.Meaning, Features, int]]],
    weights: Mapping[str, float],
    beam: int,
    keep: Callable[[M.Meaning], bool] | None = None,
) -> list[Item]:
    """Closed items of type t over the whole of ``tokens``, best first.

    ``lexical(i, j)`` gives the lexical items for ``tokens[i:j]`` as (meaning,
    features, entry index). ``keep`` (when given) drops chart items whose meaning
    cannot be part of the wanted program: the gold-constrained parse of training.
    """
    n = len(tokens)
    if n == 0:
        return []

    def score_of(features: Features) -> float:
        return sum(weights.get(key, 0.0) * value for key, value in features.items())

    skip = [{f"skip|{word}": 1.0} for word in tokens]
    skip_score = [score_of(f) for f in skip]
    chart: dict[tuple[int, int], list[Item]] = {}
    counter = 0
    for length in range(1, n + 1):
        for i in range(0, n - length + 1):
            j = i + length
            cell: dict[M.Meaning, Item] = {}

            def item(meaning: M.Meaning, head: int, applied: int, cell: dict[M.Meaning, Item] = cell) -> Item:
                found = cell.get(meaning)
                if found is None:
                    found = cell[meaning] = Item(meaning, head, applied)
                return found

            for meaning, feats, entry in lexical(i, j):
                item(meaning, entry, 0).add(score_of(feats), feats, ())
            if length > 1:
                for child in chart[(i + 1, j)]:  # word i skipped, absorbed by the item to its right
                    item(child.meaning, child.head, child.applied).add(skip_score[i], skip[i], (child,))
                if j == n:  # trailing words skipped, absorbed by the item before them
                    for k in range(i + 1, n):
                        trail: dict[str, float] = {}
                        for w in range(k, n):
                            for key in skip[w]:
                                trail[key] = trail.get(key, 0.0) + 1.0
                        extra = sum(skip_score[k:n])
                        for child in chart[(i, k)]:
                            item(child.meaning, child.head, child.applied).add(extra, trail, (child,))
                for k in range(i + 1, j):
                    left, right = chart[(i, k)], chart[(k, j)]
                    if left and right:
                        _combine(item, left, right, weights)
            kept = [it for it in cell.values() if keep is None or keep(it.meaning)]
            kept.sort(key=lambda it: -it.score)
            kept = kept[:beam]
            for it in kept:
                counter += 1
                it.order = counter
            chart[(i, j)] = kept
    return [it for it in chart[(0, n)] if M.is_closed(it.meaning) and M.node_type(it.meaning[1]) == T]


def _split(items: list[Item]) -> tuple[dict[str, list[Item]], dict[str, list[Item]]]:
    """Items by the type they take next (functions) and by their type (closed meanings)."""
    functions: dict[str, list[Item]] = {}
    closed: dict[str, list[Item]] = {}
    for it in items:
        types, body = it.meaning
        if types:
            functions.setdefault(types[0], []).append(it)
        else:
            closed.setdefault(M.node_type(body), []).append(it)
    return functions, closed


def _combine(item: Callable[[M.Meaning, int, int], Item], left: list[Item], right: list[Item], weights: Mapping[str, float]) -> None:
    left_functions, left_closed = _split(left)
    right_functions, right_closed = _split(right)
    for type_, functions in left_functions.items():  # a takes b from its right
        for a in functions:
            for b in right_closed.get(type_, ()):
                key = f"dir|{a.head}|{a.applied}|R"
                item(M.apply(a.meaning, b.meaning[1]), a.head, a.applied + 1).add(weights.get(key, 0.0), {key: 1.0}, (a, b))
    for type_, functions in right_functions.items():  # b takes a from its left
        for b in functions:
            for a in left_closed.get(type_, ()):
                key = f"dir|{b.head}|{b.applied}|L"
                item(M.apply(b.meaning, a.meaning[1]), b.head, b.applied + 1).add(weights.get(key, 0.0), {key: 1.0}, (a, b))
    seq_weight = weights.get("seq", 0.0)
    for a in left_closed.get(T, ()):
        for b in right_closed.get(T, ()):
            ba, bb = a.meaning[1], b.meaning[1]
            key = f"seq|{ba[0]}|{bb[0]}"
            item(((), M.sequence(ba, bb)), -1, 0).add(weights.get(key, 0.0) + seq_weight, {key: 1.0, "seq": 1.0}, (a, b))


def expectations(roots: Sequence[Item]) -> dict[str, float]:
    """Expected feature counts over the derivations of ``roots``, weighted by each root's share of the total."""
    if not roots:
        return {}
    top = max(r.score for r in roots)
    norm = sum(math.exp(r.score - top) for r in roots)
    mass: dict[int, float] = {}
    items: dict[int, Item] = {}
    for r in roots:
        mass[id(r)] = mass.get(id(r), 0.0) + math.exp(r.score - top) / norm
        items[id(r)] = r
    out: dict[str, float] = {}
    heap = [(-r.order, id(r)) for r in roots]
    heapq.heapify(heap)
    while heap:
        _, key = heapq.heappop(heap)  # parents before children
        if key not in items:
            continue
        node = items.pop(key)
        m = mass.pop(key)
        for local, feats, children in node.derivations:
            q = m * math.exp(local + sum(c.score for c in children) - node.score)
            if q < 1e-12:
                continue
            for name, value in feats.items():
                out[name] = out.get(name, 0.0) + q * value
            for child in children:
                if id(child) not in items:
                    items[id(child)] = child
                    heapq.heappush(heap, (-child.order, id(child)))
                mass[id(child)] = mass.get(id(child), 0.0) + q
    return out
