"""A seeded generator of (sentence, logical form) pairs for the attribute parser, with a held-out split.

    >>> import random
    >>> describe(read_lf("lambda x. color(x, red) & shape(x, cube)"), random.Random(3))  # doctest: +SKIP
    'grab the red blocks'

Sentences are built from phrasing pieces — commands ("put X in the bin",
"these are X, pick them up"), determiners, noun phrases for a group ("the red
cube", "the blocks that are red", "the orange thing"), unions ("X and Y",
"X, Y and Z"), colour coordinations sharing one noun ("the red and blue
cubes": a red cube and a blue cube) and exclusions ("all but X", "everything except X", "leave X
and take the rest") — with synonyms (block/box for cube, sphere for ball,
brick for rectangle, wedge for triangle, tube for cylinder) and singular or
plural at random. Each piece is marked ``train`` or ``test``:

- a *held-out phrasing* uses at least one ``test`` piece (new words around
  the attribute words, known words in new orders);
- a *held-out combination* is a (color, shape) pair of :data:`HELD_OUT_COMBINATIONS`,
  which no training sentence names together (each of its words is trained
  in other combinations).

Training pairs use only ``train`` pieces and no held-out combination, so the
``test`` split measures generalisation to both. :func:`describe` phrases any
description (the lead's scene-level corpus uses it); :func:`generate` makes
the pairs and :func:`write` the JSONL (``{"text", "lf", "split"}`` per line).

    python -m groundling.plugins.parsers.attributes.corpus --out data/tabletop/descriptions.jsonl
    python -m groundling.plugins.parsers.attributes.corpus --validation --out data/corpus/attributes_validation.jsonl

The validation split for design choices (:func:`validation_pairs`) is the
held-out part of the generator drawn with :data:`VALIDATION_SEED`, every
sentence of the shipped corpus left out: a choice made on it has seen none of
the sentences of the ``test`` split.

The module holds :func:`describe`, :func:`random_description`, :func:`generate`,
:func:`validation_pairs`, :func:`write` and :func:`read_pairs`.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import typing
from collections.abc import Sequence

from groundling import atomic

from .logical_forms import COLORS, SHAPES, Description, Group, lf_text, read_lf

__all__ = ["HELD_OUT_COMBINATIONS", "describe", "generate", "random_description", "read_pairs", "write"]

HELD_OUT_COMBINATIONS = frozenset(
    {("green", "arch"), ("purple", "ball"), ("white", "cylinder"), ("brown", "triangle"), ("yellow", "rectangle"), ("orange", "cube"), ("blue", "arch")}
)
"""(color, shape) pairs that only test sentences name together."""

SHAPE_NOUNS: dict[str, tuple[tuple[str, str], ...]] = {
    "cube": (("cube", "cubes"), ("block", "blocks"), ("box", "boxes")),
    "cylinder": (("cylinder", "cylinders"), ("tube", "tubes")),
    "triangle": (("triangle", "triangles"), ("wedge", "wedges")),
    "arch": (("arch", "arches"),),
    "ball": (("ball", "balls"), ("sphere", "spheres")),
    "rectangle": (("rectangle", "rectangles"), ("brick", "bricks")),
}
"""Singular and plural nouns for each shape (synonyms included)."""

# (text, split) pieces; "{X}" is the noun phrase, "{them}" its pronoun, "{U}" a union of noun phrases
_TRAIN, _TEST = "train", "test"
_HEADS = (
    (("one", "ones"), _TRAIN),
    (("thing", "things"), _TRAIN),
    (("object", "objects"), _TRAIN),
    (("toy", "toys"), _TRAIN),
    (("piece", "pieces"), _TRAIN),
    (("item", "items"), _TEST),
)
_DETS_SG = (("the", _TRAIN), ("a", _TRAIN), ("that", _TRAIN), ("this", _TRAIN), ("every", _TRAIN), ("each", _TRAIN), ("any", _TEST))
_DETS_PL = (
    ("the", _TRAIN),
    ("all the", _TRAIN),
    ("all", _TRAIN),
    ("these", _TRAIN),
    ("those", _TRAIN),
    ("all of the", _TRAIN),
    ("", _TRAIN),
    ("every one of the", _TEST),
    ("both of the", _TEST),
)
_BOTH = (
    ("{c} {n}", _TRAIN),
    ("{n} that {be} {c}", _TRAIN),
    ("{c} coloured {n}", _TRAIN),
    ("{c} {n}", _TRAIN),
    ("{n} which {be} {c}", _TEST),
    ("{c} colored {n}", _TEST),
)
_COLOR_ONLY = (("{c} {h}", _TRAIN), ("{h} that {be} {c}", _TRAIN), ("{c} {h}", _TRAIN), ("{h} which {be} {c}", _TEST))
_SHAPE_ONLY = (("{n}", _TRAIN), ("{n} of any colour", _TRAIN), ("{n}", _TRAIN), ("{n} whatever the colour", _TEST))
_FRAMES = (
    ("{X}", _TRAIN),
    ("put {X} in the bin", _TRAIN),
    ("pick up {X}", _TRAIN),
    ("pick {X} up", _TRAIN),
    ("grab {X}", _TRAIN),
    ("take {X}", _TRAIN),
    ("move {X} into the bin", _TRAIN),
    ("please put {X} in the basket", _TRAIN),
    ("i want {X}", _TRAIN),
    ("could you pick up {X}", _TRAIN),
    ("drop {X} into the container", _TRAIN),
    ("put {X} away", _TRAIN),
    ("{intro} {X}, pick {them} up", _TRAIN),
    ("find {X} and put {them} in the bin", _TRAIN),
    ("get {X} into the bin please", _TRAIN),
    ("would you collect {X}", _TEST),
    ("place {X} in the bin", _TEST),
    ("i need {X} in the basket", _TEST),
    ("{X} into the bin please", _TEST),
    ("{intro} {X}, put {them} in the bin", _TEST),
    ("kindly fetch {X}", _TEST),
)
_UNION2 = (("{a} and {b}", _TRAIN), ("{a}, {b}", _TRAIN), ("{a} and {b}", _TRAIN), ("{a} and also {b}", _TEST), ("both {a} and {b}", _TEST))
_UNION3 = (("{a}, {b} and {c}", _TRAIN), ("{a}, {b}, and {c}", _TRAIN), ("{a} and {b} and {c}", _TEST))
# colour coordination sharing the noun: "{cs}" the colours ("red and blue"), "{n}" the plural noun or head
_SHARED = (("{cs} {n}", _TRAIN), ("{cs} coloured {n}", _TRAIN), ("{cs} {n}", _TRAIN), ("{cs} colored {n}", _TEST))
_COLORS2 = (("{a} and {b}", _TRAIN),)
_COLORS3 = (("{a}, {b} and {c}", _TRAIN), ("{a}, {b}, and {c}", _TRAIN), ("{a} and {b} and {c}", _TEST))
_EXCLUDE = (
    ("all but {U}", _TRAIN),
    ("everything except {U}", _TRAIN),
    ("everything but {U}", _TRAIN),
    ("all the toys except {U}", _TRAIN),
    ("all the objects but {U}", _TRAIN),
    ("everything apart from {U}", _TRAIN),
    ("all except {U}", _TEST),
    ("everything other than {U}", _TEST),
    ("every toy but {U}", _TEST),
)
_EXCLUDE_SENTENCES = (("leave {U} and take the rest", _TRAIN), ("{U} stay, take everything else", _TRAIN), ("leave {U} behind and pick up the rest", _TEST))
_EVERYTHING = (("everything", _TRAIN), ("all the toys", _TRAIN), ("all of the toys", _TEST))


def _pick(rng: random.Random, pieces: Sequence[tuple[object, str]], split: str) -> tuple[object, bool]:
    """A piece allowed in ``split`` ("train": train pieces only; "test"/"any": all), and whether it is a test piece."""
    allowed = [p for p in pieces if split != _TRAIN or p[1] == _TRAIN]
    text, which = rng.choice(allowed)
    return text, which == _TEST


class _Phraser:
    def __init__(self, rng: random.Random, split: str) -> None:
        self.rng, self.split, self.novel = rng, split, False

    def pick(self, pieces: Sequence[tuple[typing.Any, str]]) -> typing.Any:
        text, novel = _pick(self.rng, pieces, self.split)
        self.novel |= novel
        return text

    def determiner(self, plural: bool, avoid: str = "") -> str:
        """A determiner, one not starting with ``avoid`` when given (no "both both of the ...")."""
        pieces: tuple[tuple[str, str], ...] = _DETS_PL if plural else _DETS_SG
        if avoid:
            pieces = tuple(p for p in pieces if not p[0].startswith(avoid))
        return self.pick(pieces)

    def noun_phrase(self, group: Group, plural: bool, determiner: bool = True, avoid: str = "") -> str:
        color, shape = group.get("color"), group.get("shape")
        number = 1 if plural else 0
        be = "are" if plural else "is"
        if color and shape:
            form = self.pick(_BOTH)
        elif color:
            form = self.pick(_COLOR_ONLY)
        else:
            form = self.pick(_SHAPE_ONLY)
        noun = self.rng.choice(SHAPE_NOUNS[shape])[number] if shape else ""
        head = self.pick(_HEADS)[number] if not shape else ""
        phrase = form.format(c=color, n=noun, h=head, be=be)
        if determiner:
            phrase = f"{self.determiner(plural, avoid)} {phrase}".strip()
        return phrase

    def shared_phrase(self, groups: Sequence[Group], determiner: bool = True, avoid: str = "") -> str:
        """Groups that differ only in colour, their colours coordinated before one plural noun: "the red and blue cubes"."""
        colors = [str(g.get("color")) for g in groups]
        shape = groups[0].get("shape")
        if len(colors) == 2:
            cs = self.pick(_COLORS2).format(a=colors[0], b=colors[1])
        else:
            cs = self.pick(_COLORS3).format(a=colors[0], b=colors[1], c=", ".join(colors[2:]))
        noun = self.rng.choice(SHAPE_NOUNS[shape])[1] if shape else self.pick(_HEADS)[1]
        phrase = self.pick(_SHARED).format(cs=cs, n=noun)
        if determiner:
            phrase = f"{self.determiner(True, 'both' if len(colors) > 2 else avoid)} {phrase}".strip()
        return phrase

    def chunks(self, groups: Sequence[Group], plural: bool | None) -> list[list[Group]]:
        """The groups in the order given, those differing only in colour gathered (at random) to share a noun."""
        out: list[list[Group]] = []
        shared: dict[tuple, list[Group]] = {}
        for g in groups:
            if plural is not False and g.get("color") is not None:
                key = tuple(lit for lit in g.literals if lit[0] != "color")
                if key in shared:
                    shared[key].append(g)
                    continue
                shared[key] = [g]
                out.append(shared[key])
            else:
                out.append([g])
        split = []
        for chunk in out:
            if len(chunk) > 1 and self.rng.random() >= 0.7:
                split += [[g] for g in chunk]
            else:
                split.append(chunk)
        return split

    def union(self, groups: Sequence[Group], plural: bool | None) -> tuple[str, bool]:
        chunks = self.chunks(groups, plural)
        plurals = [len(c) > 1 or (self.rng.random() < 0.6 if plural is None else plural) for c in chunks]
        elide = len(chunks) > 1 and self.rng.random() < 0.25
        form = self.pick(_UNION2) if len(chunks) == 2 else self.pick(_UNION3) if len(chunks) > 2 else ""
        avoid = "both" if form.startswith("both") else ""  # "both {a} and {b}" takes no "both of the" inside
        phrases = []
        for k, (chunk, p) in enumerate(zip(chunks, plurals)):
            det = not (elide and k > 0)
            if len(chunk) > 1:
                phrases.append(self.shared_phrase(chunk, determiner=det, avoid=avoid))
            else:
                phrases.append(self.noun_phrase(chunk[0], p, determiner=det, avoid=avoid))
        for k in range(1, len(phrases)):
            # "the ones that are red and blue cubes" would read as a shared noun: the second phrase takes "the"
            if phrases[k - 1].split()[-1] in COLORS and phrases[k].split()[0] in COLORS:
                phrases[k] = "the " + phrases[k]
        if len(phrases) == 1:
            text = phrases[0]
        elif len(phrases) == 2:
            text = form.format(a=phrases[0], b=phrases[1])
        else:
            text = form.format(a=phrases[0], b=phrases[1], c=", ".join(phrases[2:]))
        return text, len(phrases) > 1 or plurals[0]

    def sentence(self, d: Description, plural: bool | None) -> str:
        groups = list(d.groups)
        self.rng.shuffle(groups)
        if d.exclude and not groups:
            x, many = self.pick(_EVERYTHING), True
        elif d.exclude and self.rng.random() < 0.15:
            u, _ = self.union(groups, plural)
            return self.pick(_EXCLUDE_SENTENCES).format(U=u)
        elif d.exclude:
            u, _ = self.union(groups, plural)
            x, many = self.pick(_EXCLUDE).format(U=u), True
        else:
            x, many = self.union(groups, plural)
        frame = self.pick(_FRAMES)
        intro = "these are" if many else "this is"
        return frame.format(X=x, them="them" if many else "it", intro=intro)


def describe(target: Group | Description, rng: random.Random, split: str = "any", plural: bool | None = None) -> str:
    """A sentence that asks for ``target``; ``split`` "train" uses only training phrasings ("any"/"test": all).

    ``plural`` fixes the number of every noun phrase (None: at random).
    """
    if split not in (_TRAIN, _TEST, "any"):
        raise ValueError(f"split must be train, test or any, not {split!r}")
    d = Description((target,)) if isinstance(target, Group) else target
    return _Phraser(rng, split).sentence(d, plural)


def _random_group(rng: random.Random, allowed: typing.Callable[[Group], bool]) -> Group:
    while True:
        kind = rng.random()
        color, shape = rng.choice(COLORS), rng.choice(SHAPES)
        if kind < 0.5:
            group = Group.of(color=color, shape=shape)
        elif kind < 0.75:
            group = Group.of(color=color)
        else:
            group = Group.of(shape=shape)
        if allowed(group):
            return group


def random_description(rng: random.Random, allowed: typing.Callable[[Group], bool] = lambda group: True) -> Description:
    """A random description: mostly one group, some unions of two or three, some exclusions, a few "everything".

    About a third of the unions are of groups that differ only in colour ("the
    red and blue cubes", "the red and green ones"), which may share one noun.
    """
    r = rng.random()
    if r < 0.03:
        return Description((), exclude=True)
    n = 1 if r < 0.68 else 2 if r < 0.90 else 3
    exclude = rng.random() < 0.16 and n < 3
    groups: list[Group] = []
    if n > 1 and rng.random() < 0.35:
        shape = rng.choice(SHAPES) if rng.random() < 0.75 else None
        colors = rng.sample(COLORS, n)
        groups = [Group.of(color=c, shape=shape) if shape else Group.of(color=c) for c in colors]
        if not all(allowed(g) for g in groups):
            groups = []
    while len(groups) < n:
        g = _random_group(rng, allowed)
        if g not in groups:
            groups.append(g)
    return Description(tuple(groups), exclude=exclude)


def _combination(group: Group) -> tuple[str | None, str | None]:
    return group.get("color"), group.get("shape")


def generate(n: int = 1500, seed: int = 0, test_share: float = 0.4) -> list[dict[str, str]]:
    """``n`` pairs ``{"text", "lf", "split"}``; about ``test_share`` of them held out (phrasing or combination)."""
    rng = random.Random(seed)
    out: list[dict[str, str]] = []
    seen: set[str] = set()

    def trained(group: Group) -> bool:
        return _combination(group) not in HELD_OUT_COMBINATIONS

    attempts = 0
    while len(out) < n:
        attempts += 1
        if attempts > 50 * n:
            raise RuntimeError("cannot make that many distinct sentences")
        if rng.random() >= test_share:
            d = random_description(rng, trained)
            phraser = _Phraser(rng, _TRAIN)
            split = _TRAIN
        else:
            if rng.random() < 0.5:  # a held-out combination, any phrasing
                d = random_description(rng)
                if all(trained(g) for g in d.groups):
                    continue
                phraser = _Phraser(rng, "any")
            else:  # a held-out phrasing
                d = random_description(rng)
                phraser = _Phraser(rng, _TEST)
                phraser.novel = False
            split = _TEST
        text = " ".join(phraser.sentence(d, None).split())
        if split == _TEST and all(trained(g) for g in d.groups) and not phraser.novel:
            continue  # nothing held out in it after all
        if text in seen:
            continue
        seen.add(text)
        out.append({"text": text, "lf": lf_text(d), "split": split})
    return out


SEED = 0
VALIDATION_SEED = 1


def validation_pairs(n: int = 1500, seed: int = VALIDATION_SEED, corpus_seed: int = SEED) -> list[dict[str, str]]:
    """The held-out pairs of :func:`generate` with ``seed``, without any text of the corpus made with ``corpus_seed``; split ``validation``."""
    taken = {pair["text"] for pair in generate(n, corpus_seed)}
    return [{**pair, "split": "validation"} for pair in generate(n, seed) if pair["split"] == _TEST and pair["text"] not in taken]


def write(path: str | os.PathLike, n: int = 1500, seed: int = SEED, *, validation: bool = False) -> int:
    """Write :func:`generate`'s pairs (or, with ``validation``, :func:`validation_pairs`) as JSONL to ``path``; the number written."""
    pairs = validation_pairs(n) if validation else generate(n, seed)
    with atomic.atomic_open(path, "w") as f:
        for pair in pairs:
            f.write(json.dumps(pair) + "\n")
    return len(pairs)


def read_pairs(path: str | os.PathLike, split: str | None = None) -> list[tuple[str, Description]]:
    """(text, description) pairs of a JSONL file, only those of ``split`` when given (lines without one count as any).

    ValueError (one line, with the line number) for a line that is not a pair.
    """
    out = []
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.readlines()
    except OSError as error:
        raise ValueError(f"cannot read {os.fspath(path)}: {error.strerror or error}") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            text, lf = row["text"], row["lf"]
            if not isinstance(text, str):
                raise ValueError("text is not a string")
            description = read_lf(lf)
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"{os.fspath(path)}:{number}: not a (text, lf) pair: {str(error).splitlines()[0]}") from None
        if split is None or row.get("split", split) == split:
            out.append((text, description))
    if not out:
        raise ValueError(f"{os.fspath(path)}: no pairs{f' in split {split!r}' if split else ''}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="write the attribute description corpus")
    parser.add_argument("--out", required=True)
    parser.add_argument("--n", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--validation", action="store_true", help="write the validation split instead (seed VALIDATION_SEED, none of the corpus's texts)")
    args = parser.parse_args(argv)
    count = write(args.out, args.n, args.seed, validation=args.validation)
    print(f"wrote {count} pairs to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
