"""The chess perception plugin: behaviours and beliefs for trees, and the ``groundling chess`` perception commands.

Behaviours (``chess.find_board``, ``chess.pieces``, ``chess.occupancy``,
``chess.moves``: :mod:`.behaviours`) write the beliefs of :mod:`.api` to the
blackboard; ``groundling_beliefs`` announces their types.

The commands (``chess perceive``, ``eval-occupancy``, ``eval-moves``,
``eval-recognition``) run their own simulated arm, set the scene up through
the world side as a scenario script would, and then perceive only from the
camera frames that come over the bus; what they need of the simulator is in
:mod:`.evaluation`, imported inside the command that runs.
"""

from __future__ import annotations

import argparse
import sys
import typing

from groundling import hookimpl


@hookimpl
def groundling_behaviours() -> dict[str, typing.Any]:
    from groundling.plugins.perception.chess.behaviours import BEHAVIOURS

    return dict(BEHAVIOURS)


@hookimpl
def groundling_beliefs() -> list[type[typing.Any]]:
    from groundling.plugins.perception.chess import api

    return [api.BoardBelief, api.PiecesBelief, api.OccupancyBelief, api.MoveBelief]


def _load_spec(name: str) -> typing.Any:
    from groundling.cli.common import BadInput
    from groundling.plugins.perception.chess.evaluation.perceive import load_spec

    try:
        return load_spec(name)
    except (OSError, ValueError) as exc:
        raise BadInput(str(exc).splitlines()[0]) from None


def _perceive(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.perception.chess.evaluation.perceive import perceive, placement

    try:
        placement(args.fen)
    except ValueError as exc:
        raise BadInput(f"--fen: not a FEN position ({exc})") from None
    report = perceive(_load_spec(args.set), args.fen, args.seed)
    print(f"{report['status']}: {report['fen']} (occupancy {report['occupancy_accuracy']}, colour {report['color_accuracy']})", file=sys.stderr)
    if args.json:
        print_json(report)
    else:
        print(report["fen"] or report["reason"])
    return 0 if report["status"] == "ok" else 1


def _eval_recognition(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import print_json
    from groundling.plugins.perception.chess.evaluation.pieces import evaluate_recognition

    spec = _load_spec(args.set)
    result = evaluate_recognition(spec, args.seed, plot=args.plot)
    print(f"{spec.name}: piece type accuracy {result['accuracy']:.4f} over {result['n']} pieces, colour {result['colour_accuracy']:.4f}", file=sys.stderr)
    if args.json:
        print_json(result)
    return 0


def _eval_occupancy(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.perception.chess.evaluation.occupancy import evaluate_occupancy
    from groundling.plugins.perception.chess.evaluation.perceive import variant_spec

    if args.positions < 1:
        raise BadInput("--positions must be at least 1")
    spec = variant_spec(args.variant) if args.variant is not None else _load_spec(args.set or "staunton")
    result = evaluate_occupancy(spec, args.positions, args.seed, hand=not args.no_hand)
    print(
        f"{result['set']}: occupancy {result['occupancy_accuracy']}, colour {result['color_accuracy']}, "
        f"{result['exact']}/{result['positions']} positions exact; hand paused {result['hand_paused']}/"
        f"{result['hand_trials']}, false updates {result['false_updates']}",
        file=sys.stderr,
    )
    if args.json:
        print_json(result)
    return 0


def _eval_moves(args: argparse.Namespace, runtime: object) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.perception.chess.evaluation.moves import evaluate_moves

    if args.games < 1 or args.max_plies < 1:
        raise BadInput("--games and --max-plies must be at least 1")
    spec = _load_spec(args.set)
    result = evaluate_moves(spec, args.games, args.seed, max_plies=args.max_plies)
    print(f"{result['set']}: {result['correct']}/{result['moves']} moves of {result['games']} games inferred", file=sys.stderr)
    if args.json:
        print_json(result)
    return 0


def _chess_group(subparsers: argparse._SubParsersAction, groups: typing.Any) -> argparse._SubParsersAction:
    """``groundling chess``: shared with the plugins that play (``groups.group``), or made here under an older core."""
    if hasattr(groups, "group"):
        return groups.group("chess", help="chess in simulation: perception, evaluations and play")
    return subparsers.add_parser("chess", help="chess perception in simulation").add_subparsers(dest="chess_command", metavar="COMMAND", required=True)


@hookimpl
def groundling_add_commands(subparsers: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    commands = _chess_group(subparsers, groups)

    p = commands.add_parser("perceive", help="set a position up in simulation and perceive it from the shoulder camera")
    p.add_argument("--set", required=True, metavar="SPEC", help="a chess-set spec file or a shipped set's name")
    p.add_argument("--fen", required=True, help="the position (FEN, or its placement field)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_perceive)

    o = commands.add_parser("eval-occupancy", help="occupancy and colour accuracy on random legal positions, and pausing under a hand")
    which = o.add_mutually_exclusive_group()
    which.add_argument("--set", metavar="SPEC", help="a chess-set spec file or a shipped set's name (default: staunton)")
    which.add_argument("--variant", type=int, metavar="SEED", help="an unseen set made from this seed (new colours, scale 0.8-1.2)")
    o.add_argument("--positions", type=int, default=50)
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--no-hand", action="store_true", help="leave out the hand-over-the-board trials")
    o.add_argument("--json", action="store_true")
    o.set_defaults(func=_eval_occupancy)

    m = commands.add_parser("eval-moves", help="replay games in simulation and infer every move from the camera")
    m.add_argument("--set", default="staunton", metavar="SPEC")
    m.add_argument("--games", type=int, default=20)
    m.add_argument("--max-plies", type=int, default=200)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=_eval_moves)

    r = commands.add_parser("eval-recognition", help="train piece recognition on one set and test it on held-out views")
    r.add_argument("--set", required=True, metavar="SPEC")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--plot", metavar="FILE", help="write the confusion matrix as a PNG")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=_eval_recognition)
