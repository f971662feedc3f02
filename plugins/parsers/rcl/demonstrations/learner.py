""":class:`DemonstrationParser`: an RCL parser learned from (instruction, start, demonstrated path) alone.

No example carries a program. For each one the learner searches the readings
of the sentence (:mod:`.search`) twice: freely, for the best reading under the
current weights, and along the demonstration, for the best reading whose
pieces walk the path the person walked and end where they ended. When the
free best does not end where the person did, the weights move towards the
agreeing reading and away from the free one (a latent-variable structured
perceptron, averaged; the validation-function learning of Artzi & Zettlemoyer
2013, with the execution's end as the validation). The weights pair word
features (:mod:`.features`) with piece symbols (:mod:`.actions`); nothing says
what a word means before training.

Probabilities: the readings' scores over a temperature, normalised over the
end poses the search found; the temperature is fitted on a held-out part of
the training data (``calibration_fraction``), never on the test data.

Inputs follow scikit-learn: ``fit(X, y)`` with ``X`` a list of
:class:`Instruction` and ``y`` the demonstrated paths (each a sequence of
``(node, heading or None)``); ``predict(X)`` gives the end pose of the best
reading, :meth:`DemonstrationParser.read` the readings as RCL with their
probabilities.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.models.estimator import Estimator, ProgressLike
from groundling.plugins.actuators.navigator.maps import HEADINGS, Map
from groundling.plugins.parsers.rcl.demonstrations.actions import Piece, inventory
from groundling.plugins.parsers.rcl.demonstrations.execution import Transitions
from groundling.plugins.parsers.rcl.demonstrations.features import position_features, tokens
from groundling.plugins.parsers.rcl.demonstrations.search import Reading, SpanScores, search
from groundling.plugins.parsers.rcl.language import Expr, canonical

__all__ = ["DemonstrationParser", "Instruction", "PoseSpec", "Understood"]

PoseSpec = tuple[str, str | None]
"""``(node id, heading N/E/S/W or None when unknown)``."""


@dataclasses.dataclass(frozen=True)
class Instruction:
    """One sentence to follow on ``map`` from ``start`` (its heading may be unknown)."""

    text: str
    map: Map
    start: PoseSpec


@dataclasses.dataclass(frozen=True)
class Understood:
    """One reading of an instruction: the RCL program, where it ends, and how probable that end is."""

    program: Expr
    end: tuple[str, str]
    start: tuple[str, str]
    probability: float
    pieces: tuple[str, ...]
    words: tuple[tuple[str, ...], ...]
    """The words each piece was read from."""
    ends: tuple[tuple[str, str], ...] = ()
    """Where it ends from every heading it runs from, when the start heading is unknown (else just ``end``)."""

    @property
    def certain(self) -> bool:
        """Whether the reading ends in one pose whatever the unknown start heading was."""
        return len(set(self.ends or (self.end,))) == 1


class _Prepared(typing.NamedTuple):
    feature_ids: np.ndarray  # [n, max features], -1 padded
    words: list[str]
    table: Transitions
    starts: list[int]
    path: list[list[int]] | None
    ends: set[int] | None


def _poses(table: Transitions, spec: PoseSpec) -> list[int]:
    node, heading = spec
    return [table.pose(node, h) for h in HEADINGS] if heading is None else [table.pose(node, heading)]


def _program(pieces: typing.Sequence[Piece]) -> Expr:
    if len(pieces) == 1:
        return pieces[0].program
    return canonical(Expr("do-sequentially", tuple(p.program for p in pieces)))  # pieces that are sequences flattened


class DemonstrationParser(Estimator):
    """Reads route instructions into RCL; learned from demonstrations (see the module docstring).

    Parameters: ``epochs`` (passes over the data), ``max_pieces`` (pieces per
    sentence), ``beam`` (partial readings kept per piece), ``calibration_fraction``
    (held out to fit the temperature), ``seed`` (the order of the examples).
    """

    FORMAT = "groundling-demonstration-parser"
    VERSION = 1
    COMPRESSED = True

    def __init__(
        self,
        epochs: int = 10,
        max_pieces: int = 4,
        beam: int = 48,
        update: str = "likelihood",
        rate: float = 1.0,
        readings: int = 8,
        calibration_fraction: float = 0.1,
        seed: int = 0,
    ) -> None:
        self.epochs = epochs
        self.max_pieces = max_pieces
        self.beam = beam
        self.update = update
        self.rate = rate
        self.readings = readings
        self.calibration_fraction = calibration_fraction
        self.seed = seed

    # -- the maps' tables (not saved: rebuilt from the maps) --------------------------------

    def _table(self, m: Map) -> tuple[Transitions, np.ndarray, list[Piece], np.ndarray, np.ndarray]:
        """The map's transitions, its pieces' symbol columns, its pieces and what is seen from each pose (as columns).

        Columns are this model's symbols, then 0 (the null symbol), padded with -1.
        """
        cache: dict[Map, tuple[Transitions, np.ndarray, list[Piece], np.ndarray, np.ndarray]] = self.__dict__.setdefault("_tables", {})
        if m not in cache:
            pieces = inventory([m])
            transitions = Transitions(m, pieces)
            before = self._columns([[f"from-{s}" for s in view] for view in transitions.seen])
            cache[m] = (transitions, self._columns([p.symbols for p in pieces]), pieces, self._columns(transitions.seen), before)
        return cache[m]

    def _columns(self, rows: typing.Sequence[typing.Sequence[str]]) -> np.ndarray:
        index = self._symbol_index
        columns = np.full((len(rows), max(len(r) for r in rows) + 1), -1, dtype=np.int64)
        for a, row in enumerate(rows):
            known = [index[s] for s in row if s in index]
            columns[a, : len(known) + 1] = [*known, 0]  # then the null symbol
        return columns

    @property
    def _symbol_index(self) -> dict[str, int]:
        return {s: i for i, s in enumerate(self.symbols_)}

    def _prepare(self, instruction: Instruction, path: typing.Sequence[PoseSpec] | None, features: dict[str, int], grow: bool) -> _Prepared:
        words = tokens(instruction.text)
        per = position_features(words)
        if grow:
            for feats in per:
                for f in feats:
                    features.setdefault(f, len(features))
        width = max((len(f) for f in per), default=1)
        ids = np.full((len(words), width), -1, dtype=np.int64)
        for i, feats in enumerate(per):
            known = [features[f] for f in feats if f in features]
            ids[i, : len(known)] = known
        table, _, _, _, _ = self._table(instruction.map)
        starts = _poses(table, instruction.start)
        steps = ends = None
        if path is not None:
            steps = [_poses(table, p) for p in path]
            ends = set(steps[-1])
        return _Prepared(ids, words, table, starts, steps, ends)

    def _spans(self, prepared: _Prepared, m: Map, weights: np.ndarray, bias: np.ndarray) -> SpanScores:
        _, columns, _, seen, before = self._table(m)
        padded = np.vstack([weights, np.zeros((1, weights.shape[1]))])  # row -1: no feature
        word_scores = padded[prepared.feature_ids].sum(axis=1) if prepared.feature_ids.size else np.zeros((0, weights.shape[1]))
        piece_bias = np.where(columns > 0, bias[np.maximum(columns, 0)], 0.0).sum(axis=1)  # the null symbol has no bias
        return SpanScores(word_scores, columns, piece_bias, seen, before)

    # -- fitting ----------------------------------------------------------------------------

    def fit_steps(self, n_samples: int) -> int:
        return self.epochs + 1

    def fit(
        self, X: typing.Sequence[Instruction], y: typing.Sequence[typing.Sequence[PoseSpec]], *, progress: ProgressLike | None = None
    ) -> DemonstrationParser:
        """Learn from instructions ``X`` and the paths ``y`` people took following them."""
        if len(X) != len(y) or not X:
            raise ValueError(f"fit needs as many paths as instructions, and some: got {len(X)} and {len(y)}")
        if not (isinstance(self.epochs, int) and self.epochs >= 1 and isinstance(self.max_pieces, int) and 1 <= self.max_pieces <= 8):
            raise ValueError(f"epochs >= 1 and max_pieces 1..8, not {self.epochs!r} and {self.max_pieces!r}")
        if self.update not in ("likelihood", "perceptron"):
            raise ValueError(f"update is likelihood or perceptron, not {self.update!r}")
        if not 0.0 <= float(self.calibration_fraction) < 0.5:
            raise ValueError(f"calibration_fraction is in [0, 0.5), not {self.calibration_fraction!r}")
        maps = list({x.map: None for x in X})
        seen = {s for m in maps for view in Transitions(m, []).seen for s in view}
        seen |= {f"from-{s}" for s in seen}
        self.symbols_ = ["", *sorted({s for piece in inventory(maps) for s in piece.symbols} | seen)]  # "": the null symbol
        self.__dict__.pop("_tables", None)
        rng = np.random.default_rng(self.seed)
        order = rng.permutation(len(X))
        held = round(len(X) * float(self.calibration_fraction))
        calibrate, train = order[:held], order[held:]
        features: dict[str, int] = {}
        prepared = {int(i): self._prepare(X[i], y[i], features, grow=True) for i in train}
        held_out = {int(i): self._prepare(X[i], y[i], features, grow=False) for i in calibrate}
        n_symbols = len(self.symbols_)
        weights = np.zeros((len(features), n_symbols))
        bias = np.zeros(n_symbols)
        total_w, total_b = np.zeros_like(weights), np.zeros_like(bias)  # the sums of c * update, for averaging
        clock = 1
        self.agreeing_ = 0
        for epoch in range(self.epochs):
            agreed = 0
            for i in rng.permutation(train):
                p = prepared[int(i)]
                spans = self._spans(p, X[i].map, weights, bias)
                gold = search(spans, p.table.next, p.starts, max_pieces=self.max_pieces, beam=self.beam, path=p.path, ends=p.ends)
                if len(p.starts) > 1:  # the heading was unknown: a reading agrees only if it gets there whatever it was
                    gold = [g for g in gold if _ends(p.table, g, p.starts) <= (p.ends or set())]
                if not gold:
                    clock += 1
                    continue
                agreed += 1
                free = search(spans, p.table.next, p.starts, max_pieces=self.max_pieces, beam=self.beam)
                for reading, step in self._steps(gold, free, p.ends or set(), epoch):
                    self._update(p, spans, X[i].map, reading, step, clock, weights, bias, total_w, total_b)
                clock += 1
            self.agreeing_ = agreed
            if progress is not None:
                progress.advance(note=f"epoch {epoch + 1}: {agreed} of {len(train)} sentences have a reading that agrees with the path")
        self.features_ = sorted(features, key=features.__getitem__)
        self.weights_ = weights - total_w / clock
        self.bias_ = bias - total_b / clock
        self.temperature_ = self._fit_temperature([X[i] for i in calibrate], [held_out[int(i)] for i in calibrate])
        if progress is not None:
            progress.advance(note=f"temperature {self.temperature_:.2f} from {len(calibrate)} held-out sentences")
        return self

    def _steps(self, gold: list[Reading], free: list[Reading], ends: set[int], epoch: int) -> list[tuple[Reading, float]]:
        """The readings to move the weights by and how far: towards agreeing ones, away from the model's own.

        ``perceptron``: the best agreeing reading against the best one, when
        the best does not agree. ``likelihood``: the gradient of the log of
        the probability of agreeing (both sums over the ``readings`` best of
        the beam, softmax-weighted), at ``rate / (1 + epoch)``.
        """
        if self.update == "perceptron":
            if free and free[0].end in ends:
                return []
            return [(gold[0], 1.0)] + ([(free[0], -1.0)] if free else [])
        rate = float(self.rate) / (1.0 + epoch)
        out: list[tuple[Reading, float]] = []
        for readings, sign in ((gold[: self.readings], rate), (free[: self.readings], -rate)):
            if readings:
                q = _softmax(np.array([r.score for r in readings]))
                out.extend((r, sign * float(w)) for r, w in zip(readings, q, strict=True) if w > 1e-4)
        return out

    def _update(
        self,
        p: _Prepared,
        spans: SpanScores,
        m: Map,
        reading: Reading,
        sign: float,
        clock: int,
        weights: np.ndarray,
        bias: np.ndarray,
        total_w: np.ndarray,
        total_b: np.ndarray,
    ) -> None:
        """Move the weights of the reading's expected word-symbol alignments (and its pieces' symbol biases) by ``sign``."""
        previous = reading.start
        for j, k, piece, pose in reading.spans:
            aligned = (spans.alignment(j, k, piece), spans.seen_alignment(j, k, pose), spans.seen_alignment(j, k, previous, before=True))
            previous = pose
            for symbols, posterior in aligned:
                for position, q in zip(range(j, k), posterior, strict=True):
                    ids = p.feature_ids[position]
                    ids = ids[ids >= 0]
                    step = sign * q[None, :]
                    weights[ids[:, None], symbols[None, :]] += step
                    total_w[ids[:, None], symbols[None, :]] += step * clock
            content = spans.symbols[piece][spans.symbols[piece] > 0]
            bias[content] += sign
            total_b[content] += sign * clock

    def _fit_temperature(self, X: list[Instruction], prepared: list[_Prepared]) -> float:
        """The temperature that makes the held-out ends most probable (1.0 with nothing held out)."""
        scored = []
        for x, p in zip(X, prepared, strict=True):
            readings = self._readings(p, x.map)
            if readings:
                scored.append((np.array([r.score for r in readings]), [r.end in (p.ends or ()) for r in readings]))
        if not scored:
            return 1.0
        best, best_loss = 1.0, math.inf
        for t in np.geomspace(0.05, 50.0, 41):
            loss = 0.0
            for scores, right in scored:
                probs = _softmax(scores / t)
                mass = float(probs[np.array(right)].sum()) if any(right) else 0.0
                loss -= math.log(max(mass, 1e-6))
            if loss < best_loss:
                best, best_loss = float(t), loss
        return best

    # -- reading ----------------------------------------------------------------------------

    def _readings(self, p: _Prepared, m: Map) -> list[Reading]:
        """The best reading per end pose, best first."""
        spans = self._spans(p, m, self.weights_, self.bias_)
        found = search(spans, p.table.next, p.starts, max_pieces=self.max_pieces, beam=self.beam)
        per_end: dict[frozenset[int], Reading] = {}
        for r in found:
            key = _ends(p.table, r, p.starts) if len(p.starts) > 1 else frozenset([r.end])
            if key not in per_end:
                per_end[key] = r
        return list(per_end.values())

    def read(self, instruction: Instruction, nbest: int = 5) -> list[Understood]:
        """The ``nbest`` most probable readings (one per end pose), with RCL and probabilities."""
        self._require_fitted()
        features = {f: i for i, f in enumerate(self.features_)}
        p = self._prepare(instruction, None, features, grow=False)
        readings = self._readings(p, instruction.map)
        if not readings:
            return []
        probs = _softmax(np.array([r.score for r in readings]) / self.temperature_)
        _, _, pieces, _, _ = self._table(instruction.map)
        out = []
        for r, prob in list(zip(readings, probs, strict=True))[: max(1, int(nbest))]:
            chosen = [pieces[a] for _, _, a, _ in r.spans]
            out.append(
                Understood(
                    _program(chosen),
                    p.table.poses[r.end],
                    p.table.poses[r.start],
                    float(prob),
                    tuple(c.text for c in chosen),
                    tuple(tuple(p.words[j:k]) for j, k, _, _ in r.spans),
                    tuple(p.table.poses[e] for e in sorted(_ends(p.table, r, p.starts))),
                )
            )
        return out

    def predict(self, X: typing.Sequence[Instruction]) -> list[tuple[str, str] | None]:
        """The end pose ``(node, heading)`` of each instruction's best reading (None where none runs)."""
        out: list[tuple[str, str] | None] = []
        for x in X:
            best = self.read(x, nbest=1)
            out.append(best[0].end if best else None)
        return out

    # -- the model file ---------------------------------------------------------------------

    def _state(self) -> tuple[dict[str, typing.Any], dict[str, np.ndarray]]:
        state = {"symbols": list(self.symbols_), "features": list(self.features_), "temperature": float(self.temperature_), "agreeing": int(self.agreeing_)}
        return state, {"weights": self.weights_.astype(np.float32), "bias": self.bias_.astype(np.float32)}

    def _restore(self, state: dict[str, typing.Any], arrays: typing.Mapping[str, np.ndarray]) -> None:
        symbols, features = state["symbols"], state["features"]
        if not (
            isinstance(symbols, list) and all(isinstance(s, str) for s in symbols) and isinstance(features, list) and all(isinstance(f, str) for f in features)
        ):
            raise ValueError("symbols and features must be lists of strings")
        weights, bias = np.asarray(arrays["weights"], dtype=float), np.asarray(arrays["bias"], dtype=float)
        if weights.shape != (len(features), len(symbols)) or bias.shape != (len(symbols),) or not (np.isfinite(weights).all() and np.isfinite(bias).all()):
            raise ValueError(f"weights {weights.shape} and bias {bias.shape} do not fit {len(features)} features and {len(symbols)} symbols")
        temperature = float(state["temperature"])
        if not (math.isfinite(temperature) and temperature > 0):
            raise ValueError(f"temperature must be positive, not {temperature!r}")
        self.symbols_, self.features_ = list(symbols), list(features)
        self.weights_, self.bias_, self.temperature_ = weights, bias, temperature
        self.agreeing_ = int(state.get("agreeing", 0))


def _ends(table: Transitions, reading: Reading, starts: typing.Sequence[int]) -> frozenset[int]:
    """Where the reading's pieces end from each of ``starts`` they run from (the start heading may be unknown)."""
    out = set()
    for pose in starts:
        for _, _, piece, _ in reading.spans:
            pose = int(table.next[pose, piece])
            if pose < 0:
                break
        else:
            out.add(pose)
    return frozenset(out)


def _softmax(x: np.ndarray) -> np.ndarray:
    z = np.exp(x - x.max())
    return typing.cast(np.ndarray, z / z.sum())
