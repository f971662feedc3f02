"""The learned attribute parser: descriptions ("the red cubes and the blue ball") to logical forms.

    >>> texts, forms = zip(*read_pairs("data/tabletop/descriptions.jsonl", "train"))            # doctest: +SKIP
    >>> parser = AttributeParser().fit(texts, forms)                                            # doctest: +SKIP
    >>> parser.parse("all but the green ones")                                                  # doctest: +SKIP
    [(Description(groups=(Group(literals=(('color', 'green'),)),), exclude=True), 0.99)]

**What is shared with the RCL parser.** The learner *is* the RCL parser's
default learner, :class:`~groundling.plugins.parsers.rcl.segmental.SegmentalParser`,
subclassed: the same semi-Markov log-linear model over segmentations of the
sentence (template bias, words, bigrams, first/last word, the words around a
segment, its length; skipped words and their bigrams), the same training (exact
forward-backward expectations, derivation hidden, AdaGrad with L2, the
rare-word unknown-token trick), the same decoder (beam over positions merging
equal readings, probabilities over the exact partition function), the same
tokeniser, spelling correction of unknown words, scikit-learn estimator API
(``fit(X, y)``, ``predict``, ``score``) and model file (one ``.npz``).
Nothing of it is copied: the subclass replaces only the hooks that name the
term language (``_read_target``, ``_abstract``, ``_read_template``, the
format name) and how a reading becomes an output.

**What is not shared.** The term language. A description is written for the
learner as a sequence of *statements* over a term table of seventeen:
``(color V)`` for the eight colours, ``(shape V)`` for the six shapes,
``(union)`` between groups, ``(share)`` between colours that share the noun
after them and ``(all-but)`` for an exclusion (alone: everything)::

    all - ((lambda x. color(x, red) & shape(x, cube)) | (lambda x. shape(x, ball)))
    -> (all-but) (color red) (shape cube) (union) (shape ball)
    the red and blue cubes: (lambda x. color(x, red) & shape(x, cube)) | (lambda x. color(x, blue) & shape(x, cube))
    -> (color red) (share) (color blue) (shape cube)     or the plain union of the two groups

A colour before ``(share)`` takes the other literals of the last part ("the
red and blue cubes"); a part with all the last part's attributes takes nothing
("the red ones and the blue ones" may be said either way); anything else
before ``(share)`` ("balls and red cubes") writes no description.

The templates (the lexicon's meanings) are induced from the training pairs'
statements, one statement each (``max_statements=1``), so every colour and
shape is learned on its own and combinations never seen in training parse. A
logical form fixes no order of its groups, of a group's literals, or of where
"all but" is said ("leave the green ones and take the rest"), or of whether
colours share a noun, so the gold of
a pair is *every* order: :meth:`AttributeParser._gold_options` writes them as
one lattice of statement states (a trie with one final state), over which the
learner's forward-backward already sums — the order is as hidden as the
segmentation. Readings are turned back into :class:`Description` values
(invalid sequences, such as two colours in one group, are dropped) and
readings meaning the same description are merged.

**Unknown words** are corrected by spelling when close to a known word, else
read as the unknown-word token, which the model has learned to skip; a segment
of unknown words evokes nothing. A sentence whose probability of saying
anything (of not being read as all skipped words) is below ``min_something``,
or most of whose words are unknown, has no parse: ``parse`` returns ``[]``
("the mauve one" is not read as some colour). Singular and plural nouns are
different words that the training pairs teach to evoke the same statement.

The module holds :class:`AttributeParser` and :data:`STATEMENTS`.
"""

from __future__ import annotations

import itertools
import typing
from collections.abc import Sequence

from groundling.models import ProgressLike
from groundling.plugins.parsers.rcl.segmental import SegmentalParser
from groundling.plugins.parsers.rcl.templates import Template

from .logical_forms import ATTRIBUTES, Description, Group, lf_text, read_lf

__all__ = ["FORMAT", "STATEMENTS", "VERSION", "AttributeParser", "statements_of"]

FORMAT = "groundling-attributes-segmental"
VERSION = 2
UNION, SHARE, ALL_BUT = "(union)", "(share)", "(all-but)"
STATEMENTS = tuple(f"({a} {v})" for a, values in ATTRIBUTES.items() for v in values) + (UNION, SHARE, ALL_BUT)
"""The term table: one statement per attribute value, and the connectives."""
_LITERAL = {f"({a} {v})": (a, v) for a, values in ATTRIBUTES.items() for v in values}
_SHARED_ATTRIBUTE = "color"  # "the red and blue cubes": colours coordinated, the rest shared


class _Orders(list[str]):
    """The statements of a description in one order (the list) and every order it may be said in (``orders``)."""

    orders: list[tuple[str, ...]]


def _literal_orders(literals: Sequence[tuple[str, str]]) -> list[tuple[str, ...]]:
    return [tuple(f"({a} {v})" for a, v in p) for p in itertools.permutations(literals)]


def _chunk_orders(chunk: Sequence[Group]) -> list[tuple[str, ...]]:
    """The ways to say one group, or groups differing only in colour with their colours coordinated."""
    if len(chunk) == 1:
        return _literal_orders(chunk[0].literals)
    out = []
    for order in itertools.permutations(chunk):
        head = [stmt for g in order[:-1] for stmt in (f"({_SHARED_ATTRIBUTE} {g.get(_SHARED_ATTRIBUTE)})", SHARE)]
        out += [(*head, *last) for last in _literal_orders(order[-1].literals)]
    return out


def _chunkings(groups: Sequence[Group]) -> list[list[tuple[Group, ...]]]:
    """The groups as said one by one, and with each set of groups that differ only in colour said together."""
    classes: dict[tuple, list[Group]] = {}
    for g in groups:
        if g.get(_SHARED_ATTRIBUTE) is not None:
            classes.setdefault(tuple(lit for lit in g.literals if lit[0] != _SHARED_ATTRIBUTE), []).append(g)
    shared = [tuple(c) for c in classes.values() if len(c) > 1]
    out = []
    for together in itertools.product((False, True), repeat=len(shared)):
        joined = [c for c, t in zip(shared, together) if t]
        chunks = joined + [(g,) for g in groups if not any(g in c for c in joined)]
        out.append(chunks)
    return out


def statements_of(d: Description, max_orders: int = 400) -> list[tuple[str, ...]]:
    """Every statement sequence that writes ``d``: groups, literals and "all but" in any order.

    Groups that differ only in colour may also be said together, their colours
    joined by ``(share)`` before the literals they share ("the red and blue
    cubes": ``(color red) (share) (color blue) (shape cube)``).
    """
    if not d.groups:
        return [(ALL_BUT,)]
    out: dict[tuple[str, ...], None] = {}
    for chunks in _chunkings(d.groups):
        for order in itertools.permutations(chunks):
            for choice in itertools.product(*(_chunk_orders(c) for c in order)):
                body: list[str] = []
                for k, stmts in enumerate(choice):
                    body += ([UNION] if k else []) + list(stmts)
                if d.exclude:
                    out[(ALL_BUT, *body)] = None
                    out[(*body, ALL_BUT)] = None
                else:
                    out[tuple(body)] = None
                if len(out) >= max_orders:
                    return list(out)
    return list(out)


def _chunk(stmts: Sequence[str]) -> list[Group]:
    """The groups of ``(color red) (share) (color blue) (shape cube)``: a colour before ``(share)`` takes the rest of the last part.

    A part before ``(share)`` is a colour alone (it takes the last part's other
    literals) or has the last part's attributes (it shares nothing, as in "the
    red ones and the blue ones"); anything else ("balls and red cubes") is no
    coordination and writes no description.
    """
    parts: list[list[tuple[str, str]]] = [[]]
    for s in stmts:
        if s == SHARE:
            parts.append([])
        elif s in _LITERAL:
            parts[-1].append(_LITERAL[s])
        else:
            raise ValueError(f"{s} inside a group")
    if any(not p for p in parts):
        raise ValueError("an empty group")
    last = parts[-1]
    attributes = {a for a, _ in last}
    groups = []
    for p in parts:
        own = {a for a, _ in p}
        if own == attributes:
            groups.append(Group(tuple(p)))
        elif own == {_SHARED_ATTRIBUTE} and _SHARED_ATTRIBUTE in attributes:
            groups.append(Group(tuple(p) + tuple(lit for lit in last if lit[0] != _SHARED_ATTRIBUTE)))
        else:
            raise ValueError("only colours are coordinated before a shared noun")
    return groups


def description_of(stmts: Sequence[str]) -> Description:
    """The description a statement sequence writes; ValueError when it writes none."""
    stmts = list(stmts)
    exclude = False
    if stmts and stmts[0] == ALL_BUT:
        exclude, stmts = True, stmts[1:]
    elif stmts and stmts[-1] == ALL_BUT:
        exclude, stmts = True, stmts[:-1]
    if not stmts:
        if exclude:
            return Description((), exclude=True)
        raise ValueError("says nothing")
    groups: list[Group] = []
    current: list[str] = []
    for s in stmts + [UNION]:
        if s == UNION:
            if not current:
                raise ValueError("an empty group")
            groups += _chunk(current)
            current = []
        else:
            current.append(s)
    return Description(tuple(groups), exclude=exclude)


class AttributeParser(SegmentalParser):
    """English descriptions of tabletop objects to :class:`Description` logical forms, learned from pairs.

    Parameters are :class:`~groundling.plugins.parsers.rcl.segmental.SegmentalParser`'s
    (defaults tuned to the short sentences of descriptions) plus ``min_something``:
    the least probability of a non-empty reading for a sentence to have a parse.

    Learned state as the segmental learner's: ``vocabulary_``, ``bigrams_``,
    ``templates_`` (statements of :data:`STATEMENTS` seen in training), ``weights_``.
    """

    FORMAT = FORMAT
    VERSION = VERSION
    REFUSAL = "cannot load attribute parser model from {path}: {reason}"

    def __init__(
        self,
        max_segment: int = 4,
        max_statements: int = 1,
        epochs: int = 6,
        learning_rate: float = 0.3,
        l2: float = 1e-5,
        unknown_rate: float = 0.5,
        beam: int = 8,
        stem: int = 0,
        min_known: float = 0.5,
        seed: int = 0,
        min_something: float = 0.5,
    ) -> None:
        super().__init__(
            max_segment=max_segment,
            max_statements=max_statements,
            epochs=epochs,
            learning_rate=learning_rate,
            l2=l2,
            unknown_rate=unknown_rate,
            beam=beam,
            stem=stem,
            min_known=min_known,
            seed=seed,
        )
        self.min_something = min_something

    # -- the term language (hooks of the segmental learner) -------------------------

    def _read_target(self, text: str) -> list[typing.Any]:
        orders = statements_of(read_lf(text))
        out = _Orders(max(orders, key=lambda o: len(set(o))))  # one using every connective, so each is induced
        out.orders = orders
        return out

    def _abstract(self, run: Sequence[typing.Any]) -> tuple[Template, str | None, int | None] | None:
        return Template(tuple(str(s) for s in run)), None, None

    def _read_template(self, text: str) -> Template:
        template = Template(tuple(part.strip() for part in text.split(" ; ")))
        unknown = [s for s in template.statements if s not in STATEMENTS]
        if unknown:
            raise ValueError(f"unknown statement {unknown[0]!r}")
        return template

    def _gold_options(self, stmts: list[typing.Any]) -> list[tuple[int, int, int, int, int]]:
        """The gold as a lattice: every order of the description, prefixes shared, one final state."""
        orders = getattr(stmts, "orders", [tuple(stmts)])
        ids = self._template_ids
        orders = [o for o in orders if all(Template((s,)) in ids for s in o)]
        if not orders:
            return []
        states: dict[tuple[str, ...], int] = {(): 0}
        for order in orders:
            for k in range(1, len(order)):
                states.setdefault(order[:k], len(states))
        final = len(states)
        options: set[tuple[int, int, int, int, int]] = set()
        for order in orders:
            for k, s in enumerate(order):
                stop = final if k == len(order) - 1 else states[order[: k + 1]]
                options.add((states[order[:k]], stop, ids[Template((s,))], -1, -1))
        return sorted(options)

    # -- learning and parsing ------------------------------------------------------

    def fit(self, X: Sequence[str], y: Sequence[str | Description], *, progress: ProgressLike | None = None) -> AttributeParser:
        """Learn from texts ``X`` and their logical forms ``y`` (text or :class:`Description`); ValueError for a bad one."""
        super().fit(X, [lf if isinstance(lf, str) else lf_text(lf) for lf in y], progress=progress)
        return self

    def _text(self, output: typing.Any) -> str:
        return lf_text(output)

    def _matches(self, output: typing.Any, gold: typing.Any) -> bool:
        return bool(output == (read_lf(gold) if isinstance(gold, str) else gold))

    def parse(self, text: str, nbest: int = 5) -> list[tuple[Description, float]]:
        """Up to ``nbest`` (description, probability) pairs, most probable first; [] when nothing parses.

        Nothing parses when the sentence has no words, most of its words are
        unknown, or it most likely names no attribute at all (every word
        skipped, probability at least 1 - ``min_something``).
        """
        if self.something(text) < self.min_something:
            return []
        readings, known = self._readings(text)
        if known < self.min_known:
            return []
        return self._programs(readings, nbest)

    def _programs(self, readings: list[tuple[tuple[str, ...], float]], nbest: int) -> list[tuple[Description, float]]:
        merged: dict[Description, float] = {}
        for stmts, probability in readings:
            try:
                d = description_of(stmts)
            except ValueError:
                continue
            merged[d] = merged.get(d, 0.0) + probability
        return sorted(merged.items(), key=lambda kv: (-kv[1], lf_text(kv[0])))[:nbest]

    def partial(self, text: str) -> tuple[Description, float] | None:
        found = self._programs(self._readings(text)[0], 1)
        return found[0] if found else None

    # -- the shipped model ------------------------------------------------------------

    @classmethod
    def default(cls) -> AttributeParser:
        """The shipped model (data/models/attributes/parser.npz), else one trained on the shipped corpus and cached."""
        from .plugin import load_model

        return typing.cast(AttributeParser, load_model())
