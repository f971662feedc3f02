"""The tabletop perception plugin: its behaviours and beliefs, ``groundling train attributes`` and ``groundling eval attributes``.

Behaviours (:mod:`.behaviours`): ``tabletop.segment`` (a camera frame to an
:class:`~groundling.beliefs.ObjectsBelief` on the blackboard),
``tabletop.attributes`` (P(colour) and P(shape) of each object) and
``tabletop.top_view`` (one object's footprint from the palm camera above it);
their own belief type is in :mod:`.api`. The attribute classifiers learn from
generated labelled scenes rendered in simulation (:mod:`.training`, reached
only by the commands); the shipped model is ``data/models/tabletop/attributes.npz``.
"""

from __future__ import annotations

import argparse
import sys
import typing

from groundling import hookimpl


@hookimpl
def groundling_behaviours() -> dict[str, typing.Any]:
    from groundling.plugins.perception.tabletop.behaviours import BEHAVIOURS

    return dict(BEHAVIOURS)


@hookimpl
def groundling_beliefs() -> list[type]:
    from groundling.beliefs import ObjectsBelief
    from groundling.plugins.perception.tabletop.api import TopViewBelief

    return [ObjectsBelief, TopViewBelief]


def _seeds(text: str) -> range:
    """``A:B`` (B excluded) or a count ``N`` from the default start."""
    try:
        if ":" in text:
            a, b = (int(x) for x in text.split(":", 1))
        else:
            a, b = -1, int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or A:B, not {text!r}") from None
    if a == -1:
        return range(b)
    if b <= a:
        raise argparse.ArgumentTypeError(f"{text}: the range is empty")
    return range(a, b)


def _train(args: argparse.Namespace, runtime: object = None) -> int:
    from groundling.cli.common import print_json
    from groundling.plugins.perception.tabletop.training import TRAIN_SEEDS, default_model_path, train

    seeds = TRAIN_SEEDS if args.scenes is None else range(TRAIN_SEEDS.start + args.scenes.start, TRAIN_SEEDS.start + args.scenes.stop)
    model, counts = train(seeds, C=args.C)
    out = args.out or str(default_model_path())
    model.save(out)
    print(f"attribute model from {counts['matched']} objects in {counts['scenes']} scenes written to {out}", file=sys.stderr)
    if args.json:
        print_json({"out": out, **counts})
    return 0


def _eval(args: argparse.Namespace, runtime: object = None) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.perception.tabletop.training import SPLITS, evaluate, load_model

    try:
        model = load_model(args.model)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    base = SPLITS[args.split]
    seeds = base if args.scenes is None else range(base.start + args.scenes.start, base.start + args.scenes.stop)
    report = evaluate(model, seeds)
    report["split"], report["scene_seeds"] = args.split, [seeds.start, seeds.stop - 1]
    for attribute in ("color", "shape"):
        r = report[attribute]
        print(
            f"{attribute}: accuracy {r['accuracy']:.3f}, macro F1 {r['macro_f1']:.3f} over {report['n']} held-out objects ({args.split}); "
            + ", ".join(f"{v} {f:.2f}" for v, f in r["f1"].items()),
            file=sys.stderr,
        )
    if args.json:
        print_json(report)
    return 0


@hookimpl
def groundling_add_commands(subparsers: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    t = groups["train"].add_parser("attributes", help="learn the colour and shape classifiers from generated scenes")
    t.add_argument("--scenes", type=_seeds, metavar="N|A:B", help="training scenes (default: the 120 training seeds)")
    t.add_argument("--C", type=float, default=1.0, help="inverse regularisation of the logistic regressions")
    t.add_argument("--out", metavar="F", help="model file (default: the shipped model)")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=_train)

    e = groups["eval"].add_parser("attributes", help="per-attribute F1 of the classifiers on held-out generated scenes")
    e.add_argument("--model", metavar="F", help="a model from 'groundling train attributes' (default: the shipped one)")
    e.add_argument(
        "--split",
        choices=("validation", "test"),
        default="test",
        help="held-out scenes: validation (seeds 6000-6039, for design choices) or test (5000-5039, the reported figure)",
    )
    e.add_argument("--scenes", type=_seeds, metavar="N|A:B", help="a part of the split's scenes (offsets from its first seed)")
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=_eval)
