"""The learned English -> RCL parser: a probabilistic categorial grammar trained UBL-style.

    >>> parser = RclParser(beam=16, epochs=6).fit(["turn left", ...], ["(turn-left)", ...])  # doctest: +SKIP
    >>> parser.parse("take the fourth left", nbest=3)                                      # doctest: +SKIP
    [(Expr('(do-sequentially (do-n-times 4 ...) (turn-left))'), 0.91), ...]

``fit`` induces a lexicon from the (sentence, program) pairs (:mod:`.lexicon`),
initialises lexical weights from co-occurrence scores and then trains the
log-linear model over derivations (:mod:`.ccg`) by stochastic gradient ascent
on the conditional log-likelihood of the gold program, derivations hidden:
the gradient is E[features | gold program] - E[features], each from a beam
parse (the first constrained to fragments of the gold program). The learning
rate decays as ``learning_rate / (1 + decay * updates)``; the order of the
pairs is shuffled with ``seed``, so training is deterministic.

``parse`` tokenises (:mod:`.ordinals`), replaces unknown words by the closest
known word by spelling (synonym substitution; words with no close match may
only be skipped), parses with the beam and returns up to ``nbest``
type-checked canonical programs with probabilities normalised over the
programs the beam holds, best first; [] when there is no parse.

It is a scikit-learn estimator (:class:`groundling.models.Estimator`), as the
segmental learner is. A saved model is one ``.npz`` file
(:mod:`groundling.models.files`): format, version, hyper-parameters, lexicon
entries and feature names in its JSON header, the weight vector as an array;
never pickle.

The module holds :class:`RclParser`.
"""

from __future__ import annotations

import difflib
import math
import typing
from collections.abc import Sequence

import numpy as np

from groundling.models import Estimator, ProgressLike
from groundling.numerics import logsumexp_list

from . import meaning as M
from .ccg import expectations, parse_chart
from .language import Expr, RCLError, canonical, check, equal, read_program, to_text
from .lexicon import induce
from .ordinals import PLACEHOLDER, tokenize

__all__ = ["FORMAT", "VERSION", "RclParser"]

FORMAT = "groundling-rcl-pccg"
VERSION = 2


class RclParser(Estimator):
    """English route instructions to RCL programs, learned from (sentence, program) pairs.

    Parameters: ``beam`` (items kept per chart cell), ``epochs``, ``learning_rate``
    and ``decay`` (SGD step ``learning_rate / (1 + decay * t)``), ``max_span``
    (words in one lexical item), ``max_meaning_size`` (nodes in one lexical
    meaning), ``per_span`` (fragments kept per span and pair), ``init_scale``
    (initial lexical weight per unit of co-occurrence score), ``skip_weight``
    (initial weight of leaving a known word out), ``max_tokens`` (longer
    sentences are not used in training), ``spelling_cutoff`` (similarity for
    synonym substitution) and ``seed``.

    Learned state: ``lexicon_`` (list of (words, meaning)), ``features_`` (names),
    ``weights_`` (numpy array aligned with ``features_``), ``vocabulary_``,
    ``n_gold_``  (training pairs whose program the beam reached in the last epoch).

    The defaults are chosen so that fitting the 517-pair directions corpus takes
    about 80 s on one core; on it they give about 25 % exact match (one fold).
    """

    def __init__(
        self,
        beam: int = 6,
        epochs: int = 3,
        learning_rate: float = 0.5,
        decay: float = 0.01,
        max_span: int = 4,
        max_meaning_size: int = 12,
        per_span: int = 2,
        init_scale: float = 1.0,
        skip_weight: float = -1.0,
        max_tokens: int = 16,
        spelling_cutoff: float = 0.8,
        seed: int = 0,
    ) -> None:
        self.beam = beam
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.decay = decay
        self.max_span = max_span
        self.max_meaning_size = max_meaning_size
        self.per_span = per_span
        self.init_scale = init_scale
        self.skip_weight = skip_weight
        self.max_tokens = max_tokens
        self.spelling_cutoff = spelling_cutoff
        self.seed = seed

    FORMAT = FORMAT
    VERSION = VERSION
    REFUSAL = "cannot load RCL parser model from {path}: {reason}"

    # -- learning ----------------------------------------------------------------------

    def fit_steps(self, n_samples: int) -> int:
        return self.epochs * n_samples

    def fit(self, X: Sequence[str], y: Sequence[str], *, progress: ProgressLike | None = None) -> RclParser:
        """Learn from sentences ``X`` and their programs ``y`` (RCL text); RCL that does not type-check raises ValueError.

        ``progress``, if given, is advanced once per pair per epoch (:meth:`fit_steps` times).
        """
        X, y = list(X), list(y)
        if len(X) != len(y):
            raise ValueError(f"{len(X)} sentences and {len(y)} programs")
        examples = []
        for text, rcl in zip(X, y):
            tokens, values = tokenize(text)
            tree = M.from_expr(read_program(rcl))
            if tokens:
                examples.append((tokens, values, tree))
        scored = induce(examples, self.max_span, self.max_meaning_size, self.per_span)
        keys = sorted(scored, key=lambda k: (k[0], M.to_text(k[1])))
        self.lexicon_ = [(words, meaning) for words, meaning in keys]
        self.vocabulary_ = sorted({w for tokens, _, _ in examples for w in tokens})
        self._index()
        weights: dict[str, float] = {}
        for entry, key in enumerate(keys):
            weights[f"lex|{entry}"] = self.init_scale * scored[key]
        for word in self.vocabulary_:
            weights[f"skip|{word}"] = self.skip_weight
        rng = np.random.default_rng(self.seed)
        fits_cache: list[dict] = [{} for _ in examples]
        updates = 0
        self.n_gold_ = 0
        trainable = [i for i, ex in enumerate(examples) if len(ex[0]) <= self.max_tokens]
        for _ in range(self.epochs):
            gold_found = 0
            if progress is not None:
                progress.advance(len(X) - len(trainable))  # the pairs too long to train on
            for index in rng.permutation(len(trainable)):
                if progress is not None:
                    progress.advance()
                tokens, values, tree = examples[trainable[index]]
                cache = fits_cache[trainable[index]]

                def keep(meaning: M.Meaning, tree=tree, cache=cache) -> bool:
                    if meaning not in cache:
                        cache[meaning] = M.fits(meaning, tree)
                    return cache[meaning]

                lexical = self._lexical(tokens, values)
                gold = [r for r in parse_chart(tokens, lexical, weights, self.beam, keep) if r.meaning[1] == tree]
                if not gold:
                    continue
                gold_found += 1
                roots = parse_chart(tokens, lexical, weights, self.beam)
                step = self.learning_rate / (1.0 + self.decay * updates)
                updates += 1
                for items, sign in ((gold, 1.0), (roots, -1.0)):
                    for feature, value in expectations(items).items():
                        weights[feature] = weights.get(feature, 0.0) + sign * step * value
            self.n_gold_ = gold_found
        self.n_train_ = len(trainable)
        self.features_ = sorted(weights)
        self.weights_ = np.array([weights[k] for k in self.features_], dtype=np.float64)
        self._weights = weights
        return self

    # -- parsing -----------------------------------------------------------------------

    def _index(self) -> None:
        self._by_words: dict[tuple[str, ...], list[int]] = {}
        self._entry_features: list[dict[str, float]] = []
        self._entry_num: list[bool] = []
        for entry, (words, meaning) in enumerate(self.lexicon_):
            self._by_words.setdefault(words, []).append(entry)
            feats = {f"lex|{entry}": 1.0}
            for word in set(words) - {PLACEHOLDER}:
                for constant in M.constants(meaning[1]) - {M.SEQ}:
                    feats[f"wc|{word}|{constant}"] = 1.0
            self._entry_features.append(feats)
            self._entry_num.append(M.instantiate(meaning[1], -1) != meaning[1])
        self._known = set(self.vocabulary_) | {w for words, _ in self.lexicon_ for w in words}

    def _lexical(self, tokens: list[str], values: list[int | None]):
        def lexical(i: int, j: int):
            if j - i > self.max_span:
                return []
            out = []
            for entry in self._by_words.get(tuple(tokens[i:j]), ()):
                meaning = self.lexicon_[entry][1]
                if self._entry_num[entry]:
                    numbers = [v for v in values[i:j] if v is not None]
                    if len(numbers) != 1:
                        continue
                    meaning = (meaning[0], M.instantiate(meaning[1], numbers[0]))
                out.append((meaning, self._entry_features[entry], entry))
            return out

        return lexical

    def _substitute(self, tokens: list[str]) -> list[str]:
        known = sorted(self._known - {PLACEHOLDER})
        out = []
        for token in tokens:
            if token in self._known:
                out.append(token)
                continue
            close = difflib.get_close_matches(token, known, n=1, cutoff=self.spelling_cutoff)
            out.append(close[0] if close else token)
        return out

    def parse(self, text: str, nbest: int = 5) -> list[tuple[Expr, float]]:
        """Up to ``nbest`` (program, probability) pairs for ``text``, most probable first; [] if none."""
        self._require_fitted()
        tokens, values = tokenize(text if isinstance(text, str) else "")
        if not tokens:
            return []
        roots = []
        if any(t not in self._known for t in tokens):  # synonym substitution for unknown words
            substituted = self._substitute(tokens)
            roots = parse_chart(substituted, self._lexical(substituted, values), self._weights, self.beam)
        if not roots:
            roots = parse_chart(tokens, self._lexical(tokens, values), self._weights, self.beam)
        if not roots:
            return []
        total = logsumexp_list([r.score for r in roots])
        out = []
        for root in roots:
            try:
                program = canonical(M.to_expr(root.meaning[1]))
                check(program)
            except (RCLError, ValueError):
                continue
            out.append((program, math.exp(root.score - total)))
        out.sort(key=lambda pair: -pair[1])
        return out[:nbest]

    # -- scikit-learn's predict and score ------------------------------------------------

    def predict(self, X: Sequence[str]) -> list[str | None]:
        """The best reading of each sentence as RCL text; None for a sentence with no parse."""
        out: list[str | None] = []
        for text in X:
            found = self.parse(text, 1)
            out.append(to_text(found[0][0]) if found else None)
        return out

    def score(self, X: Sequence[str], y: Sequence[str]) -> float:
        """Exact-match accuracy: the share of sentences whose best reading is their gold program."""
        X, y = list(X), list(y)
        if not X or len(X) != len(y):
            raise ValueError(f"{len(X)} sentences and {len(y)} programs")
        right = 0
        for text, gold in zip(X, y):
            found = self.parse(text, 1)
            right += bool(found) and bool(equal(found[0][0], read_program(gold)))
        return right / len(X)

    # -- the model file ----------------------------------------------------------------

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        state = {
            "lexicon": [{"words": " ".join(words), "meaning": M.to_text(meaning)} for words, meaning in self.lexicon_],
            "vocabulary": self.vocabulary_,
            "features": self.features_,
        }
        return state, {"weights": self.weights_}

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        lexicon = []
        for entry in state["lexicon"]:
            words = tuple(entry["words"].split())
            if not words:
                raise ValueError("lexicon entry without words")
            lexicon.append((words, M.read(entry["meaning"])))
        features = [str(k) for k in state["features"]]
        weights = np.asarray(arrays["weights"], dtype=np.float64)
        if weights.shape != (len(features),) or not np.all(np.isfinite(weights)):
            raise ValueError(f"{weights.shape[0] if weights.ndim else 0} weights for {len(features)} features")
        self.lexicon_ = lexicon
        self.vocabulary_ = [str(w) for w in state["vocabulary"]]
        self.features_ = features
        self.weights_ = weights
        self._weights = dict(zip(features, weights.tolist()))
        self._index()
