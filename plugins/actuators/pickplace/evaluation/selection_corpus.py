"""The selection corpus: (scene, sentence, target set) cases for ``groundling eval selection``, generated and seeded.

Each case is a generated scene (:func:`~groundling.plugins.actuators.simarm.tabletop_scenes.generate_scene`,
seeds apart from the attribute classifiers' training scenes), a sentence asking
for some of its objects, and the ids of the objects it means, worked out from
the scene's own words. Descriptions are drawn from what the scene holds (a
colour, a shape or both of one of its objects, two such groups, "all but"
one), so most ask for something present; about one in twelve names something
absent ("the purple one" with no purple object), whose target is empty: the
robot should choose nothing. Sentences use the parser corpus's *test*
phrasings (:func:`~groundling.plugins.parsers.attributes.corpus.describe`
with ``split="test"``), so the figures are on held-out scenes and held-out
sentences at once.

Files: ``DIR/scenes/sNNNN.json`` (DESIGN.md's scene format) and
``DIR/cases.jsonl`` (``{"scene": "scenes/sNNNN.json", "text": ..., "target": [...]}``,
scene paths relative to the JSONL file). ``python -m
groundling.plugins.actuators.pickplace.evaluation.selection_corpus --out data/tabletop/selection``
writes the shipped corpus.

The module holds :func:`target_of`, :func:`cases_for` and :func:`write`.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import typing
from pathlib import Path

from groundling import atomic

__all__ = ["SCENE_SEEDS", "cases_for", "target_of", "write"]

SCENE_SEEDS = range(7000, 7100)  # apart from the attribute model's training (1000-1119) and test (5000-5039) scenes
PER_SCENE = 6
ABSENT_SHARE = 1 / 12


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


def cases_for(scene: typing.Any, rng: random.Random, n: int = PER_SCENE) -> list[dict[str, typing.Any]]:
    """``n`` (text, target) cases for one scene, each with a different target set where the scene allows."""
    from groundling.plugins.parsers.attributes.corpus import describe
    from groundling.plugins.parsers.attributes.logical_forms import Description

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
        if (key in seen and target) or (description.exclude and not target) or len(target) == len(scene.objects) and not description.exclude:
            continue  # the same set again, or a request for everything by accident
        seen.add(key)
        # one group names its objects in the number there are of them ("the red cube", "the red cubes")
        plural = None if len(description.groups) > 1 or description.exclude or not target else len(target) > 1
        out.append({"text": describe(description, rng, split="test", plural=plural), "target": target})
    return out


def write(out_dir: str | os.PathLike[str], seeds: typing.Iterable[int] = SCENE_SEEDS, per_scene: int = PER_SCENE,
          seed: int = 0) -> int:
    """Write the scenes and ``cases.jsonl`` under ``out_dir``; returns the number of cases."""
    from groundling.plugins.actuators.simarm.tabletop_scenes import generate_scene, save_scene

    root = Path(out_dir)
    (root / "scenes").mkdir(parents=True, exist_ok=True)
    rng = random.Random(seed)
    lines = []
    for s in seeds:
        scene = generate_scene(s)
        name = f"scenes/s{s:04d}.json"
        save_scene(scene, root / name)
        for case in cases_for(scene, rng, per_scene):
            lines.append(json.dumps({"scene": name, **case}))
    atomic.write_text(root / "cases.jsonl", "\n".join(lines) + "\n")
    return len(lines)


def main(argv: typing.Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="selection_corpus", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"{write(args.out, seed=args.seed)} cases written to {args.out}/cases.jsonl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
