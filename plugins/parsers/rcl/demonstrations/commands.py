"""``groundling train sail``, ``groundling eval sail`` and ``groundling sail follow``: the SAIL corpus on the command line.

The corpus is read where it lies (``--data DIR``, the directory with
``map-*.xml``, ``SingleSentence.xml`` and ``Paragraph.xml``); nothing of it
is copied into the package. No model trained on it is shipped (it is
GPL-2.0): ``sail follow`` without ``--model`` trains one on the other two maps
first (about a minute, with progress).
"""

from __future__ import annotations

import argparse
import sys
import typing
from pathlib import Path

__all__ = ["add_commands"]

_MAPS = ("Grid", "Jelly", "L")


def _corpus(args: argparse.Namespace) -> typing.Any:
    from groundling.cli.common import BadInput
    from groundling.plugins.actuators.navigator.maps import MapError
    from groundling.plugins.actuators.navigator.sail.corpus import CorpusError, load_corpus

    try:
        return load_corpus(args.data)
    except (CorpusError, MapError) as exc:
        raise BadInput(str(exc)) from None


def _params(args: argparse.Namespace) -> dict[str, typing.Any]:
    return {"epochs": args.epochs, "max_pieces": args.max_pieces, "beam": args.beam, "seed": args.seed}


def _model(path: str | None) -> typing.Any:
    from groundling.cli.common import BadInput
    from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser

    if path is None:
        return None
    try:
        return DemonstrationParser.load(path)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def _bar(label: str, steps: int) -> typing.Any:
    from groundling.progress import Progress

    return Progress(steps, label)


def _train(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.parsers.rcl.demonstrations.evaluation import fit_maps

    corpus = _corpus(args)
    maps = [m.strip() for m in args.maps.split(",") if m.strip()]
    unknown = [m for m in maps if m not in corpus.maps]
    if not maps or unknown:
        raise BadInput(f"--maps names maps of the corpus ({', '.join(sorted(corpus.maps))}), not {args.maps!r}")
    params = _params(args)
    from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser

    with _bar(f"training on the single sentences of {'+'.join(maps)}", DemonstrationParser(**params).fit_steps(0)) as bar:
        try:
            model = fit_maps(corpus, maps, params, bar)
        except ValueError as exc:
            raise BadInput(str(exc)) from None
    model.save(args.out)
    print(f"saved the parser to {args.out} (trained on {model.info_['n_train']} sentences of {'+'.join(maps)})", file=sys.stderr)
    if args.json:
        print_json({"out": str(args.out), "maps": maps, "n_train": model.info_["n_train"], "params": model.get_params()})
    return 0


def _eval(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.parsers.rcl.demonstrations.evaluation import leave_one_map_out

    corpus = _corpus(args)
    if args.dev:
        from groundling.plugins.parsers.rcl.demonstrations.evaluation import development_split
        from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser

        if args.model:
            raise BadInput("--dev trains its own model; leave out --model")
        with _bar("training on the development split", DemonstrationParser(**_params(args)).fit_steps(0)) as bar:
            try:
                result = development_split(corpus, _params(args), progress=bar)
            except ValueError as exc:
                raise BadInput(str(exc)) from None
        print(" ".join(f"{k}={result[k]}" for k in ("single", "single_position", "paragraph", "n_single")), file=sys.stderr)
        if args.json:
            print_json(result)
        return 0
    model = _model(args.model)

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        result = leave_one_map_out(corpus, _params(args), model=model, say=say, progress_for=lambda label, n: _Closing(_bar(label, n)))
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    summary = {k: result[k] for k in ("single", "paragraph", "single_position", "paragraph_heading", "n_single", "n_paragraph")}
    print(" ".join(f"{k}={v}" for k, v in summary.items()), file=sys.stderr)
    if args.json:
        print_json(result)
    return 0


class _Closing:
    """A progress bar that closes itself when its last step is reached (the folds' fits are not ``with`` blocks)."""

    def __init__(self, bar: typing.Any) -> None:
        self.bar = bar.__enter__()

    def advance(self, n: int = 1, note: str = "") -> None:
        self.bar.advance(n, note)
        if self.bar.done >= self.bar.total:
            self.bar.__exit__(None, None, None)


def _pose(text: str, sail_map: typing.Any) -> tuple[str, str | None]:
    from groundling.cli.common import BadInput
    from groundling.plugins.actuators.navigator.sail.maps import sail_id

    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        x, y = int(parts[0]), int(parts[1])
        heading = int(parts[2]) if len(parts) == 3 else -1
    except ValueError:
        raise BadInput(f"--start is X,Y or X,Y,H (H one of 0, 90, 180, 270, or -1 for unknown), not {text!r}") from None
    node = sail_id(x, y)
    if node not in sail_map.map:
        raise BadInput(f"--start {x},{y} is not a node of map {sail_map.name}")
    try:
        return node, None if heading == -1 else sail_map.compass(heading)
    except ValueError as exc:
        raise BadInput(f"--start: {exc}") from None


def _follow(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.actuators.navigator.interpreter import execute
    from groundling.plugins.actuators.navigator.robot import Robot
    from groundling.plugins.parsers.rcl.demonstrations.evaluation import fit_maps
    from groundling.plugins.parsers.rcl.demonstrations.learner import DemonstrationParser, Instruction
    from groundling.plugins.parsers.rcl.language import to_text

    corpus = _corpus(args)
    if args.map not in corpus.maps:
        raise BadInput(f"--map is one of {', '.join(sorted(corpus.maps))}, not {args.map!r}")
    sail_map = corpus.maps[args.map]
    start = _pose(args.start, sail_map)
    model = _model(args.model)
    if model is None:
        others = [m for m in sorted(corpus.maps) if m != args.map]
        params = _params(args)
        with _bar(f"training on {'+'.join(others)} (no --model given)", DemonstrationParser(**params).fit_steps(0)) as bar:
            model = fit_maps(corpus, others, params, bar)
    readings = model.read(Instruction(args.say, sail_map.map, start), nbest=args.nbest)
    if not readings:
        result: dict[str, typing.Any] = {
            "status": "failure",
            "rcl": None,
            "probability": 0.0,
            "path": [],
            "end": None,
            "nbest": [],
            "reason": "no reading of the sentence runs from this start",
        }
        if args.json:
            print_json(result)
        else:
            print(result["reason"], file=sys.stderr)
        return 1
    best = readings[0]
    robot = Robot(sail_map.map, best.start[0], best.start[1])
    outcome = execute(best.program, robot)
    cells = [list(sail_map.cell(n)) for n in outcome.path]
    end = [*sail_map.cell(robot.node), sail_map.degrees(robot.heading)]
    if args.show:
        from groundling.plugins.actuators.navigator.drawing import draw

        try:
            draw(sail_map.map, list(outcome.path), Path(args.show), f"{sail_map.name}: {args.say[:60]}")
        except OSError as exc:
            raise BadInput(str(exc)) from None
    result = {
        "status": outcome.status,
        "rcl": to_text(best.program),
        "probability": round(best.probability, 4),
        "start": [*sail_map.cell(best.start[0]), sail_map.degrees(best.start[1])],
        "path": cells,
        "end": end,
        "pieces": [{"rcl": text, "words": " ".join(words)} for text, words in zip(best.pieces, best.words, strict=True)],
        "nbest": [
            {"rcl": to_text(r.program), "probability": round(r.probability, 4), "end": [*sail_map.cell(r.end[0]), sail_map.degrees(r.end[1])]} for r in readings
        ],
    }
    if args.json:
        print_json(result)
    else:
        print(f"{result['rcl']}  (p={result['probability']}): {result['path']} -> {end}")
    return 0 if outcome.status == "success" else 1


def _learner_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--epochs", type=int, default=10, help="passes over the training sentences (default: %(default)s)")
    p.add_argument("--max-pieces", type=int, default=4, help="program pieces per sentence (default: %(default)s)")
    p.add_argument("--beam", type=int, default=48, help="partial readings kept per piece (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0)


def add_commands(subparsers: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Register the three commands (called from the rcl plugin's ``groundling_add_commands``)."""
    t = groups["train"].add_parser("sail", help="learn RCL from the SAIL corpus's demonstrations (no programs given)")
    t.add_argument("--data", metavar="DIR", required=True, help="the SAIL corpus's directory")
    t.add_argument("--maps", default="Grid,Jelly", help="the maps whose single sentences it learns from (default: %(default)s)")
    t.add_argument("--out", metavar="MODEL", required=True, help="the model file to write (.npz)")
    _learner_args(t)
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=_train)

    e = groups["eval"].add_parser("sail", help="SAIL, train on two maps and test on the third, all three folds")
    e.add_argument("--data", metavar="DIR", required=True, help="the SAIL corpus's directory")
    e.add_argument("--model", metavar="MODEL", help="test this model on the maps it was not trained on (default: train one per fold)")
    e.add_argument("--dev", action="store_true", help="the development split instead: Grid and Jelly, instructors KLS and TJS held out (L unused)")
    _learner_args(e)
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=_eval)

    s = subparsers.add_parser("sail", help="follow directions in the SAIL corpus's mazes")
    sub = s.add_subparsers(dest="sail_command", required=True)
    f = sub.add_parser("follow", help="read a direction into RCL and follow it on a SAIL map")
    f.add_argument("--data", metavar="DIR", required=True, help="the SAIL corpus's directory (its maps; its sentences when training)")
    f.add_argument("--map", required=True, choices=_MAPS)
    f.add_argument("--start", required=True, metavar="X,Y,H", help="the start cell and heading (0, 90, 180, 270; -1 or left out: unknown)")
    f.add_argument("--say", required=True, metavar="TEXT")
    f.add_argument("--model", metavar="MODEL", help="a model from 'groundling train sail' (default: train on the other two maps first)")
    f.add_argument("--nbest", type=int, default=3, metavar="K")
    f.add_argument("--show", metavar="F", help="write a PNG of the map with the path taken")
    _learner_args(f)
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=_follow)
