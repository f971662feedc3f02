"""The selection corpus: (scene, sentence, target set) cases for ``groundling eval selection``, generated and seeded.

Each case is a generated scene (:func:`~groundling.plugins.actuators.simarm.tabletop_scenes.generate_scene`,
seeds apart from the attribute classifiers' training, validation and test
scenes), a sentence asking for some of its objects, and the ids of the
objects it means, worked out from the scene's own words. Descriptions are
drawn from what the scene holds (a colour, a shape or both of one of its
objects, two such groups, "all but" one), so most ask for something
present; about one in twelve names something absent ("the purple one" with
no purple object), whose target is empty: the robot should choose nothing.

Every sentence is held out from the attribute parser's training, in one of
two ways, checked here against the training split of
``data/tabletop/descriptions.jsonl`` (:class:`HeldOut`):

* a *held-out phrasing*: with colour words and shape nouns replaced by
  placeholders, the sentence has a word pair (start and end of the sentence
  counted as words) that no training sentence has -- a new word around the
  attribute words, or known words in a new order;
* a *held-out combination*: it names a (colour, shape) pair of
  :data:`~groundling.plugins.parsers.attributes.corpus.HELD_OUT_COMBINATIONS`,
  which no training sentence names together.

Sentences are drawn with the parser corpus's phrasings
(:func:`~groundling.plugins.parsers.attributes.corpus.describe`, ``split="test"``)
until one is held out. Two splits, on different scenes: ``cases.jsonl`` (the
test split, scenes 7000-7099: the figures reported in docs/tabletop.md) and
``validation.jsonl`` (scenes 7100-7139: for every design choice).

Files: ``DIR/scenes/sNNNN.json`` (the scene format of docs/tabletop.md),
``DIR/cases.jsonl`` and ``DIR/validation.jsonl`` (``{"scene":
"scenes/sNNNN.json", "text": ..., "target": [...]}``, scene paths relative to
the JSONL file). ``python -m groundling.plugins.actuators.pickplace.evaluation.selection_corpus
--out data/tabletop/selection`` writes the shipped corpus (tests/test_pickplace_task.py
regenerates it and compares it with the shipped files).

The module holds :class:`HeldOut`, :func:`target_of`, :func:`cases_for` and :func:`write`.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import typing
from pathlib import Path

from groundling import atomic

__all__ = ["SCENE_SEEDS", "SPLITS", "VALIDATION_SEEDS", "HeldOut", "cases_for", "target_of", "write"]

SCENE_SEEDS = range(7000, 7100)  # the test split; apart from the attribute model's scenes (1000-1119, 5000-5039, 6000-6039)
VALIDATION_SEEDS = range(7100, 7140)
SPLITS = {"cases.jsonl": (SCENE_SEEDS, 0), "validation.jsonl": (VALIDATION_SEEDS, 1)}  # file: (scene seeds, sentence seed)
PER_SCENE = 6
ABSENT_SHARE = 1 / 12
DRAWS = 40  # phrasings drawn for one description before another description is tried


class HeldOut:
    """Whether a sentence is held out from the parser's training sentences (see the module docstring)."""

    def __init__(self, training_texts: typing.Iterable[str]) -> None:
        from groundling.plugins.parsers.attributes.corpus import HELD_OUT_COMBINATIONS, SHAPE_NOUNS
        from groundling.vocabulary import COLORS

        self.combinations = HELD_OUT_COMBINATIONS
        self.colours = frozenset(COLORS)
        self.nouns = frozenset(w for forms in SHAPE_NOUNS.values() for form in forms for w in form)
        self.pairs: set[tuple[str, str]] = set()
        for text in training_texts:
            self.pairs |= self._pairs(text)

    @classmethod
    def shipped(cls) -> HeldOut:
        """Against the training split of the shipped ``data/tabletop/descriptions.jsonl``."""
        from groundling.plugins.parsers.attributes.corpus import read_pairs
        from groundling.resources import shipped_data_dir

        return cls(text for text, _ in read_pairs(shipped_data_dir() / "tabletop" / "descriptions.jsonl", "train"))

    def _pairs(self, text: str) -> set[tuple[str, str]]:
        words = ["<s>"] + ["<colour>" if w in self.colours else "<noun>" if w in self.nouns else w for w in text.lower().replace(",", " , ").split()] + ["</s>"]
        return set(itertools.pairwise(words))

    def phrasing(self, text: str) -> bool:
        """A word pair (attribute words as placeholders) no training sentence has."""
        return bool(self._pairs(text) - self.pairs)

    def combination(self, description: typing.Any) -> bool:
        """A (colour, shape) pair no training sentence names together."""
        return any((g.get("color"), g.get("shape")) in self.combinations for g in description.groups)

    def __call__(self, text: str, description: typing.Any) -> bool:
        return self.combination(description) or self.phrasing(text)


def target_of(description: typing.Any, objects: typing.Sequence[typing.Any]) -> list[str]:
    """The ids of the scene objects the description is true of (by their words)."""
    out = []
    for o in objects:
        words = {"color": o.color, "shape": o.shape}
        inside = any(all(words.get(a) == v for a, v in g.literals) for g in description.groups)
        if inside != description.exclude:
            out.append(o.id)
    return out


def _group_of(rng: random.Random, o: typing.Any) -> typing.Any:
    from groundling.plugins.parsers.attributes.logical_forms import Group

    kind = rng.random()
    if kind < 0.45:
        return Group.of(color=o.color, shape=o.shape)
    if kind < 0.75:
        return Group.of(color=o.color)
    return Group.of(shape=o.shape)


def _absent(rng: random.Random, objects: typing.Sequence[typing.Any]) -> typing.Any | None:
    """A group no object of the scene fits: a colour or a shape it lacks, or a pairing it lacks."""
    from groundling.plugins.parsers.attributes.logical_forms import Group
    from groundling.vocabulary import COLORS, SHAPES

    colours = [c for c in COLORS if all(o.color != c for o in objects)]
    shapes = [s for s in SHAPES if all(o.shape != s for o in objects)]
    choices = [Group.of(color=c) for c in colours] + [Group.of(shape=s) for s in shapes]
    pairs = [Group.of(color=c, shape=s) for c in COLORS for s in SHAPES if all((o.color, o.shape) != (c, s) for o in objects)]
    pool = choices if choices and rng.random() < 0.6 else pairs
    return rng.choice(pool) if pool else None


def cases_for(scene: typing.Any, rng: random.Random, n: int = PER_SCENE, held_out: HeldOut | None = None) -> list[dict[str, typing.Any]]:
    """``n`` (text, target) cases for one scene, each with a different target set where the scene allows.

    Every sentence passes ``held_out`` (default: against the shipped parser corpus's training split).
    """
    from groundling.plugins.parsers.attributes.corpus import describe
    from groundling.plugins.parsers.attributes.logical_forms import Description

    held_out = held_out or HeldOut.shipped()
    out: list[dict[str, typing.Any]] = []
    seen: set[tuple[str, ...]] = set()
    for _ in range(n * 20):
        if len(out) >= n:
            break
        roll = rng.random()
        if roll < ABSENT_SHARE:
            group = _absent(rng, scene.objects)
            if group is None:
                continue
            description = Description((group,))
        elif roll < 0.70:
            description = Description((_group_of(rng, rng.choice(scene.objects)),))
        elif roll < 0.88:
            a, b = rng.sample(list(scene.objects), 2) if len(scene.objects) > 1 else (scene.objects[0],) * 2
            description = Description((_group_of(rng, a), _group_of(rng, b)))
        else:
            description = Description((_group_of(rng, rng.choice(scene.objects)),), exclude=True)
        target = target_of(description, scene.objects)
        key = tuple(target)
        if (key in seen and target) or (description.exclude and not target) or (len(target) == len(scene.objects) and not description.exclude):
            continue  # the same set again, or a request for everything by accident
        # one group names its objects in the number there are of them ("the red cube", "the red cubes")
        plural = None if len(description.groups) > 1 or description.exclude or not target else len(target) > 1
        text = next((t for t in (describe(description, rng, split="test", plural=plural) for _ in range(DRAWS)) if held_out(t, description)), None)
        if text is None:
            continue  # no held-out phrasing of this one: another description
        seen.add(key)
        out.append({"text": text, "target": target})
    return out


def lines_for(seeds: typing.Iterable[int], seed: int, per_scene: int = PER_SCENE, held_out: HeldOut | None = None) -> tuple[dict[str, typing.Any], list[str]]:
    """The scenes of ``seeds`` (by file name) and the JSONL lines of their cases, sentences seeded by ``seed``."""
    from groundling.plugins.actuators.simarm.tabletop_scenes import generate_scene

    held_out = held_out or HeldOut.shipped()
    rng = random.Random(seed)
    scenes, lines = {}, []
    for s in seeds:
        name = f"scenes/s{s:04d}.json"
        scenes[name] = generate_scene(s)
        for case in cases_for(scenes[name], rng, per_scene, held_out):
            lines.append(json.dumps({"scene": name, **case}))
    return scenes, lines


def write(out_dir: str | os.PathLike[str], per_scene: int = PER_SCENE) -> dict[str, int]:
    """Write the scenes, ``cases.jsonl`` (test) and ``validation.jsonl`` under ``out_dir``; the number of cases per file."""
    from groundling.plugins.actuators.simarm.tabletop_scenes import save_scene

    root = Path(out_dir)
    (root / "scenes").mkdir(parents=True, exist_ok=True)
    held_out = HeldOut.shipped()
    counts = {}
    for file, (seeds, seed) in SPLITS.items():
        scenes, lines = lines_for(seeds, seed, per_scene, held_out)
        for name, scene in scenes.items():
            save_scene(scene, root / name)
        atomic.write_text(root / file, "\n".join(lines) + "\n")
        counts[file] = len(lines)
    return counts


def main(argv: typing.Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="selection_corpus", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", required=True, metavar="DIR")
    args = parser.parse_args(argv)
    for file, n in write(args.out).items():
        print(f"{n} cases written to {args.out}/{file}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
