"""The learned English -> RCL parser: a probabilistic categorial grammar trained UBL-style.

    >>> parser = RclParser(beam=16, epochs=6).fit([("turn left", "(turn-left)"), ...])  # doctest: +SKIP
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

Saved models are a directory with ``model.json`` (format, version,
hyper-parameters, lexicon entries and feature names as text) and
``weights.npz`` (the weight vector); never pickle.

The module holds :class:`RclParser`.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Iterable

import numpy as np

from groundling.array_files import read_npz
from groundling.atomic import atomic_directory, read_folder

from . import meaning as M
from .ccg import expectations, parse_chart
from .model_files import MODEL_FILES, read_header, refusal
from .language import Expr, RCLError, canonical, check, read_program
from .lexicon import induce
from .ordinals import PLACEHOLDER, tokenize

__all__ = ["FORMAT", "VERSION", "RclParser"]

FORMAT = "groundling-rcl-pccg"
VERSION = 1


class RclParser:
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

    def __init__(self, beam: int = 6, epochs: int = 3, learning_rate: float = 0.5, decay: float = 0.01,
                 max_span: int = 4, max_meaning_size: int = 12, per_span: int = 2, init_scale: float = 1.0,
                 skip_weight: float = -1.0, max_tokens: int = 16, spelling_cutoff: float = 0.8,
                 seed: int = 0) -> None:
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

    # -- scikit-learn style parameters -----------------------------------------------

    _PARAMS = ("beam", "epochs", "learning_rate", "decay", "max_span", "max_meaning_size", "per_span",
               "init_scale", "skip_weight", "max_tokens", "spelling_cutoff", "seed")

    def get_params(self) -> dict:
        return {name: getattr(self, name) for name in self._PARAMS}

    def __repr__(self) -> str:
        return "RclParser(" + ", ".join(f"{k}={v!r}" for k, v in self.get_params().items()) + ")"

    # -- learning ----------------------------------------------------------------------

    def fit(self, pairs: Iterable[tuple[str, str]]) -> RclParser:
        """Learn from (English text, RCL text) pairs; RCL that does not type-check raises ValueError."""
        examples = []
        for text, rcl in pairs:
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
            for index in rng.permutation(len(trainable)):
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
                    for key, value in expectations(items).items():
                        weights[key] = weights.get(key, 0.0) + sign * step * value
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
        if not hasattr(self, "weights_"):
            raise ValueError("this RclParser is not fitted yet; call fit() or RclParser.load()")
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
        total = _logsumexp([r.score for r in roots])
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

    # -- saving ------------------------------------------------------------------------

    def save(self, directory: str | os.PathLike) -> None:
        """Write ``model.json`` and ``weights.npz`` as folder ``directory``, swapped in whole (a reader never sees a mix).

        An existing ``directory`` holding other files is left alone (FileExistsError).
        """
        header = {
            "format": FORMAT,
            "version": VERSION,
            "params": self.get_params(),
            "lexicon": [{"words": " ".join(words), "meaning": M.to_text(meaning)} for words, meaning in self.lexicon_],
            "vocabulary": self.vocabulary_,
            "features": self.features_,
        }
        with atomic_directory(directory, replaces=MODEL_FILES) as folder:
            with open(folder / "model.json", "w", encoding="utf-8") as f:
                json.dump(header, f, indent=1)
            np.savez(folder / "weights.npz", weights=self.weights_)

    @classmethod
    def load(cls, directory: str | os.PathLike) -> RclParser:
        """A parser saved by :meth:`save`; ValueError (one line) for a missing, corrupt or incompatible model.

        Read again if the folder is swapped by a save meanwhile, so header and weights are always one model's.
        """
        return read_folder(directory, lambda: cls._load_once(directory))

    @classmethod
    def _load_once(cls, directory: str | os.PathLike) -> RclParser:
        try:
            header = read_header(directory, FORMAT, VERSION, cls._PARAMS)
            parser = cls(**header["params"])
            lexicon = []
            for entry in header["lexicon"]:
                words = tuple(entry["words"].split())
                if not words:
                    raise ValueError("lexicon entry without words")
                lexicon.append((words, M.read(entry["meaning"])))
            features = [str(k) for k in header["features"]]
            vocabulary = [str(w) for w in header["vocabulary"]]
            data = read_npz(os.path.join(directory, "weights.npz"))
            weights = np.asarray(data["weights"], dtype=np.float64)
            if weights.shape != (len(features),) or not np.all(np.isfinite(weights)):
                raise ValueError(f"{weights.shape[0] if weights.ndim else 0} weights for {len(features)} features")
        except Exception as error:  # noqa: BLE001 - any damage is refused in one line
            raise refusal(directory, error) from None
        parser.lexicon_ = lexicon
        parser.vocabulary_ = vocabulary
        parser.features_ = features
        parser.weights_ = weights
        parser._weights = dict(zip(features, weights.tolist()))
        parser._index()
        return parser


def _logsumexp(values: list[float]) -> float:
    top = max(values)
    return top + math.log(sum(math.exp(v - top) for v in values))
