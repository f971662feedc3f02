"""Lexicon induction: pairing word spans with program fragments by corpus co-occurrence.

For every training pair, every span of at most ``max_span`` words is a
candidate for every fragment :func:`~.meaning.pieces` splits the program into
(numbers the sentence writes become the NUM placeholder first, so "<N>" pairs
with "the number here"). Each candidate (w, r) is scored as in Kwiatkowski et
al. (2010) by ``p(w | r) + p(r | w)``, from counts of the training pairs in which
w occurs and r is a piece; for each span of each pair the best ``per_span``
fragments join the lexicon, and the score becomes the item's initial weight.

The module holds :func:`numbered` and :func:`induce`.
"""

from __future__ import annotations

from collections.abc import Sequence

from . import meaning as M
from .ordinals import PLACEHOLDER

__all__ = ["induce", "numbered"]


def numbered(node: M.Node, values: set[int]) -> M.Node:
    """``node`` with every integer the sentence writes (``values``) replaced by NUM."""
    if node[0] == "int":
        return M.NUM if node[1] in values else node
    if len(node) == 1:
        return node
    return (node[0], *(numbered(child, values) for child in node[1:]))


def _has_num(node: M.Node) -> bool:
    if node == M.NUM:
        return True
    if node[0] in ("int", "$") or len(node) == 1:
        return False
    return any(_has_num(child) for child in node[1:])


def induce(
    examples: Sequence[tuple[list[str], list[int | None], M.Node]],
    max_span: int = 4,
    max_size: int = 12,
    per_span: int = 3,
) -> dict[tuple[tuple[str, ...], M.Meaning], float]:
    """The induced lexicon: (words, meaning) -> co-occurrence score p(w|r) + p(r|w)."""
    span_bits: dict[tuple[str, ...], int] = {}
    piece_bits: dict[M.Meaning, int] = {}
    per_example = []
    for index, (tokens, values, tree) in enumerate(examples):
        bit = 1 << index
        numbers = {v for v in values if v is not None}
        found = M.pieces(numbered(tree, numbers), max_size)
        spans = {tuple(tokens[i:j]) for i in range(len(tokens)) for j in range(i + 1, min(len(tokens), i + max_span) + 1)}
        for span in spans:
            span_bits[span] = span_bits.get(span, 0) | bit
        for piece in found:
            piece_bits[piece] = piece_bits.get(piece, 0) | bit
        per_example.append((spans, [(p, _has_num(p[1])) for p in found]))
    span_count = {s: b.bit_count() for s, b in span_bits.items()}
    piece_count = {p: b.bit_count() for p, b in piece_bits.items()}
    lexicon: dict[tuple[tuple[str, ...], M.Meaning], float] = {}
    for spans, pieces in per_example:
        for span in spans:
            numbers_in_span = span.count(PLACEHOLDER)
            sb, sc = span_bits[span], span_count[span]
            scored = []
            for piece, has_num in pieces:
                if has_num and numbers_in_span != 1:
                    continue
                both = (sb & piece_bits[piece]).bit_count()
                scored.append((both / piece_count[piece] + both / sc, piece))
            scored.sort(key=lambda x: (-x[0], x[1]))
            for score, piece in scored[:per_span]:
                key = (span, piece)
                lexicon[key] = max(lexicon.get(key, 0.0), score)
    return lexicon
