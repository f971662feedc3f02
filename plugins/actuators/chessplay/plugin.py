"""The chess-playing plugin: the game tree's behaviours and ``groundling chess selfplay`` / ``chess play``.

Behaviours (``chessplay.<key>``, see :mod:`.behaviours`) make up
``trees/chess_game.yaml``. The two commands play whole games in simulation
(:mod:`.evaluation.matches`, imported by the command that runs): ``selfplay`` has the robot play both sides, ``play
--opponent simhuman`` has it play White against a simulated person. Both
narrate through the dialogue plugins; ``--audio-dir`` also writes every
sentence as a WAV file when espeak-ng is installed, ``--speak`` says it aloud.
"""

from __future__ import annotations

import argparse
import os
import sys
import typing

from groundling import hookimpl


@hookimpl
def groundling_behaviours() -> dict[str, typing.Any]:
    from groundling.plugins.actuators.chessplay.behaviours import BEHAVIOURS

    return dict(BEHAVIOURS)


def _speech_options(args: argparse.Namespace) -> None:
    """Narration out loud or to WAV files goes through the speech plugin, which reads these at its first sentence."""
    if args.audio_dir:
        os.environ["GROUNDLING_AUDIO_DIR"] = str(args.audio_dir)
    if args.speak or args.audio_dir:
        os.environ["GROUNDLING_SPEECH"] = "1"


def _run(args: argparse.Namespace, opponent: str) -> int:
    from groundling.cli.common import BadInput, print_json
    from groundling.plugins.actuators.chessplay.evaluation.matches import MatchSettings, load_set, run_match

    try:
        settings = MatchSettings(
            set_name=args.set,
            opponent=opponent,
            games=args.games,
            max_plies=args.max_moves,
            seed=args.seed,
            engine=args.engine,
            skill=args.skill,
            servo=not args.no_servo,
            illegal_rate=getattr(args, "illegal_rate", 0.0),
            pgn_path=args.pgn,
            realtime=args.realtime,
            gripper=args.gripper,
            clearing=not args.no_clearing,
        )
        if not 0.0 <= settings.illegal_rate <= 1.0:
            raise ValueError("--illegal-rate must be between 0 and 1")
        load_set(settings.set_name)
    except (OSError, ValueError) as exc:
        raise BadInput(str(exc).splitlines()[0]) from None
    _speech_options(args)
    report = run_match(settings)
    print(
        f"{report['manipulations']} manipulations: {report['successes']} autonomous, {report['interventions']} interventions, "
        f"{report['failures']} silent failures; {report['sim_seconds_per_move']:.1f} sim s per move, "
        f"real-time factor {report['real_time_factor']:.2f}",
        file=sys.stderr,
    )
    if args.json:
        print_json(report)
    else:
        for pgn in report["pgn"]:
            print(pgn + "\n")
    finished = all(g["status"] == "success" for g in report["games"])
    return 0 if finished and report["pgn_legal"] else 1


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--games", type=int, default=1)
    p.add_argument("--max-moves", type=int, default=0, metavar="M", help="stop a game after M plies (0: play to the end)")
    p.add_argument("--set", default="staunton", metavar="SPEC", help="a chess-set spec file or a shipped set's name")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gripper", default="panda", help="what the simulated arm carries: panda (Franka's hand) or narrow (a narrow-fingered chess gripper)")
    p.add_argument("--engine", default="auto", help="auto (stockfish, gnuchess, then the built-in engine), stockfish, gnuchess, builtin, or a UCI binary")
    p.add_argument("--skill", type=int, default=5, help="engine strength 0..20")
    p.add_argument("--no-servo", action="store_true", help="grasp at the square's centre without visual servoing")
    p.add_argument("--no-clearing", action="store_true", help="ask a person when the hand has no room, instead of moving a neighbour aside first")
    p.add_argument("--pgn", metavar="FILE", help="append each game's PGN to FILE")
    p.add_argument("--audio-dir", metavar="DIR", help="also write every sentence said as a WAV file in DIR (needs espeak-ng)")
    p.add_argument("--speak", action="store_true", help="say the narration aloud (needs espeak-ng and a sound device)")
    p.add_argument(
        "--realtime", action="store_true", help="pace the simulation at wall-clock speed, so sim seconds per move include the robot's thinking at its real cost"
    )
    p.add_argument("--json", action="store_true")


@hookimpl
def groundling_add_commands(subparsers: argparse._SubParsersAction, groups: typing.Any) -> None:
    if not hasattr(groups, "group"):
        return  # an older core without shared groups: 'groundling chess' belongs to another plugin there
    commands = groups.group("chess", help="chess in simulation: perception, evaluations and play")
    s = commands.add_parser("selfplay", help="the robot plays both sides of whole games on the simulated board")
    _common(s)
    s.set_defaults(func=lambda args, runtime: _run(args, "self"))
    p = commands.add_parser("play", help="the robot plays White against an opponent")
    _common(p)
    p.add_argument("--opponent", choices=["simhuman"], default="simhuman", help="who plays Black (a simulated person)")
    p.add_argument("--illegal-rate", type=float, default=0.0, metavar="R", help="how often the simulated person makes an illegal move")
    p.set_defaults(func=lambda args, runtime: _run(args, args.opponent))
