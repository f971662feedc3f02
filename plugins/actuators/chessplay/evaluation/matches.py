"""Whole games in simulation: what ``groundling chess selfplay`` and ``chess play`` run.

A match starts a private simulated arm (:class:`~groundling.plugins.actuators.simarm.session.SimSession`),
sets up the board, the initial position and the spare pieces through the
world side, and runs ``trees/chess_game.yaml`` on a runtime joined to that
arm. The robot's side sees only camera frames and joint states. The world
side plays two parts a real game has: the opponent (``simhuman``: a
:class:`~groundling.plugins.actuators.simarm.simhuman.SimHuman` across the
board) and a referee that, after each move the robot believes it made, looks
at the world: a board that is wrong then is a *silent* failure (the robot did
not notice), counted as such and put right so the game can go on.

In ``selfplay`` the robot plays both sides, so every move is a manipulation.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import logging
import math
import sys
import time
import typing

import chess
import chess.pgn
import numpy as np

log = logging.getLogger("groundling.chess")

__all__ = ["MatchSettings", "load_set", "pgn_is_legal", "run_match"]


@dataclasses.dataclass
class MatchSettings:
    """One or more games: the set, who the opponent is, limits, engine strength, servoing, seeds and outputs."""

    set_name: str = "staunton"
    opponent: str = "self"  # self | simhuman
    games: int = 1
    max_plies: int = 0
    seed: int = 0
    engine: str = "auto"
    skill: int = 5
    movetime_s: float = 0.1
    servo: bool = True
    illegal_rate: float = 0.0
    illegal_first: int = 0
    human_skill: int = 1
    pgn_path: str | None = None
    realtime: bool = False
    move_board: bool = True
    gripper: str = "panda"  # what the simulated arm carries (simarm's gripper setting)
    clearing: bool = True  # clearing moves when the hand has no room (GameSettings.clearing)

    def __post_init__(self) -> None:
        if self.opponent not in ("self", "simhuman"):
            raise ValueError(f"opponent must be 'self' or 'simhuman', not {self.opponent!r}")
        if self.games < 1:
            raise ValueError("games must be at least 1")
        if self.max_plies < 0:
            raise ValueError("max_plies must be >= 0 (0: play to the end)")
        from groundling.plugins.actuators.simarm.grippers import gripper_spec

        gripper_spec(self.gripper)  # a one-line ValueError naming the known grippers


def _same(value: typing.Any) -> typing.Any:
    return value


def load_set(name: str) -> typing.Any:
    """The chess set a match is played with (a spec file or a shipped set's name); ``ValueError``/``OSError`` when bad."""
    from groundling.plugins.actuators.simarm import chess_sets

    return chess_sets.load_set(name)


def pgn_is_legal(text: str) -> bool:
    """Does the PGN read back as a game whose every move is legal?"""
    game = chess.pgn.read_game(io.StringIO(text))
    if game is None or game.errors:
        return False
    board = game.board()
    for move in game.mainline_moves():
        if not board.is_legal(move):
            return False
        board.push(move)
    return True


def _spawn_spares(world: typing.Any, spec: typing.Any, pose: typing.Any) -> None:
    """The spare pieces for promotions, standing on the table where the robot's slot convention puts them.

    Set down on the table top itself, not at the playing surface's height:
    dropped the board's thickness onto the table a tall piece may fall over.
    """
    from groundling.plugins.actuators.chessplay.manipulation import spare_in_board
    from groundling.plugins.actuators.simarm import chess_sets, scene

    objects = []
    for colour in (chess.WHITE, chess.BLACK):
        for piece_type in (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT):
            x, y = spare_in_board(colour, piece_type, spec.board.square_m)
            symbol = chess.Piece(piece_type, colour).symbol()
            square = chess.square(7 if colour == chess.WHITE else 0, piece_type)  # any id not used by the set-up
            piece = chess_sets.piece_spec(spec, pose, 0, symbol, oid=f"piece_{chess.square_name(square)}_{symbol}")
            where = pose.to_base(np.array([[x, y, scene.TABLE_TOP_Z - chess_sets.BOARD_TOP_Z]]))[0]
            objects.append(dataclasses.replace(piece, position=[float(c) for c in where]))
    world.spawn(*objects)


def run_match(settings: MatchSettings, *, progress: typing.TextIO = sys.stderr) -> dict[str, typing.Any]:
    """Play ``settings.games`` games in simulation; the report has the selfplay keys (docs/chess_play.md) and the tables."""
    from groundling.config import Config
    from groundling.plugins.actuators.arm.behaviours import SHARED_KEY as ARM_KEY
    from groundling.plugins.actuators.chessplay.behaviours import GAME_KEY
    from groundling.plugins.actuators.chessplay.engines import EngineSettings
    from groundling.plugins.actuators.chessplay.game import ChessGame, GameSettings, tally
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.actuators.simarm.simhuman import HumanSettings, SimHuman, world_placement
    from groundling.resources import find_tree
    from groundling.runtime import Runtime
    from groundling.trees.loader import load_tree
    from groundling.trees.runner import TreeRunner

    spec = chess_sets.load_set(settings.set_name)
    records, pgns, seconds, reports = [], [], [], []
    illegal_made = illegal_caught = 0
    started = time.monotonic()
    sim_started = None
    with SimSession(
        seed=settings.seed, settings={"realtime": settings.realtime, "gripper": settings.gripper, "palm": {"width": 320, "height": 240}}, world_timeout=20.0
    ) as sim:
        sim_started = sim.arm.state().stamp
        for game_index in range(settings.games):
            seed = settings.seed * 1000 + game_index
            pose = chess_sets.random_pose(spec, seed) if settings.move_board and game_index > 0 else chess_sets.BoardPose()
            sim.world.reset()
            chess_sets.spawn_set(sim.world, spec, chess.STARTING_FEN, pose)
            _spawn_spares(sim.world, spec, pose)
            referee_fixes: list[str] = []

            def referee(placement: chess.BaseBoard, pose: chess_sets.BoardPose = pose, seed: int = seed, referee_fixes: list[str] = referee_fixes) -> bool:
                seen = world_placement(sim.world, spec, pose)
                if seen.board_fen() == placement.board_fen():
                    return True
                wrong = [chess.square_name(s) for s in chess.SQUARES if seen.piece_at(s) != placement.piece_at(s)]
                pieces = {
                    o["id"]: [round(v, 3) for v in o["position"] + o["orientation"]]
                    for o in sim.world.list()
                    if o["id"].startswith("piece_") and chess_sets.pieces_by_square(spec, pose, [o]).keys() & set(map(chess.parse_square, wrong))
                }
                log.info("referee: the board is wrong on %s (%s)", ", ".join(wrong), pieces)
                referee_fixes.append(seen.board_fen())
                fixer = SimHuman(sim.bus, sim.world, spec, pose, HumanSettings(hand_seconds=0.2, seed=seed))
                fixer.fix(placement.board_fen())
                return False

            with Runtime.create(Config(robot=sim.robot, bus=sim.client_config)) as runtime:
                game_settings = GameSettings(
                    robot_plays="both" if settings.opponent == "self" else "white",
                    engine=EngineSettings(name=settings.engine, skill=settings.skill, movetime_s=settings.movetime_s, seed=seed),
                    servo=settings.servo,
                    max_plies=settings.max_plies,
                    pgn_path=settings.pgn_path,
                    clearing=settings.clearing,
                    event=f"groundling {'selfplay' if settings.opponent == 'self' else 'vs simhuman'} game {game_index + 1}",
                )
                game = ChessGame(sim.arm, say=runtime.say, bus=sim.bus, settings=game_settings, referee=referee)
                runtime.shared(GAME_KEY, functools.partial(_same, game))
                runtime.lend(ARM_KEY, sim.arm)  # perception's frames come through the game's arm client; the session closes it
                # the person across the board: the opponent, and in selfplay the one who helps when asked
                # (without 'turn' events it only ever answers requests for help)
                human = SimHuman(
                    sim.bus,
                    sim.world,
                    spec,
                    pose,
                    HumanSettings(illegal_rate=settings.illegal_rate, illegal_first=settings.illegal_first, skill=settings.human_skill, seed=seed),
                ).start()
                tree_path = find_tree("chess_game")
                assert tree_path is not None, "trees/chess_game.yaml is not installed"
                tree = load_tree(tree_path, runtime.behaviours(), runtime.plugins.unavailable())
                result = TreeRunner(tree, runtime, rate_hz=20.0).run()
                human.stop()
                illegal_made += sum(kind == "illegal" for kind, _ in human.log)
                game.close()
            illegal_caught += game.illegal_caught
            records.extend(game.records)
            seconds.extend(game.move_seconds)
            pgns.append(game.pgn_text or game.pgn())
            summary = game.summary()
            reports.append(
                {
                    "game": game_index + 1,
                    "status": result.status,
                    "reason": result.reason,
                    "plies": summary["plies"],
                    "result": game.board.outcome(claim_draw=True).result() if game.board.outcome(claim_draw=True) else "*",
                    "manipulations": summary["manipulations"],
                    "referee_fixes": len(referee_fixes),
                }
            )
            print(
                f"game {game_index + 1}/{settings.games}: {result.status} after {summary['plies']} plies "
                f"({summary['manipulations']} manipulations, {summary['interventions']} interventions, "
                f"{summary['silent_failures']} silent failures)",
                file=progress,
                flush=True,
            )
        sim_elapsed = sim.arm.state().stamp - sim_started
    wall = time.monotonic() - started
    table = tally(records)
    return {
        "manipulations": table["manipulations"],
        "successes": table["successes"],
        "interventions": table["interventions"],
        "failures": table["silent_failures"],
        "interventions_by_cause": table["interventions_by_cause"],
        "failures_by_cause": table["silent_failures_by_cause"],
        "retried": table["retried"],
        "autonomous_rate": table["autonomous_rate"],
        "pgn": pgns,
        "pgn_legal": all(pgn_is_legal(p) for p in pgns),
        "sim_seconds_per_move": float(np.mean(seconds)) if seconds else math.nan,
        "real_time_factor": sim_elapsed / wall if wall > 0 else math.nan,
        "illegal_made": illegal_made,
        "illegal_caught": illegal_caught,
        "games": reports,
        "wall_seconds": round(wall, 1),
        "set": spec.name,
        "gripper": settings.gripper,
        "clearing": settings.clearing,
        "opponent": settings.opponent,
        "servo": settings.servo,
    }
