"""An instruction's words as features, one list per word position.

Each position gets its word, the word's first four letters (so "carpeted"
shares with "carpet" and a misspelt "intersectoin" with "intersection") and
the word pair it starts. Nothing here knows what any word means: the pairing
of these features with a piece's symbols is what the learner learns.
"""

from __future__ import annotations

import re

__all__ = ["MAX_WORDS", "position_features", "tokens"]

MAX_WORDS = 60
"""Words of one sentence that are read; the rest are ignored (the corpus's longest sentence has 57)."""

_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")


def tokens(text: str) -> list[str]:
    """Lower-case words and numbers, apostrophes kept inside words ("don't"), at most :data:`MAX_WORDS`."""
    return _WORD.findall(text.lower())[:MAX_WORDS]


def position_features(words: list[str]) -> list[list[str]]:
    """The features of each word position: ``w=`` the word, ``p=`` its first four letters, ``b=`` the pair it starts."""
    out = []
    for i, word in enumerate(words):
        feats = [f"w={word}"]
        if len(word) > 4:
            feats.append(f"p={word[:4]}")
        if i + 1 < len(words):
            feats.append(f"b={word}_{words[i + 1]}")
        out.append(feats)
    return out
