"""The best readings of a sentence from a pose: pieces in order, each explained by the next span of words.

A reading splits the sentence's words into consecutive spans and gives each
span a piece (:mod:`.actions`); its score is the sum, over spans, of the
weights pairing the span's word features with the piece's symbols, plus each
piece's symbol biases. The pieces run one after the other from the start pose
(:class:`~.execution.Transitions`); a reading whose piece fails is no reading.

The search goes piece by piece (at most ``max_pieces``) with a beam: the
partial readings that end at the same word and pose are merged (the best is
kept: what follows cannot tell them apart), and the ``beam`` best go on. With
``path`` given (training) only readings whose every piece ends on the
demonstrated path, further along it, are kept, and a reading must end at the
path's end: the readings that agree with what the person did.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

__all__ = ["Reading", "SpanScores", "search"]


@dataclasses.dataclass(frozen=True)
class Reading:
    """One reading: its score, the pieces with their word spans and end poses ``(start, end, piece, pose)``, its first and last poses."""

    score: float
    spans: tuple[tuple[int, int, int, int], ...]
    start: int
    end: int


NULL_PRIOR = 0.5
"""How likely a word is, before any learning, to say nothing of the piece it stands in."""


def _soft(word_scores: np.ndarray, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``columns``: the span sums ``[j, k, row]`` of each word's alignment score, and the alignment posteriors.

    A word's score is the log of its exp-weights mixed over the row's columns:
    :data:`NULL_PRIOR` on the null column, the rest shared evenly by the
    others; so before learning every word scores 0 in every row, and a row
    with more symbols gains nothing by their number.
    """
    valid = columns >= 0
    content = (valid & (columns > 0)).sum(axis=1, keepdims=True)
    prior = np.where(columns == 0, NULL_PRIOR, (1.0 - NULL_PRIOR) / np.maximum(content, 1))
    prior = np.where(valid, np.where((columns == 0) & (content == 0), 1.0, prior), 1.0)
    log_prior = np.where(valid, np.log(prior), -np.inf)
    scores = word_scores[:, np.maximum(columns, 0)] + log_prior[None, :, :]  # [n, rows, k]
    top = scores.max(axis=2, keepdims=True)
    weights = np.exp(scores - top)
    total = weights.sum(axis=2, keepdims=True)
    per_word = (top + np.log(total))[:, :, 0]
    cumulative = np.vstack([np.zeros((1, columns.shape[0])), np.cumsum(per_word, axis=0)])
    return cumulative[None, :, :] - cumulative[:, None, :], weights / total


class SpanScores:
    """``table[j, k, piece]`` and ``context[j, k, pose]``: how well ``words[j:k]`` fit a piece and the pose it ends in.

    Each word is softly aligned to the piece's symbols or to the null symbol
    (column 0: a word that says nothing of the piece, "the", "you will"): it
    adds the log-sum-exp of its scores over them, so a filler word costs no
    piece much and the words' meanings can be learned from zero weights (all
    alignments start equally likely; a hard best alignment would leave every
    word on the null). The same words are aligned again to what the robot
    sees where the piece ends (``context``: the floor ahead, the item there
    ...), so "right onto the wood path" favours the turn that faces wood.
    ``word_scores`` is ``[n_words, n_symbols]``; ``symbols`` ``[n_pieces, k]``
    and ``seen`` ``[n_poses, k']`` are symbol columns, the null column 0
    among them, padded with -1; ``bias`` is ``[n_pieces]``.
    """

    def __init__(self, word_scores: np.ndarray, symbols: np.ndarray, bias: np.ndarray, seen: np.ndarray, seen_before: np.ndarray) -> None:
        self.n = word_scores.shape[0]
        self.symbols, self.seen, self.seen_before = symbols, seen, seen_before
        table, self.posterior = _soft(word_scores, symbols)
        self.table = table + bias[None, None, :]
        self.context, self.seen_posterior = _soft(word_scores, seen)
        self.before, self.before_posterior = _soft(word_scores, seen_before)

    def __call__(self, j: int, k: int, piece: int, pose: int) -> float:
        return float(self.table[j, k, piece] + self.context[j, k, pose])

    def alignment(self, j: int, k: int, piece: int) -> tuple[np.ndarray, np.ndarray]:
        """The piece's symbol columns and, per word of ``words[j:k]``, the probability of each (``[k - j, columns]``)."""
        valid = self.symbols[piece] >= 0
        return self.symbols[piece][valid], self.posterior[j:k, piece][:, valid]

    def seen_alignment(self, j: int, k: int, pose: int, before: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The same for what is seen at ``pose`` (where the piece ends, or ``before`` it starts)."""
        columns, posterior = (self.seen_before, self.before_posterior) if before else (self.seen, self.seen_posterior)
        valid = columns[pose] >= 0
        return columns[pose][valid], posterior[j:k, pose][:, valid]


def _path_steps(path_poses: typing.Sequence[typing.Collection[int]]) -> dict[int, list[int]]:
    """For each pose id, the path indices it matches, in order."""
    where: dict[int, list[int]] = {}
    for index, poses in enumerate(path_poses):
        for pose in poses:
            where.setdefault(pose, []).append(index)
    return where


def search(
    spans: SpanScores,
    transitions: np.ndarray,
    starts: typing.Sequence[int],
    *,
    max_pieces: int = 3,
    beam: int = 48,
    path: typing.Sequence[typing.Collection[int]] | None = None,
    ends: typing.Collection[int] | None = None,
) -> list[Reading]:
    """The complete readings found, best first (at most one per end pose and piece count).

    ``transitions[pose, piece]`` is the pose a piece ends in (-1: fails);
    ``starts`` the poses the robot may stand in (several when its heading is
    unknown). ``path`` (each step the pose ids it allows) keeps only readings
    along it; ``ends`` the poses a reading may end in.
    """
    n = spans.n
    along = _path_steps(path) if path is not None else None
    Hyp = tuple[float, tuple[tuple[int, int, int, int], ...], int, int]  # score, spans, start pose, path index
    layer: dict[tuple[int, int, int], Hyp] = {(0, s, 0): (0.0, (), s, 0) for s in starts}
    finished: dict[tuple[int, int], Reading] = {}
    if n == 0:
        return []
    for depth in range(max_pieces):
        grown: dict[tuple[int, int, int], Hyp] = {}
        for (j, pose, index), (score, done, start, _) in layer.items():
            nexts = transitions[pose]
            valid = np.flatnonzero(nexts >= 0)
            if valid.size == 0:
                continue
            block = (
                spans.table[j, j + 1 : n + 1][:, valid]
                + spans.context[j, j + 1 : n + 1][:, nexts[valid]]
                + spans.before[j, j + 1 : n + 1, pose][:, None]
                + score
            )  # [ends, valid pieces]
            take = min(beam, block.size)
            flat = np.argpartition(-block.ravel(), take - 1)[:take]
            for f in flat:
                k = j + 1 + int(f) // valid.size
                piece = int(valid[int(f) % valid.size])
                after = int(nexts[piece])
                step = index
                if along is not None:
                    later = [i for i in along.get(after, ()) if i >= index]
                    if not later:
                        continue
                    step = later[0]
                total = float(block.ravel()[f])
                key = (k, after, step)
                if key not in grown or grown[key][0] < total:
                    grown[key] = (total, (*done, (j, k, piece, after)), start, step)
        for (k, after, _), (total, done, start, _) in grown.items():
            if k == n and (ends is None or after in ends):
                slot = (after, depth)
                if slot not in finished or finished[slot].score < total:
                    finished[slot] = Reading(total, done, start, after)
        open_ = [(key, hyp) for key, hyp in grown.items() if key[0] < n]
        open_.sort(key=lambda kv: -kv[1][0])
        layer = dict(open_[:beam])
        if not layer:
            break
    return sorted(finished.values(), key=lambda r: -r.score)
