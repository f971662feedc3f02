"""The joint model's P(G | x, O): exact against a brute-force sum over possible worlds, and its best set."""

from __future__ import annotations

import dataclasses
import itertools
import random

import numpy as np
import pytest

from groundling.plugins.actuators.pickplace.grounding import ground, membership, set_probability
from groundling.vocabulary import COLORS, SHAPES


@dataclasses.dataclass(frozen=True)
class Group:
    literals: tuple[tuple[str, str], ...]


@dataclasses.dataclass(frozen=True)
class Description:
    groups: tuple[Group, ...]
    exclude: bool = False


def said(*groups: dict[str, str], exclude: bool = False) -> Description:
    return Description(tuple(Group(tuple(sorted(g.items()))) for g in groups), exclude)


def sure(color: str, shape: str, confidence: float = 0.9) -> dict:
    def spread(names: tuple[str, ...], value: str) -> dict[str, float]:
        rest = (1 - confidence) / (len(names) - 1)
        return {n: confidence if n == value else rest for n in names}

    return {"color": spread(COLORS, color), "shape": spread(SHAPES, shape)}


def random_beliefs(rng: random.Random, colours: tuple[str, ...], shapes: tuple[str, ...]) -> dict:
    c = np.array([rng.random() for _ in colours])
    s = np.array([rng.random() for _ in shapes])
    return {"color": dict(zip(colours, c / c.sum())), "shape": dict(zip(shapes, s / s.sum()))}


def brute_force(parses, objects, selected: set[int], colours, shapes) -> float:
    """sum_z sum_w P(z|x) P(w|O) [G = z(w)], every world written out."""
    combos = list(itertools.product(colours, shapes))
    total = 0.0
    for z, pz in parses:
        for world in itertools.product(combos, repeat=len(objects)):
            pw = 1.0
            for beliefs, (c, s) in zip(objects, world):
                pw *= beliefs["color"].get(c, 0.0) * beliefs["shape"].get(s, 0.0)
            meant = set()
            for i, (c, s) in enumerate(world):
                inside = any(all({"color": c, "shape": s}[a] == v for a, v in g.literals) for g in z.groups)
                if inside != z.exclude:
                    meant.add(i)
            total += pz * pw * (meant == selected)
    return total


def test_the_factorised_sum_equals_the_sum_over_every_world():
    rng = random.Random(4)
    colours, shapes = ("red", "green", "blue"), ("cube", "ball")  # a small world: 6 combinations per object
    objects = [random_beliefs(rng, colours, shapes) for _ in range(3)]
    parses = [
        (said({"color": "red"}), 0.6),
        (said({"color": "red", "shape": "cube"}, {"shape": "ball", "color": "blue"}), 0.3),
        (said({"color": "green"}, exclude=True), 0.1),
    ]
    for k in range(4):
        for selected in itertools.combinations(range(3), k):
            assert set_probability(parses, objects, selected) == pytest.approx(brute_force(parses, objects, set(selected), colours, shapes), abs=1e-12)


def test_the_best_set_is_the_red_cubes():
    objects = [sure("red", "cube"), sure("blue", "cube"), sure("red", "ball"), sure("red", "cube", 0.8)]
    best = ground([(said({"color": "red", "shape": "cube"}), 1.0)], objects)
    assert best.selected == (0, 3)
    assert best.probability == pytest.approx(set_probability([(said({"color": "red", "shape": "cube"}), 1.0)], objects, (0, 3)))


def test_the_best_set_maximises_over_every_subset():
    rng = random.Random(9)
    objects = [random_beliefs(rng, COLORS, SHAPES) for _ in range(5)]
    parses = [(said({"color": "red"}), 0.5), (said({"shape": "cube"}), 0.5)]
    best = ground(parses, objects)
    every = max(set_probability(parses, objects, s) for k in range(6) for s in itertools.combinations(range(5), k))
    assert best.probability == pytest.approx(every)


def test_a_union_and_all_but():
    objects = [sure("red", "cube"), sure("blue", "ball"), sure("green", "arch"), sure("green", "ball")]
    assert ground([(said({"color": "red", "shape": "cube"}, {"color": "blue", "shape": "ball"}), 1.0)], objects).selected == (0, 1)
    assert ground([(said({"color": "green"}, exclude=True), 1.0)], objects).selected == (0, 1)


def test_nothing_present_selects_nothing():
    objects = [sure("red", "cube"), sure("blue", "ball")]
    best = ground([(said({"color": "purple"}), 1.0)], objects)
    assert best.selected == () and max(best.marginals) < 0.05
    assert ground([], objects).selected == ()
    assert membership(said({"color": "mauve"}), objects).tolist() == [0.0, 0.0]  # a value no object can have


def test_an_uncertain_parse_is_outvoted_by_a_likelier_one():
    objects = [sure("red", "cube"), sure("red", "ball"), sure("blue", "ball")]
    best = ground([(said({"shape": "ball"}), 0.7), (said({"color": "red"}), 0.3)], objects)
    assert best.selected == (1, 2)


def test_many_objects_use_candidate_sets():
    objects = [sure("red" if i % 3 == 0 else "blue", "cube") for i in range(18)]
    best = ground([(said({"color": "red"}), 1.0)], objects)
    assert best.selected == tuple(range(0, 18, 3))
