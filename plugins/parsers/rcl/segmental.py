"""A learned English -> RCL parser that reads a sentence as a sequence of clause segments.

    >>> parser = SegmentalParser().fit([("turn left", "(turn-left)"), ...])  # doctest: +SKIP
    >>> parser.parse("take the fourth right", nbest=3)                       # doctest: +SKIP
    [(Expr('(do-sequentially (do-n-times 4 ...) (turn-right))'), 0.97), ...]

Route directions are sequences of clauses ("leave the room, turn left and go to
the end of the hall"), and their programs are sequences of statements. A
derivation cuts the tokens into segments; each segment either is a skipped word
or evokes a :class:`~.templates.Template` — a run of statements with a side
slot and a count slot — whose slots are filled from words inside the segment;
the program is the concatenation of the filled templates. This is the right-
branching fragment of a categorial grammar (a segment is a lexical item of
category S, S/D, S/N or S/D/N, its side and count words the arguments, and
sequencing the only combinator), parsed exactly by a semi-Markov dynamic
programme instead of a CKY chart.

What is learned, all from (sentence, program) pairs:

- the *templates* (the lexicon's meanings): every run of up to
  ``max_statements`` consecutive statements of a training program, abstracted
  over its side and count (:func:`~.templates.abstract`); runs longer than one
  statement are kept when seen at least twice;
- a log-linear model over derivations: for a segment and a template, the
  template's bias, each word and each word bigram in the segment, its first
  and last word, the words just before and after it, and its length; for a
  skipped word, the word and the bigrams it starts and ends; per word, the
  weight of it naming each side; per template, the weight of a count taken from
  a number in the segment against the default count of one. Side-naming
  weights start from co-occurrence (p(side | word) - p(other side | word)), as
  UBL starts lexical weights from co-occurrence; everything else starts at 0;
- trained by stochastic gradient ascent (AdaGrad steps, L2) on the conditional
  log-likelihood of the gold program with the derivation hidden: the gradient
  is E[features | sentence, gold program] - E[features | sentence], both exact,
  by forward-backward (the first over positions x gold statements covered).
  Words seen once are replaced by an unknown-word token in a share
  ``unknown_rate`` of their uses, so the model learns what unseen words usually
  are from the words most like them (the classic rare-word trick).

Numbers and ordinals are one placeholder token with the value kept
(:mod:`.ordinals`), so a sentence is a template for every number. Unknown words
are replaced by the known word they are a typo of (:mod:`.spelling`), else by
the unknown-word token.

``parse`` returns up to ``nbest`` programs with their probabilities: the
k-best derivations are found by a beam over positions that merges derivations
of the same program, and each program's probability is its derivations' mass
over the exact partition function, conditioned on the reading not being empty
(no training program is). A sentence most of whose words are unknown has no
parse; :meth:`partial` then gives the closest partial reading.

It is a scikit-learn estimator (:class:`groundling.models.Estimator`):
``fit(X, y)`` on sentences and their RCL programs, ``predict(X)`` (the best
program's text, None for no parse), ``score(X, y)`` (exact-match accuracy),
``parse`` for the n-best list. A saved model is one ``.npz`` file
(:mod:`groundling.models.files`): format, version, hyper-parameters,
vocabulary, bigrams and templates in its JSON header, one float32 array per
feature block.

The module holds :class:`SegmentalParser` and :func:`forward`.
"""

from __future__ import annotations

import collections
import itertools
import math
import typing
from collections.abc import Sequence

import numpy as np

from groundling.models import Estimator, ProgressLike
from groundling.numerics import logaddexp, logsumexp

from .language import Expr, RCLError, check, equal, read_program, to_text
from .ordinals import PLACEHOLDER, mistyped_numbers, tokenize
from .spelling import Speller
from .templates import SIDES, Template, abstract, program_of, statements

__all__ = ["FORMAT", "VERSION", "SegmentalParser", "forward"]

FORMAT = "groundling-rcl-segmental"
VERSION = 2
UNKNOWN = "<unk>"
_NOT_A_SIDE_WORD = -1e4
"""The side weight of a word that never names a side: a template with a side slot needs a side word."""

# weight blocks: name -> which table indexes its rows
_BLOCKS = (
    "bias",
    "word",
    "stem",
    "bigram",
    "first",
    "last",
    "before",
    "after",
    "length",
    "side",
    "skip",
    "skip_next",
    "skip_prev",
    "count_default",
    "count_word",
)


def forward(seg: np.ndarray, skip: np.ndarray) -> np.ndarray:
    """Log inside scores of every prefix: ``alpha[j]`` sums all derivations of the first ``j`` words.

    ``seg[i, l - 1]`` is the log-sum over templates of a segment of ``l`` words
    starting at ``i``; ``skip[k]`` the weight of skipping word ``k``.
    """
    T, L = seg.shape
    alpha = np.full(T + 1, -np.inf)
    alpha[0] = 0.0
    for j in range(1, T + 1):
        ls = np.arange(1, min(L, j) + 1)
        alpha[j] = np.logaddexp(alpha[j - 1] + skip[j - 1], logsumexp(alpha[j - ls] + seg[j - ls, ls - 1], 0))
    return alpha


class _Sentence(typing.NamedTuple):
    """A sentence as the model reads it: word ids, bigram ids and the number tokens' values."""

    words: np.ndarray  # (T,) int, vocabulary ids
    stems: np.ndarray  # (T,) int, ids of the words' first STEM letters (0 = unseen)
    bigrams: np.ndarray  # (T-1,) int, bigram ids (0 = unseen)
    values: np.ndarray  # (T,) int, the number a placeholder writes, -1 for other words


class _Scores(typing.NamedTuple):
    base: np.ndarray  # (T, L, Y) template score of each segment (start, length-1), -inf where out of range
    side: np.ndarray  # (T, L, 2) log-sum over the segment's words of each side's naming weight
    count_any: np.ndarray  # (T, L, Y) log-sum over the count options (default one, or any number word)
    total: np.ndarray  # (T, L, Y) base + slots, marginalised over the fillers
    skip: np.ndarray  # (T,) weight of skipping each word


class SegmentalParser(Estimator):
    """English route instructions to RCL programs, learned from (sentence, program) pairs.

    Parameters: ``max_segment`` (words in one segment), ``max_statements``
    (statements in one template), ``epochs``, ``learning_rate`` (AdaGrad step),
    ``l2`` (per-step shrinkage of the weights), ``unknown_rate`` (share of the uses
    of once-seen words replaced by the unknown-word token), ``beam`` (partial readings kept per
    position when decoding), ``stem`` (letters of the stem feature; 0 = none), ``min_known`` (share of
    a sentence's words that must be known, or matched by spelling, for it to
    have a parse) and ``seed``.

    Learned state: ``vocabulary_``, ``counts_``, ``bigrams_``, ``stems_``,
    ``templates_``, ``weights_`` (a dict of numpy arrays, one per feature
    block) and ``n_unreachable_`` (training pairs whose gold the model could
    not derive in the last epoch).
    """

    # The term language, as hooks a subclass may replace to learn another one (the attribute parser does):
    # the saved format, how a training target becomes statements, how a run of statements becomes a template,
    # and how a saved template is read back. Readings are turned into outputs by ``_programs``.
    FORMAT = FORMAT
    VERSION = VERSION
    COMPRESSED = True
    REFUSAL = "cannot load RCL parser model from {path}: {reason}"
    weights_: dict[str, np.ndarray]

    def _read_target(self, text: str) -> list[typing.Any]:
        """The statements of a training target (RCL text); ValueError when it does not type-check."""
        return statements(read_program(text))

    def _abstract(self, run: typing.Sequence[typing.Any]) -> tuple[Template, str | None, int | None] | None:
        return abstract(run)

    def _read_template(self, text: str) -> Template:
        return Template.read(text)

    def __init__(
        self,
        max_segment: int = 12,
        max_statements: int = 3,
        epochs: int = 8,
        learning_rate: float = 0.3,
        l2: float = 1e-5,
        unknown_rate: float = 0.5,
        beam: int = 8,
        stem: int = 0,
        min_known: float = 0.5,
        seed: int = 0,
    ) -> None:
        self.max_segment = max_segment
        self.max_statements = max_statements
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.l2 = l2
        self.unknown_rate = unknown_rate
        self.beam = beam
        self.stem = stem
        self.min_known = min_known
        self.seed = seed

    # -- learning ----------------------------------------------------------------------

    def fit_steps(self, n_samples: int) -> int:
        return self.epochs * n_samples

    def fit(self, X: Sequence[str], y: Sequence[typing.Any], *, progress: ProgressLike | None = None) -> SegmentalParser:
        """Learn from sentences ``X`` and their programs ``y`` (RCL text); RCL that does not type-check raises ValueError.

        ``progress``, if given, is advanced once per training pair per epoch
        (:meth:`fit_steps` times).
        """
        X, y = list(X), list(y)
        if len(X) != len(y):
            raise ValueError(f"{len(X)} sentences and {len(y)} programs")
        data = []
        for text, rcl in zip(X, y):
            stmts = self._read_target(rcl)
            tokens, values = tokenize(text, marks=True)
            if tokens:
                data.append((tokens, values, stmts))
        if not data:
            raise ValueError("no training pairs with words")
        word_counts = collections.Counter(t for tokens, _, _ in data for t in tokens)
        rare_words = {t for t, n in word_counts.items() if n <= 2}
        data = [(*mistyped_numbers(tokens, values, rare_words), stmts) for tokens, values, stmts in data]
        self._build_tables(data)
        golds = [self._gold_options(stmts) for _, _, stmts in data]
        sentences = [self._encode(tokens, values) for tokens, values, _ in data]
        self._init_weights(data)
        rng = np.random.default_rng(self.seed)
        squares = {name: np.full_like(w, 1e-6) for name, w in self.weights_.items()}
        unknown_id = self._word_ids[UNKNOWN]
        seen = np.bincount(np.concatenate([x.words for x in sentences]), minlength=len(self.vocabulary_))
        rare = (seen <= 1) & (np.array([w != PLACEHOLDER for w in self.vocabulary_]))
        self.n_unreachable_ = 0
        for _ in range(self.epochs):
            unreachable = 0
            for index in rng.permutation(len(data)):
                sentence = sentences[index]
                if self.unknown_rate > 0:
                    drop = (rng.random(len(sentence.words)) < self.unknown_rate) & rare[sentence.words]
                    if drop.any():
                        words = np.where(drop, unknown_id, sentence.words)
                        sentence = _Sentence(words, np.where(drop, 0, sentence.stems), self._bigram_ids(words), sentence.values)
                grad = self._gradient(sentence, golds[index])
                if grad is None:
                    unreachable += 1
                else:
                    grad["side"][self.weights_["side"] <= _NOT_A_SIDE_WORD] = 0.0
                    for name, g in grad.items():
                        w = self.weights_[name]
                        squares[name] += g * g
                        w += self.learning_rate * g / np.sqrt(squares[name])
                        w *= 1.0 - self.l2
                if progress is not None:
                    progress.advance()
            self.n_unreachable_ = unreachable
        # weights are kept at float32 precision, the precision they are saved in, so a loaded model parses
        # exactly like the one that was saved
        self.weights_ = {name: w.astype(np.float32).astype(np.float64) for name, w in self.weights_.items()}
        self._prepare()
        return self

    def _build_tables(self, data: list[tuple[list[str], list[int | None], list[Expr]]]) -> None:
        words = collections.Counter(t for tokens, _, _ in data for t in tokens)
        self.vocabulary_ = [UNKNOWN] + sorted(words)
        self.counts_ = [0] + [words[w] for w in self.vocabulary_[1:]]
        bigrams = collections.Counter(f"{a} {b}" for tokens, _, _ in data for a, b in itertools.pairwise(tokens))
        self.bigrams_ = ["<unseen>"] + sorted(bigrams)
        self.stems_ = ["<unseen>"] + sorted({self._stem(t) for t in words} - {""})
        runs: collections.Counter[Template] = collections.Counter()
        for _, _, stmts in data:
            for start in range(len(stmts)):
                for stop in range(start + 1, min(len(stmts), start + self.max_statements) + 1):
                    found = self._abstract(stmts[start:stop])
                    if found is not None:
                        runs[found[0]] += 1
        self.templates_ = sorted((t for t, n in runs.items() if len(t.statements) == 1 or n >= 2), key=str)
        self._index()

    def _index(self) -> None:
        self._word_ids = {w: i for i, w in enumerate(self.vocabulary_)}
        self._bigram_index = {b: i for i, b in enumerate(self.bigrams_)}
        self._stem_index = {b: i for i, b in enumerate(self.stems_)}
        self._template_ids = {t: i for i, t in enumerate(self.templates_)}
        self._has_side = np.array([t.has_side for t in self.templates_], dtype=bool)
        self._has_count = np.array([t.has_count for t in self.templates_], dtype=bool)
        self._speller = Speller({w: n for w, n in zip(self.vocabulary_, self.counts_) if w not in (UNKNOWN, PLACEHOLDER) and w[0].isalnum()})

    def _init_weights(self, data: list[tuple[list[str], list[int | None], list[Expr]]]) -> None:
        V, B, Y, L = len(self.vocabulary_), len(self.bigrams_), len(self.templates_), self.max_segment
        w = {
            "bias": np.zeros(Y),
            "word": np.zeros((V, Y)),
            "stem": np.zeros((len(self.stems_), Y)),
            "bigram": np.zeros((B, Y)),
            "first": np.zeros((V, Y)),
            "before": np.zeros((V + 1, Y)),
            "after": np.zeros((V + 1, Y)),
            "skip_next": np.zeros(B),
            "skip_prev": np.zeros(B),
            "last": np.zeros((V, Y)),
            "length": np.zeros((L, Y)),
            "side": np.zeros((V, 2)),
            "skip": np.zeros(V),
            "count_default": np.zeros(Y),
            "count_word": np.zeros(Y),
        }
        w["side"] = self._side_words(data)
        self.weights_ = w

    def _side_words(self, data: list[tuple[list[str], list[int | None], list[Expr]]]) -> np.ndarray:
        """Initial side-naming weights (V, 2); words that name no side get :data:`_NOT_A_SIDE_WORD`.

        A word names a side when the programs of the sentences it is in name that
        side clearly more often than the programs of the sentences it is not in
        (lift >= 0.3, smoothed towards the base rate) and the other side clearly
        less (lift <= -0.15) — the co-occurrence scores of UBL's lexical
        initialisation, for the side arguments. A word spelled like a strong side
        word (lift >= 0.6) names a side too: that is how a typo seen once is kept.
        """
        V = len(self.vocabulary_)
        has = np.array(
            [[f"{side}-loc" in " ".join(map(str, stmts)) or f"turn-{side}" in " ".join(map(str, stmts)) for side in SIDES] for _, _, stmts in data], dtype=float
        )
        present = np.zeros((len(data), V), dtype=bool)
        for row, (tokens, _, _) in enumerate(data):
            present[row, [self._word_ids[t] for t in tokens]] = True
        n_with = present.sum(axis=0)[:, None]
        n_without = len(data) - n_with
        base = has.mean(axis=0)
        with_side = present.T.astype(float) @ has
        without_side = has.sum(axis=0) - with_side
        lift = (with_side + 2 * base) / (n_with + 2) - (without_side + 2 * base) / (n_without + 2)
        candidate = (lift.max(axis=1) >= 0.3) & (lift.min(axis=1) <= -0.15)
        strong = Speller({self.vocabulary_[i]: 1 for i in np.flatnonzero(lift.max(axis=1) >= 0.6)})
        for i, word in enumerate(self.vocabulary_):
            if not candidate[i] and lift[i].max() >= 0.2 and strong.correct(word) is not None:
                candidate[i] = True
        candidate[self._word_ids[UNKNOWN]] = False
        return np.where(candidate[:, None], 4.0 * lift, _NOT_A_SIDE_WORD)

    def _gold_options(self, stmts: list[Expr]) -> list[tuple[int, int, int, int, int]]:
        """(first statement, after last, template id, side index or -1, count or -1) for each run of the gold."""
        options = []
        for start in range(len(stmts)):
            for stop in range(start + 1, min(len(stmts), start + self.max_statements) + 1):
                found = self._abstract(stmts[start:stop])
                if found is None or found[0] not in self._template_ids:
                    continue
                template, side, count = found
                options.append((start, stop, self._template_ids[template], SIDES.index(side) if side is not None else -1, count if count is not None else -1))
        return options

    # -- encoding and scoring ----------------------------------------------------------

    def _stem(self, word: str) -> str:
        """The stem feature's key: the first ``stem`` letters, so inflections share weights ("turns", "turn")."""
        if self.stem <= 0:
            return ""
        return word[: self.stem] if len(word) > self.stem else word

    def _bigram_ids(self, words: np.ndarray) -> np.ndarray:
        vocab = self.vocabulary_
        return np.array([self._bigram_index.get(f"{vocab[a]} {vocab[b]}", 0) for a, b in itertools.pairwise(words.tolist())], dtype=np.int64)

    def _encode(self, tokens: list[str], values: list[int | None], raw: list[str] | None = None) -> _Sentence:
        """Ids of ``tokens``; stems come from ``raw`` (the words as written) where a token is unknown."""
        words = np.array([self._word_ids.get(t, 0) for t in tokens], dtype=np.int64)
        raw = raw or tokens
        stems = np.array([self._stem_index.get(self._stem(t if t != UNKNOWN else r), 0) for t, r in zip(tokens, raw)], dtype=np.int64)
        return _Sentence(words, stems, self._bigram_ids(words), np.array([-1 if v is None else v for v in values], dtype=np.int64))

    def _scores(self, s: _Sentence) -> _Scores:
        w = self.weights_
        T, Y = len(s.words), len(self.templates_)
        L = min(self.max_segment, T)
        word = w["word"][s.words] + w["stem"][s.stems]
        cum = np.vstack([np.zeros((1, Y)), np.cumsum(word, axis=0)])
        big = w["bigram"][s.bigrams] if T > 1 else np.zeros((0, Y))
        cum_big = np.vstack([np.zeros((1, Y)), np.cumsum(big, axis=0)])
        first, last = w["first"][s.words], w["last"][s.words]
        before, after = w["before"][self._before(s)], w["after"][self._after(s)]
        side_word = w["side"][s.words]
        is_number = (s.values >= 0).astype(float)
        cum_number = np.concatenate([[0.0], np.cumsum(is_number)])
        cum_known = np.concatenate([[0], np.cumsum(s.words != self._word_ids[UNKNOWN])])
        base = np.full((T, L, Y), -np.inf)
        side = np.full((T, L, 2), -np.inf)
        count_any = np.full((T, L, Y), -np.inf)
        running = np.full((T, 2), -np.inf)
        for length in range(1, L + 1):
            n = T - length + 1
            score = cum[length : length + n] - cum[:n]
            if length > 1:
                score = score + cum_big[length - 1 : length - 1 + n] - cum_big[:n]
            score = (
                score + first[:n] + last[length - 1 : length - 1 + n] + before[:n] + after[length - 1 : length - 1 + n] + w["length"][length - 1] + w["bias"]
            )
            # a segment of unknown words only evokes nothing: every reading rests on a word the model knows
            known = cum_known[length : length + n] - cum_known[:n]
            base[:n, length - 1] = np.where(known[:, None] > 0, score, -np.inf)
            running = np.logaddexp(running[:n], side_word[length - 1 : length - 1 + n])
            side[:n, length - 1] = running
            numbers = cum_number[length : length + n] - cum_number[:n]
            with np.errstate(divide="ignore"):
                count_any[:n, length - 1] = np.logaddexp(w["count_default"], w["count_word"] + np.log(numbers)[:, None])
        side_any = np.logaddexp(side[..., 0], side[..., 1])
        total = base + np.where(self._has_side, side_any[..., None], 0.0) + np.where(self._has_count, count_any, 0.0)
        skip = w["skip"][s.words].copy()
        skip[:-1] += w["skip_next"][s.bigrams]
        skip[1:] += w["skip_prev"][s.bigrams]
        return _Scores(base, side, count_any, total, skip)

    def _before(self, s: _Sentence) -> np.ndarray:
        """For each position, the id of the word before it (the vocabulary size at the start)."""
        return np.concatenate([[len(self.vocabulary_)], s.words[:-1]]).astype(np.int64)

    def _after(self, s: _Sentence) -> np.ndarray:
        """For each position, the id of the word after it (the vocabulary size at the end)."""
        return np.concatenate([s.words[1:], [len(self.vocabulary_)]]).astype(np.int64)

    # -- training: exact expectations by forward-backward ------------------------------

    def _gradient(self, s: _Sentence, gold: list[tuple[int, int, int, int, int]]) -> dict[str, np.ndarray] | None:
        sc = self._scores(s)
        T, L, Y = sc.total.shape
        # the model's expectations
        seg = logsumexp(sc.total, axis=2)
        alpha = forward(seg, sc.skip)
        beta = np.full(T + 1, -np.inf)
        beta[T] = 0.0
        for i in range(T - 1, -1, -1):
            ls = np.arange(1, min(L, T - i) + 1)
            beta[i] = np.logaddexp(sc.skip[i] + beta[i + 1], logsumexp(seg[i, ls - 1] + beta[i + ls], 0))
        z = alpha[T]
        ends = np.arange(T)[:, None] + np.arange(1, L + 1)[None, :]
        beta_end = np.where(ends <= T, beta[np.minimum(ends, T)], -np.inf)
        with np.errstate(invalid="ignore"):
            m = np.exp(alpha[:T, None, None] + sc.total + beta_end[..., None] - z)
        m = np.nan_to_num(m)
        skip_m = np.exp(alpha[:T] + sc.skip + beta[1:] - z)
        side_any = np.logaddexp(sc.side[..., 0], sc.side[..., 1])
        side_mass = np.repeat((m * self._has_side).sum(axis=2)[..., None], 2, axis=2)
        side_norm = np.repeat(side_any[..., None], 2, axis=2)
        count_w = self.weights_["count_default"]
        with np.errstate(over="ignore", invalid="ignore"):
            p_default = np.where(np.isfinite(sc.count_any), np.exp(count_w - sc.count_any), 0.0)
        count_default = (m * self._has_count * p_default).sum(axis=(0, 1))
        count_word = (m * self._has_count * (1 - p_default)).sum(axis=(0, 1))
        model = self._accumulate(s, sc, m, skip_m, side_mass, side_norm, count_default, count_word)

        # the expectations given the gold program: states (position, gold statements covered)
        G = max(stop for _, stop, *_ in gold) if gold else 0
        if G == 0:
            return None
        option_scores = []
        is_number = s.values >= 0
        for _start, _stop, y, side_index, count in gold:
            score = sc.base[:, :, y].copy()
            if side_index >= 0:
                score += sc.side[:, :, side_index]
            if count >= 0:
                matches = np.concatenate([[0.0], np.cumsum(is_number & (s.values == count))])
                lengths = np.arange(1, L + 1)
                starts = np.arange(T)[:, None]
                stop_at = np.minimum(starts + lengths[None, :], T)
                n_match = matches[stop_at] - matches[starts]
                with np.errstate(divide="ignore"):
                    options = np.logaddexp(self.weights_["count_default"][y] if count == 1 else -np.inf, self.weights_["count_word"][y] + np.log(n_match))
                score = score + options
            option_scores.append(score)
        starts = np.array([o[0] for o in gold])
        stops = np.array([o[1] for o in gold])
        stacked = np.stack(option_scores)  # (O, T, L)
        ga = np.full((T + 1, G + 1), -np.inf)
        ga[0, 0] = 0.0
        for j in range(1, T + 1):
            ga[j] = ga[j - 1] + sc.skip[j - 1]
            ls = np.arange(1, min(L, j) + 1)
            into = logsumexp(ga[j - ls][:, starts].T + stacked[:, j - ls, ls - 1], 1)
            np.logaddexp.at(ga[j], stops, into)
        zg = ga[T, G]
        if not np.isfinite(zg):
            return None
        gb = np.full((T + 1, G + 1), -np.inf)
        gb[T, G] = 0.0
        for i in range(T - 1, -1, -1):
            gb[i] = sc.skip[i] + gb[i + 1]
            ls = np.arange(1, min(L, T - i) + 1)
            into = logsumexp(stacked[:, i, ls - 1] + gb[i + ls][:, stops].T, 1)
            np.logaddexp.at(gb[i], starts, into)
        gm = np.zeros((T, L, Y))
        g_side_mass = np.zeros((T, L, 2))
        g_count_default = np.zeros(Y)
        g_count_word = np.zeros(Y)
        for (start, stop, y, side_index, count), score in zip(gold, option_scores):
            end_beta = np.where(ends <= T, gb[np.minimum(ends, T), stop], -np.inf)
            with np.errstate(invalid="ignore"):
                mo = np.nan_to_num(np.exp(ga[:T, start][:, None] + score + end_beta - zg))
            gm[:, :, y] += mo
            if side_index >= 0:
                g_side_mass[:, :, side_index] += mo
            if count >= 0:
                # the share of the count taken as the default one (only possible when the gold count is one)
                base_no_count = sc.base[:, :, y] + (sc.side[:, :, side_index] if side_index >= 0 else 0.0)
                with np.errstate(invalid="ignore"):
                    share = np.exp(self.weights_["count_default"][y] + base_no_count - score) if count == 1 else 0.0
                share = np.nan_to_num(share)
                g_count_default[y] += (mo * share).sum()
                g_count_word[y] += (mo * (1 - share)).sum()
        g_skip = np.exp(logsumexp(ga[:T] + sc.skip[:, None] + gb[1:], 1) - zg)
        goldx = self._accumulate(s, sc, gm, g_skip, g_side_mass, sc.side, g_count_default, g_count_word)
        return {name: goldx[name] - model[name] for name in model}

    def _accumulate(
        self,
        s: _Sentence,
        sc: _Scores,
        m: np.ndarray,
        skip_m: np.ndarray,
        side_mass: np.ndarray,
        side_norm: np.ndarray,
        count_default: np.ndarray,
        count_word: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Feature expectations from segment marginals ``m`` (T, L, Y) and the slot responsibilities."""
        w = self.weights_
        T, L, Y = m.shape
        g = {name: np.zeros_like(arr) for name, arr in w.items()}
        g["bias"] = m.sum(axis=(0, 1))
        g["length"][:L] = m.sum(axis=0)
        per_word = np.zeros((T, Y))
        per_bigram = np.zeros((max(T - 1, 0), Y))
        starts_m = m.sum(axis=1)
        last_m = np.zeros((T, Y))
        side_word = w["side"][s.words]
        side_g = np.zeros((T, 2))
        for length in range(1, L + 1):
            n = T - length + 1
            ml = m[:n, length - 1]
            last_m[length - 1 : length - 1 + n] += ml
            for offset in range(length):
                per_word[offset : offset + n] += ml
                if offset < length - 1:
                    per_bigram[offset : offset + n] += ml
                side_g[offset : offset + n] += side_mass[:n, length - 1] * np.exp(side_word[offset : offset + n] - side_norm[:n, length - 1])
        np.add.at(g["word"], s.words, per_word)
        np.add.at(g["stem"], s.stems, per_word)
        g["stem"][0] = 0.0
        if T > 1:
            np.add.at(g["bigram"], s.bigrams, per_bigram)
        g["bigram"][0] = 0.0
        np.add.at(g["first"], s.words, starts_m)
        np.add.at(g["last"], s.words, last_m)
        np.add.at(g["before"], self._before(s), starts_m)
        np.add.at(g["after"], self._after(s), last_m)
        if T > 1:
            np.add.at(g["skip_next"], s.bigrams, skip_m[:-1])
            np.add.at(g["skip_prev"], s.bigrams, skip_m[1:])
        g["skip_next"][0] = g["skip_prev"][0] = 0.0
        np.add.at(g["side"], s.words, np.nan_to_num(side_g))
        np.add.at(g["skip"], s.words, skip_m)
        g["count_default"] = count_default
        g["count_word"] = count_word
        return g

    # -- parsing -----------------------------------------------------------------------

    def _prepare(self) -> None:
        self._index()

    def _substitute(self, token: str) -> str:
        if token in self._word_ids or token == PLACEHOLDER:
            return token
        return self._speller.correct(token) or UNKNOWN

    def _readings(self, text: str) -> tuple[list[tuple[tuple[str, ...], float]], float]:
        """The most probable non-empty readings as (statement texts, probability), and the share of known words.

        Every training program says something, so the probabilities are
        conditioned on the reading not being empty (every word skipped).
        """
        self._require_fitted()
        tokens, values = tokenize(text if isinstance(text, str) else "", marks=True)
        if not tokens:
            return [], 0.0
        tokens, values = mistyped_numbers(tokens, values, {t for t in tokens if t not in self._word_ids})
        substituted = [self._substitute(t) for t in tokens]
        known = sum(t != UNKNOWN for t in substituted) / len(substituted)
        s = self._encode(substituted, values, tokens)
        sc = self._scores(s)
        T, L, _ = sc.total.shape
        seg = logsumexp(sc.total, axis=2)
        alpha = forward(seg, sc.skip)
        z = alpha[T]
        # a few best templates per segment, each with its best slot fillings
        per_segment = 3
        top = np.argsort(-sc.total, axis=2)[:, :, :per_segment]
        options: dict[tuple[int, int], list[tuple[float, tuple[str, ...]]]] = {}
        count_default, count_word = self.weights_["count_default"], self.weights_["count_word"]
        for i in range(T):
            for length in range(1, min(L, T - i) + 1):
                found: dict[tuple[str, ...], float] = {}
                numbers = collections.Counter(int(v) for v in s.values[i : i + length] if v >= 0)
                for y in top[i, length - 1]:
                    base = sc.base[i, length - 1, y]
                    if not np.isfinite(base) or base + 30 < seg[i, length - 1]:
                        continue
                    template = self.templates_[y]
                    sides = [(d, sc.side[i, length - 1, k]) for k, d in enumerate(SIDES)] if template.has_side else [(None, 0.0)]
                    counts: dict[int | None, float]
                    if template.has_count:
                        counts = {v: count_word[y] + math.log(c) for v, c in numbers.items()}
                        counts[1] = float(np.logaddexp(counts.get(1, -np.inf), count_default[y]))
                    else:
                        counts = {None: 0.0}
                    for side, side_score in sides:
                        for count, count_score in counts.items():
                            key = template.fill(side, count)
                            score = base + side_score + count_score
                            found[key] = logaddexp(found.get(key, -math.inf), float(score))
                options[(i, length)] = sorted(((v, k) for k, v in found.items()), reverse=True)[: per_segment * 2]
        skip = sc.skip.tolist()
        beams: list[dict[tuple[str, ...], float]] = [dict() for _ in range(T + 1)]
        beams[0][()] = 0.0
        for j in range(1, T + 1):
            here: dict[tuple[str, ...], float] = {}
            for key, score in beams[j - 1].items():
                here[key] = logaddexp(here.get(key, -math.inf), score + skip[j - 1])
            for length in range(1, min(L, j) + 1):
                i = j - length
                for key, score in beams[i].items():
                    for option_score, stmts in options.get((i, length), ()):
                        new = key + stmts
                        here[new] = logaddexp(here.get(new, -math.inf), score + option_score)
            beams[j] = dict(sorted(here.items(), key=lambda kv: -kv[1])[: self.beam])
        empty = float(np.sum(sc.skip)) - z
        something = -math.expm1(empty) if empty < 0 else 0.0
        if something <= 1e-300:
            return [], known
        readings = [(key, math.exp(score - z) / something) for key, score in sorted(beams[T].items(), key=lambda kv: -kv[1]) if key]
        return readings, known

    def parse(self, text: str, nbest: int = 5) -> list[tuple[Expr, float]]:
        """Up to ``nbest`` (program, probability) pairs for ``text``, most probable first; [] if none.

        A sentence with no parse is one without words, or one most of whose
        words the parser has never seen nor can match by spelling (not English
        to it): :meth:`partial` then says what was understood.
        """
        readings, known = self._readings(text)
        if known < self.min_known:
            return []
        return self._programs(readings, nbest)

    def partial(self, text: str) -> tuple[Expr, float] | None:
        """The most probable reading of the words that are known, whatever their share; None if none."""
        found = self._programs(self._readings(text)[0], 1)
        return found[0] if found else None

    def something(self, text: str) -> float:
        """The probability that ``text`` says anything: that its reading is not every word skipped."""
        self._require_fitted()
        tokens, values = tokenize(text if isinstance(text, str) else "", marks=True)
        if not tokens:
            return 0.0
        tokens, values = mistyped_numbers(tokens, values, {t for t in tokens if t not in self._word_ids})
        sc = self._scores(self._encode([self._substitute(t) for t in tokens], values, tokens))
        z = forward(logsumexp(sc.total, axis=2), sc.skip)[len(tokens)]
        empty = float(np.sum(sc.skip)) - z
        return -math.expm1(empty) if empty < 0 else 0.0

    # -- scikit-learn's predict and score ------------------------------------------------

    def _text(self, output: typing.Any) -> str:
        """An output of :meth:`parse` as text (RCL)."""
        return to_text(output)

    def _matches(self, output: typing.Any, gold: typing.Any) -> bool:
        """Whether a parse is the gold program (canonical trees equal)."""
        return bool(equal(output, read_program(gold) if isinstance(gold, str) else gold))

    def predict(self, X: Sequence[str]) -> list[str | None]:
        """The best reading of each sentence as text; None for a sentence with no parse."""
        out: list[str | None] = []
        for text in X:
            found = self.parse(text, 1)
            out.append(self._text(found[0][0]) if found else None)
        return out

    def score(self, X: Sequence[str], y: Sequence[typing.Any]) -> float:
        """Exact-match accuracy: the share of sentences whose best reading is their gold (no parse counts as wrong)."""
        X, y = list(X), list(y)
        if not X or len(X) != len(y):
            raise ValueError(f"{len(X)} sentences and {len(y)} gold outputs")
        right = 0
        for text, gold in zip(X, y):
            found = self.parse(text, 1)
            right += bool(found) and self._matches(found[0][0], gold)
        return right / len(X)

    @staticmethod
    def _programs(readings: list[tuple[tuple[str, ...], float]], nbest: int) -> list[tuple[Expr, float]]:
        out = []
        for stmts, probability in readings:
            if not stmts:
                continue
            try:
                program = program_of(stmts)
                check(program)
            except (RCLError, ValueError):
                continue
            out.append((program, probability))
            if len(out) == nbest:
                break
        return out

    # -- the model file ----------------------------------------------------------------

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        state = {
            "vocabulary": self.vocabulary_,
            "counts": self.counts_,
            "bigrams": self.bigrams_,
            "stems": self.stems_,
            "templates": [str(t) for t in self.templates_],
        }
        return state, {name: w.astype(np.float32) for name, w in self.weights_.items()}

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        self.vocabulary_ = [str(w) for w in state["vocabulary"]]
        self.counts_ = [int(n) for n in state["counts"]]
        if len(self.counts_) != len(self.vocabulary_):
            raise ValueError("counts do not match the vocabulary")
        if not self.vocabulary_ or self.vocabulary_[0] != UNKNOWN:
            raise ValueError("the vocabulary does not start with the unknown-word token")
        self.bigrams_ = [str(b) for b in state["bigrams"]]
        self.stems_ = [str(b) for b in state["stems"]]
        self.templates_ = [self._read_template(str(t)) for t in state["templates"]]
        V, B, Y = len(self.vocabulary_), len(self.bigrams_), len(self.templates_)
        shapes = {
            "bias": (Y,),
            "word": (V, Y),
            "stem": (len(self.stems_), Y),
            "bigram": (B, Y),
            "first": (V, Y),
            "last": (V, Y),
            "before": (V + 1, Y),
            "after": (V + 1, Y),
            "skip_next": (B,),
            "skip_prev": (B,),
            "length": (self.max_segment, Y),
            "side": (V, 2),
            "skip": (V,),
            "count_default": (Y,),
            "count_word": (Y,),
        }
        weights = {}
        for name, shape in shapes.items():
            array = np.asarray(arrays[name], dtype=np.float64)
            if array.shape != shape or not np.all(np.isfinite(array)):
                raise ValueError(f"weights {name!r} have shape {array.shape}, expected {shape}")
            weights[name] = array
        self.weights_ = weights
        self._prepare()
