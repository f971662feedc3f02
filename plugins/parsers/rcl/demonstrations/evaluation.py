"""The SAIL protocol: train on two maps' single sentences, follow the third map's sentences and paragraphs.

Single sentence: the best reading runs from the demonstration's start (its
heading unknown where the corpus writes -1) and succeeds when it ends on the
demonstration's last cell (``single_position``) facing its last heading
(``single``). Paragraph: its sentences (:func:`~groundling.plugins.actuators.navigator.sail.corpus.sentences`)
run one after another from the paragraph's start, each from where the one
before ended (a sentence with no reading leaves the robot where it is), and
succeed when the last ends on the paragraph's last cell (``paragraph``) and
heading (``paragraph_heading``).

Calibration: the top reading's probability against whether it was right
(single sentences of the test maps): the expected calibration error over ten
equal-width bins, and accuracy per confidence decile.
"""

from __future__ import annotations

import time
import typing

import numpy as np

from groundling.plugins.actuators.navigator.interpreter import execute
from groundling.plugins.actuators.navigator.robot import Robot
from groundling.plugins.actuators.navigator.sail.corpus import SailCorpus, SailExample, sentences
from groundling.plugins.actuators.navigator.sail.maps import SailMap, sail_id
from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser, Instruction, PoseSpec

__all__ = [
    "DEV_INSTRUCTORS",
    "DEV_MAPS",
    "calibration",
    "development_split",
    "fit_maps",
    "follow_paragraph",
    "instructor",
    "leave_one_map_out",
    "pose_spec",
    "score_map",
    "training_data",
]

Say = typing.Callable[[str], None]

DEV_MAPS = ("Grid", "Jelly")
DEV_INSTRUCTORS = ("KLS", "TJS")
"""The development split design choices are made on: these maps, these instructors' sentences held out (L unused)."""


def instructor(example: SailExample) -> str:
    """The instructor's initials from the corpus's file name (``Cleaned-WLH_Grid0_4_7_Dirs_1.txt``: ``WLH``)."""
    name = example.source.split("-", 1)[-1]
    return name.split("_", 1)[0]


def pose_spec(m: SailMap, pose: tuple[int, int, int]) -> PoseSpec:
    """A corpus pose as ``(node, heading or None)``."""
    x, y, h = pose
    return sail_id(x, y), None if h == -1 else m.compass(h)


def training_data(corpus: SailCorpus, maps: typing.Collection[str]) -> tuple[list[Instruction], list[list[PoseSpec]]]:
    """The single sentences of ``maps`` as instructions and demonstrated paths."""
    X, y = [], []
    for e in corpus.single:
        if e.map in maps:
            m = corpus.maps[e.map]
            X.append(Instruction(e.text, m.map, pose_spec(m, e.start)))
            y.append([pose_spec(m, p) for p in e.path])
    return X, y


def fit_maps(
    corpus: SailCorpus, maps: typing.Collection[str], params: typing.Mapping[str, typing.Any] | None = None, progress: typing.Any = None
) -> DemonstrationParser:
    """A parser trained on the single sentences of ``maps``."""
    X, y = training_data(corpus, maps)
    if not X:
        raise ValueError(f"no single sentences on maps {', '.join(sorted(maps))}")
    model = DemonstrationParser(**dict(params or {})).fit(X, y, progress=progress)
    model.info_ = {"trained_on": sorted(maps), "n_train": len(X)}
    return model


def _same(m: SailMap, ends: typing.Sequence[tuple[str, str]], want: tuple[int, int, int]) -> tuple[bool, bool]:
    """(position right, position and heading right) for every pose the robot may end in (its start heading unknown: several)."""
    if not ends:
        return False, False
    at = all(m.cell(node) == (want[0], want[1]) for node, _ in ends)
    return at, at and (want[2] == -1 or all(m.degrees(heading) == want[2] for _, heading in ends))


def follow_paragraph(model: DemonstrationParser, m: SailMap, example: SailExample) -> list[tuple[str, str]]:
    """Where the paragraph's sentences, run in turn, may leave the robot (several poses while its heading is unknown).

    Each sentence is read once, from the first pose the robot may be in, and
    its program run from every one of them (a pose it fails from is dropped,
    unless it fails from all: then the robot stays where it is).
    """
    start = pose_spec(m, example.start)
    poses: list[tuple[str, str]] | None = None  # None: the start, heading unknown or known
    for text in sentences(example.text):
        best = model.read(Instruction(text, m.map, start if poses is None else poses[0]), nbest=1)
        if not best:
            continue
        if poses is None:
            poses = list(best[0].ends or (best[0].end,))
            continue
        after = []
        for node, heading in poses:
            robot = Robot(m.map, node, heading)
            if execute(best[0].program, robot).status == "success":
                after.append((robot.node, robot.heading))
        poses = list(dict.fromkeys(after)) or poses
    if poses is None:
        node, heading = start
        return [(node, heading)] if heading is not None else [(node, h) for h in "NESW"]
    return poses


def score_map(model: DemonstrationParser, corpus: SailCorpus, name: str, say: Say | None = None) -> dict[str, typing.Any]:
    """Single-sentence and paragraph success on map ``name``, with the top probabilities for calibration."""
    m = corpus.maps[name]
    singles = [e for e in corpus.single if e.map == name]
    paragraphs = [e for e in corpus.paragraphs if e.map == name]
    pos = full = 0
    confidence: list[tuple[float, bool]] = []
    t0 = time.perf_counter()
    for i, e in enumerate(singles):
        best = model.read(Instruction(e.text, m.map, pose_spec(m, e.start)), nbest=1)
        at, right = _same(m, (best[0].ends or (best[0].end,)) if best else (), e.end)
        pos += at
        full += right
        confidence.append((best[0].probability if best else 0.0, right))
        if say and (i + 1) % 200 == 0:
            say(f"{name}: {i + 1}/{len(singles)} sentences, {full / (i + 1):.3f} right")
    p_pos = p_full = 0
    for e in paragraphs:
        at, right = _same(m, follow_paragraph(model, m, e), e.end)
        p_pos += at
        p_full += right
    seconds = time.perf_counter() - t0
    return {
        "single": full / max(1, len(singles)),
        "single_position": pos / max(1, len(singles)),
        "paragraph": p_pos / max(1, len(paragraphs)),
        "paragraph_heading": p_full / max(1, len(paragraphs)),
        "n_single": len(singles),
        "n_paragraph": len(paragraphs),
        "seconds": round(seconds, 1),
        "_confidence": confidence,
        "_counts": (full, pos, p_pos, p_full),
    }


def calibration(confidence: typing.Sequence[tuple[float, bool]], bins: int = 10) -> dict[str, typing.Any]:
    """Expected calibration error (equal-width bins) and accuracy per confidence decile (equal-count bins)."""
    if not confidence:
        return {"ece": None, "deciles": []}
    p = np.array([c for c, _ in confidence], dtype=float)
    right = np.array([r for _, r in confidence], dtype=float)
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges[1:-1]), 0, bins - 1)
    ece = sum(abs(right[which == b].mean() - p[which == b].mean()) * (which == b).mean() for b in range(bins) if (which == b).any())
    order = np.argsort(p, kind="stable")
    deciles = []
    for chunk in np.array_split(order, bins):
        if chunk.size:
            deciles.append({"confidence": round(float(p[chunk].mean()), 3), "accuracy": round(float(right[chunk].mean()), 3), "n": int(chunk.size)})
    return {"ece": round(float(ece), 4), "deciles": deciles}


def development_split(
    corpus: SailCorpus,
    params: typing.Mapping[str, typing.Any] | None = None,
    *,
    maps: typing.Sequence[str] = DEV_MAPS,
    held_out: typing.Sequence[str] = DEV_INSTRUCTORS,
    progress: typing.Any = None,
) -> dict[str, typing.Any]:
    """Train on ``maps``' sentences by all but ``held_out`` instructors, score on theirs (the JSON of ``eval sail --dev``)."""
    held = set(held_out)
    train = [e for e in corpus.single if e.map in maps and instructor(e) not in held]
    test = [e for e in corpus.single if e.map in maps and instructor(e) in held]
    paragraphs = [e for e in corpus.paragraphs if e.map in maps and instructor(e) in held]
    if not train or not test:
        raise ValueError(f"the development split needs sentences of {', '.join(maps)} by {', '.join(sorted(held))} and by others")
    X = [Instruction(e.text, corpus.maps[e.map].map, pose_spec(corpus.maps[e.map], e.start)) for e in train]
    y = [[pose_spec(corpus.maps[e.map], p) for p in e.path] for e in train]
    model = DemonstrationParser(**dict(params or {})).fit(X, y, progress=progress)
    right = at = 0
    for e in test:
        m = corpus.maps[e.map]
        best = model.read(Instruction(e.text, m.map, pose_spec(m, e.start)), nbest=1)
        a, b = _same(m, (best[0].ends or (best[0].end,)) if best else (), e.end)
        at += a
        right += b
    reached = sum(_same(corpus.maps[e.map], follow_paragraph(model, corpus.maps[e.map], e), e.end)[0] for e in paragraphs)
    return {
        "single": round(right / len(test), 4),
        "single_position": round(at / len(test), 4),
        "paragraph": round(reached / max(1, len(paragraphs)), 4),
        "n_single": len(test),
        "n_paragraph": len(paragraphs),
        "n_train": len(X),
        "maps": list(maps),
        "held_out": sorted(held),
    }


def leave_one_map_out(
    corpus: SailCorpus,
    params: typing.Mapping[str, typing.Any] | None = None,
    *,
    model: DemonstrationParser | None = None,
    say: Say | None = None,
    progress_for: typing.Callable[[str, int], typing.Any] | None = None,
) -> dict[str, typing.Any]:
    """Every fold of the protocol (or, with ``model``, the maps it was not trained on); the JSON of ``groundling eval sail``."""
    per_map: dict[str, dict[str, typing.Any]] = {}
    confidence: list[tuple[float, bool]] = []
    totals = np.zeros(4)
    n_single = n_paragraph = 0
    folds = sorted(corpus.maps)
    for name in folds:
        trained_on = [m for m in folds if m != name]
        if model is not None:
            if name in model.info_.get("trained_on", []):
                continue
            fold_model = model
        else:
            t0 = time.perf_counter()
            steps = DemonstrationParser(**dict(params or {})).fit_steps(0)
            progress = progress_for(f"train on {'+'.join(trained_on)}", steps) if progress_for else None
            fold_model = fit_maps(corpus, trained_on, params, progress)
            if say:
                say(f"fold {name}: trained on {'+'.join(trained_on)} in {time.perf_counter() - t0:.0f} s")
        result = score_map(fold_model, corpus, name, say)
        confidence += result.pop("_confidence")
        totals += np.array(result.pop("_counts"), dtype=float)
        n_single += result["n_single"]
        n_paragraph += result["n_paragraph"]
        per_map[name] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in result.items()}
        if say:
            say(f"fold {name}: single {result['single']:.3f}, paragraph {result['paragraph']:.3f}")
    if not per_map:
        raise ValueError("no map to test on: the model was trained on every map of the corpus")
    full, pos, p_pos, p_full = totals
    return {
        "single": round(full / max(1, n_single), 4),
        "paragraph": round(p_pos / max(1, n_paragraph), 4),
        "single_position": round(pos / max(1, n_single), 4),
        "paragraph_heading": round(p_full / max(1, n_paragraph), 4),
        "n_single": n_single,
        "n_paragraph": n_paragraph,
        "per_map": per_map,
        "calibration": calibration(confidence),
    }
