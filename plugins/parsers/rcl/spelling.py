"""Spelling correction for unknown words: the known word a typo most likely is.

People mistype by a letter or two — a swapped pair ("hte", "rigth"), one
letter too many or too few ("halway", "untill"), a neighbouring key. They
rarely change a word's first letter unless by swapping the first two. A word
that only *looks* like a known word ("alright" / "right", "might" / "right")
is a different word, not a typo, and must stay unknown: substituting it would
invent a side the speaker never meant. So a known word is a correction when

- it starts with the same letter, or the first two letters are swapped, and
- its optimal-string-alignment distance (insert, delete, substitute or swap
  adjacent letters, each 1) is at most 1 for words of up to five letters and
  at most 2 for longer ones;

among corrections the closest wins, then the most frequent in training, then
the first alphabetically (deterministic).

The module holds :func:`distance` and :class:`Speller`.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable, Mapping

__all__ = ["Speller", "distance"]


def distance(a: str, b: str, limit: int = 3) -> int:
    """Optimal string alignment distance between ``a`` and ``b`` (``limit`` + 1 once it exceeds ``limit``)."""
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    previous2: list[int] = []
    previous = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        current = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            current[j] = min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                current[j] = min(current[j], previous2[j - 2] + 1)
        if min(current) > limit:
            return limit + 1
        previous2, previous = previous, current
    return previous[len(b)]


def _same_start(a: str, b: str) -> bool:
    return a[:1] == b[:1] or (len(a) > 1 and len(b) > 1 and a[0] == b[1] and a[1] == b[0])


class Speller:
    """Corrections of unknown words against a vocabulary with its training counts (cached per word)."""

    def __init__(self, counts: Mapping[str, int] | Iterable[str]) -> None:
        self.counts = dict(counts) if isinstance(counts, Mapping) else collections.Counter(counts)
        self._by_start: dict[str, list[str]] = collections.defaultdict(list)
        for word in self.counts:
            if word:
                self._by_start[word[0]].append(word)
        self._cache: dict[str, str | None] = {}

    def correct(self, word: str) -> str | None:
        """The known word ``word`` is a typo of, or None."""
        if word in self.counts:
            return word
        if word not in self._cache:
            self._cache[word] = self._closest(word)
        return self._cache[word]

    def _closest(self, word: str) -> str | None:
        if len(word) < 2:
            return None
        limit = 1 if len(word) <= 5 else 2
        candidates = set(self._by_start.get(word[0], ())) | set(self._by_start.get(word[1], ()))
        best: tuple[int, int, str] | None = None
        for known in candidates:
            if not _same_start(word, known):
                continue
            d = distance(word, known, limit)
            if d <= limit:
                key = (d, -self.counts[known], known)
                if best is None or key < best:
                    best = key
        return best[2] if best else None
