"""The piece-recognition harness: a simulated arm, a chess set, views collected by the robot, training and held-out testing.

This is a *scenario*, not perception: like a person setting up positions in
front of the robot, it puts boards and pieces into the simulated world through
the world side (:mod:`groundling.plugins.actuators.simarm.chess_sets`, over the
bus). The learner's part -- moving the palm camera, cutting out views,
training and recognising -- is :mod:`.palm_views` and :mod:`.pieces`, which
never see the world side; the harness only tells the learner what a robot that
knows the game knows (the position it set up and the moves it played) and where
the board is (with a little noise, as an estimate from the shoulder camera has: 2 mm and 0.5 deg rms by
default, which the square detector takes out).

How the data is made (per seed, all of it reproducible):

* **Scenes.** Scene 0 is the initial position; every other scene is the
  position after a few random legal moves from it (captures included). Each
  scene puts the board at a fresh pose near the default one (shifted up to
  4 cm, turned up to 15 deg), and turns every piece at random about its
  vertical axis and sets it a few millimetres off its square's centre.
* **Views.** The arm looks at every occupied square and a sample of empty
  ones (:class:`~.palm_views.PalmCamera`), each labelled with the piece the
  game says is there.
* **Held out.** Training scenes and test scenes are different positions,
  board poses, rotations and offsets (test scenes use their own seeds).

:func:`evaluate_recognition` is what ``groundling chess eval-recognition``
runs; it starts its own private arm (:class:`~groundling.plugins.actuators.simarm.session.SimSession`)
when no arm is passed in.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
import typing

import chess
import numpy as np

from groundling.plugins.perception.chess.palm_views import BoardGeometry, PalmCamera, PalmView
from groundling.plugins.perception.chess.pieces import (
    EMPTY,
    PIECE_TYPES,
    PieceRecognizer,
    confusion_matrix,
    plot_confusion,
    type_of,
)
from groundling.progress import Progress
from groundling.robot.kinematics import IKError

if typing.TYPE_CHECKING:
    from groundling.plugins.actuators.simarm.chess_sets import BoardPose, ChessSetSpec
    from groundling.plugins.actuators.simarm.scene import ObjectSpec
    from groundling.plugins.actuators.simarm.world import WorldClient

__all__ = ["Scene", "ViewSet", "collect_views", "evaluate_recognition", "main", "make_scenes", "score", "stage_scene"]

_TEST_SEED_OFFSET = 1_000_003  # test scenes draw from seeds no training scene uses
TRAIN_SCENES = 16  # the initial position and 15 positions after random moves: about 600 views
TEST_SCENES = 6  # about 200 views of pieces


# -- scenes -------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Scene:
    """One set-up: a placement (FEN field), the seed of its board pose and piece turns/offsets, and how many moves led to it."""

    placement: str
    seed: int
    moves: int = 0


def _random_game(rng: np.random.Generator, moves: int) -> chess.Board:
    board = chess.Board()
    for _ in range(moves):
        legal = list(board.legal_moves)
        if not legal or board.is_game_over():
            break
        captures = [m for m in legal if board.is_capture(m)]
        pool = captures if captures and rng.random() < 0.3 else legal
        board.push(pool[int(rng.integers(len(pool)))])
    return board


def make_scenes(seed: int, count: int, *, initial: bool = True, min_moves: int = 4, max_moves: int = 40) -> list[Scene]:
    """``count`` scenes: the initial position first (if ``initial``), then positions after random legal moves."""
    rng = np.random.default_rng(seed)
    scenes = []
    for k in range(count):
        scene_seed = int(rng.integers(2**31))
        if k == 0 and initial:
            scenes.append(Scene(chess.STARTING_BOARD_FEN, scene_seed, 0))
            continue
        moves = int(rng.integers(min_moves, max_moves + 1))
        scenes.append(Scene(_random_game(np.random.default_rng(scene_seed), moves).board_fen(), scene_seed, moves))
    return scenes


def stage_scene(
    world: WorldClient, spec: ChessSetSpec, scene: Scene, *, default_pose: bool = False, max_offset_squares: float = 0.08, settle_s: float = 0.4
) -> tuple[BoardPose, set[int]]:
    """Put the scene into the world: the board at its pose, each piece turned at random and set a little off centre.

    Then check, as the person setting up would, that every piece still stands
    where it was put: one that the physics pushed over or away (a neighbour's
    carving touching it) is stood up again on its square's centre. Returns the
    board pose and the squares whose piece would still not stand (to be left
    out of the views).
    """
    from groundling.plugins.actuators.simarm import chess_meshes, chess_sets
    from groundling.plugins.actuators.simarm.world import WorldRequest

    rng = np.random.default_rng(scene.seed)
    pose = chess_sets.BoardPose() if default_pose else chess_sets.random_pose(spec, scene.seed, max_shift_m=0.04, max_yaw=math.radians(15))
    chess_sets.spawn_set(world, spec, scene.placement, pose)
    s = spec.board.square_m
    placed: dict[str, tuple[int, ObjectSpec, ObjectSpec]] = {}
    for index, piece in sorted(chess.BaseBoard(scene.placement).piece_map().items()):
        name = chess.piece_name(piece.piece_type)
        foot = chess_meshes.footprint_radius(spec.pieces.style, name) * spec.pieces.scale
        reach = max(0.0, min(max_offset_squares * s, 0.5 * s - foot - 0.001))
        radius, angle = reach * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        turn = float(rng.uniform(0, 2 * math.pi))
        off = chess_sets.piece_spec(spec, pose, index, piece.symbol(), offset_board=(radius * math.cos(angle), radius * math.sin(angle)), turn=turn)
        centred = chess_sets.piece_spec(spec, pose, index, piece.symbol(), turn=turn)
        placed[off.id] = (index, off, centred)
    if placed:
        world.request(WorldRequest("move", objects=[{"id": o.id, "position": o.position, "orientation": o.orientation} for _, o, _ in placed.values()]))
    fallen: set[int] = set()
    for attempt in range(3):
        time.sleep(settle_s)
        now = {o["id"]: o for o in world.list() if o["id"] in placed}
        bad = [oid for oid, (_, want, centred) in placed.items() if oid not in now or _displaced(now[oid], want if attempt == 0 else centred, 0.12 * s)]
        if not bad:
            return pose, set()
        fallen = {placed[oid][0] for oid in bad}
        world.request(
            WorldRequest(
                "move", objects=[{"id": oid, "position": placed[oid][2].position, "orientation": placed[oid][2].orientation} for oid in bad if oid in now]
            )
        )
    return pose, fallen


def _displaced(now: dict, want: ObjectSpec, tolerance_m: float) -> bool:
    """A piece has fallen (tilted over 6 deg) or slid (more than ``tolerance_m`` from where it was put)."""
    qx, qy, _, _ = now["orientation"]
    tilt = 2 * math.asin(min(1.0, math.hypot(qx, qy)))  # the angle between the piece's axis and the vertical
    slide = math.hypot(now["position"][0] - want.position[0], now["position"][1] - want.position[1])
    return tilt > math.radians(6) or slide > tolerance_m


def _noisy_geometry(spec: ChessSetSpec, pose: BoardPose, rng: np.random.Generator, noise_m: float, noise_deg: float) -> BoardGeometry:
    """The board as the learner is told it: the true pose, shifted and turned a little (an estimate's error)."""
    from groundling.plugins.actuators.simarm.chess_sets import BOARD_TOP_Z

    dx, dy = rng.normal(0.0, noise_m, 2) if noise_m > 0 else (0.0, 0.0)
    dyaw = math.radians(float(rng.normal(0.0, noise_deg))) if noise_deg > 0 else 0.0
    return BoardGeometry.from_xy_yaw(pose.x + dx, pose.y + dy, pose.yaw + dyaw, spec.board.square_m, BOARD_TOP_Z)


@dataclasses.dataclass
class ViewSet:
    """Views with their labels (FEN letter, or ``""`` for an empty square) and the scene each came from."""

    views: list[PalmView] = dataclasses.field(default_factory=list)
    labels: list[str] = dataclasses.field(default_factory=list)
    scenes: list[int] = dataclasses.field(default_factory=list)
    unreachable: int = 0
    unstable: int = 0  # pieces that would not stand where they were put, left out

    def extend(self, other: ViewSet) -> None:
        self.views += other.views
        self.labels += other.labels
        self.scenes += other.scenes
        self.unreachable += other.unreachable
        self.unstable += other.unstable


def collect_views(
    sim: typing.Any,
    spec: ChessSetSpec,
    scenes: typing.Sequence[Scene],
    *,
    empties: int = 10,
    camera: PalmCamera | None = None,
    pose_noise_m: float = 0.002,
    pose_noise_deg: float = 0.5,
    default_pose_first: bool = True,
    label: str = "views",
    offset_squares: float = 0.0,
) -> ViewSet:
    """Stage each scene and look at its occupied squares and ``empties`` of its empty ones."""
    camera = camera or PalmCamera(sim.arm, width=sim.palm_size[0], height=sim.palm_size[1], offset_squares=offset_squares)
    out = ViewSet()
    plans = []
    for k, scene in enumerate(scenes):
        board = chess.BaseBoard(scene.placement)
        occupied = sorted(board.piece_map())
        free = [s for s in chess.SQUARES if s not in board.piece_map()]
        rng = np.random.default_rng(scene.seed + 17)
        chosen = sorted(rng.choice(free, size=min(empties, len(free)), replace=False).tolist()) if free else []
        plans.append((k, scene, board, occupied + chosen))
    with Progress(sum(len(p[3]) for p in plans), label) as bar:
        for k, scene, board, squares in plans:
            pose, fallen = stage_scene(sim.world, spec, scene, default_pose=default_pose_first and k == 0)
            out.unstable += len(fallen)
            geometry = _noisy_geometry(spec, pose, np.random.default_rng(scene.seed + 29), pose_noise_m, pose_noise_deg)
            for square in _snake(squares):
                if square in fallen:
                    bar.advance()
                    continue
                try:
                    view = camera.look(geometry, square)
                except (IKError, RuntimeError):
                    out.unreachable += 1
                    bar.advance()
                    continue
                piece = board.piece_at(square)
                out.views.append(view)
                out.labels.append(piece.symbol() if piece else EMPTY)
                out.scenes.append(k)
                bar.advance()
    return out


def _snake(squares: typing.Iterable[int]) -> list[int]:
    return sorted(squares, key=lambda s: (chess.square_rank(s), chess.square_file(s) if chess.square_rank(s) % 2 == 0 else -chess.square_file(s)))


# -- evaluation ---------------------------------------------------------------------


def _load_spec(spec: typing.Any) -> ChessSetSpec:
    from groundling.plugins.actuators.simarm import chess_sets

    if isinstance(spec, chess_sets.ChessSetSpec):
        return spec
    return chess_sets.load_set(str(spec))


def score(recognizer: PieceRecognizer, test: ViewSet) -> dict[str, typing.Any]:
    """Accuracy figures of a trained recognizer on labelled views (see :func:`evaluate_recognition`)."""
    predicted = recognizer.predict(test.views)
    truth = test.labels
    pieces = [i for i, t in enumerate(truth) if t != EMPTY]
    type_correct = sum(predicted[i] != EMPTY and predicted[i].lower() == truth[i].lower() for i in pieces)
    colour_correct = sum(predicted[i] != EMPTY and predicted[i].isupper() == truth[i].isupper() for i in pieces)
    occupancy_correct = sum((p == EMPTY) == (t == EMPTY) for p, t in zip(predicted, truth))
    labels = [*PIECE_TYPES, "empty"]
    matrix = confusion_matrix([type_of(t) for t in truth], [type_of(p) for p in predicted], labels)
    return {
        "accuracy": type_correct / len(pieces) if pieces else 0.0,
        "n": len(pieces),
        "confusion": {"labels": labels, "matrix": matrix.tolist()},
        "colour_accuracy": colour_correct / len(pieces) if pieces else 0.0,
        "occupancy_accuracy": occupancy_correct / len(truth) if truth else 0.0,
        "n_empty": len(truth) - len(pieces),
        "piece_accuracy": (sum(predicted[i] == truth[i] for i in pieces) / len(pieces)) if pieces else 0.0,
    }


def evaluate_recognition(
    spec: typing.Any,
    seed: int = 0,
    *,
    sim: typing.Any = None,
    train_scenes: int = TRAIN_SCENES,
    test_scenes: int = TEST_SCENES,
    empties: int = 10,
    plot: str | os.PathLike[str] | None = None,
    model_out: str | os.PathLike[str] | None = None,
    recognizer: PieceRecognizer | None = None,
    pose_noise_m: float = 0.002,
    pose_noise_deg: float = 0.5,
) -> dict[str, typing.Any]:
    """Train piece recognition on views the robot collects of one set, and test it on held-out scenes.

    ``spec`` is a :class:`ChessSetSpec`, a spec file or a shipped set's name.
    ``sim`` is anything with ``arm`` (an :class:`Arm`), ``world`` (a
    :class:`WorldClient`) and ``palm_size``; without it a :class:`SimSession` is
    started and stopped here. Returns ``accuracy`` (piece type, over the test
    views that hold a piece; a piece taken for an empty square counts as
    wrong), ``n`` (those views), ``confusion`` (``labels``: the six types and
    ``empty``; ``matrix``: rows true, columns recognised, empty test squares
    included), ``colour_accuracy``, ``occupancy_accuracy`` and the sizes of
    the training and test sets. ``plot`` writes the confusion matrix as a PNG,
    ``model_out`` the trained model; ``pose_noise_m`` / ``pose_noise_deg`` is
    the error (rms, per scene) of the board pose the learner is given.
    """
    spec = _load_spec(spec)
    started = time.monotonic()
    if sim is None:
        from groundling.plugins.actuators.simarm.session import SimSession

        with SimSession(seed=seed, settings={"realtime": True, "palm": {"width": 480, "height": 360}}, world_timeout=20.0) as own:
            return evaluate_recognition(
                spec,
                seed,
                sim=own,
                train_scenes=train_scenes,
                test_scenes=test_scenes,
                empties=empties,
                plot=plot,
                model_out=model_out,
                recognizer=recognizer,
                pose_noise_m=pose_noise_m,
                pose_noise_deg=pose_noise_deg,
            )
    train = collect_views(
        sim,
        spec,
        make_scenes(seed, train_scenes),
        empties=empties,
        label=f"{spec.name}: training views",
        pose_noise_m=pose_noise_m,
        pose_noise_deg=pose_noise_deg,
    )
    test = collect_views(
        sim,
        spec,
        make_scenes(seed + _TEST_SEED_OFFSET, test_scenes, initial=False),
        empties=empties,
        default_pose_first=False,
        label=f"{spec.name}: test views",
        pose_noise_m=pose_noise_m,
        pose_noise_deg=pose_noise_deg,
    )
    print(f"{spec.name}: training on {len(train.views)} views", file=sys.stderr, flush=True)
    model = (recognizer or PieceRecognizer()).fit(train.views, train.labels)
    if model_out is not None:
        model.save(model_out)
    result = score(model, test)
    result.update(
        {
            "set": spec.name,
            "style": spec.pieces.style,
            "seed": seed,
            "train_views": len(train.views),
            "test_views": len(test.views),
            "unreachable": train.unreachable + test.unreachable,
            "unstable": train.unstable + test.unstable,
            "seconds": round(time.monotonic() - started, 1),
        }
    )
    if plot is not None:
        plot_confusion(
            np.asarray(result["confusion"]["matrix"]),
            result["confusion"]["labels"],
            plot,
            title=f"{spec.name}: piece type {100 * result['accuracy']:.1f}% of {result['n']}",
        )
    return result


def main(argv: typing.Sequence[str] | None = None) -> int:
    """``python -m groundling.plugins.perception.chess.evaluation.pieces --set SPEC [--seed S] [--plot FILE]``: one JSON object, last line."""
    import argparse

    parser = argparse.ArgumentParser(prog="piece_eval", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--set", required=True, metavar="SPEC", help="a chess-set spec file or a shipped set's name")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--train-scenes", type=int, default=TRAIN_SCENES)
    parser.add_argument("--test-scenes", type=int, default=TEST_SCENES)
    parser.add_argument("--pose-noise-mm", type=float, default=2.0, help="rms error of the board pose the learner is given (mm)")
    parser.add_argument("--pose-noise-deg", type=float, default=0.5, help="rms error of the board's yaw the learner is given (deg)")
    parser.add_argument("--plot", metavar="FILE", help="write the confusion matrix as a PNG")
    parser.add_argument("--model-out", metavar="FILE", help="save the trained model (.npz)")
    parser.add_argument("--json", action="store_true", help="accepted for symmetry with the CLI: the result is always JSON")
    options = parser.parse_args(argv)
    try:
        spec = _load_spec(options.set)
    except ValueError as exc:
        print(f"piece_eval: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    result = evaluate_recognition(
        spec,
        options.seed,
        train_scenes=options.train_scenes,
        test_scenes=options.test_scenes,
        plot=options.plot,
        model_out=options.model_out,
        pose_noise_m=options.pose_noise_mm / 1000.0,
        pose_noise_deg=options.pose_noise_deg,
    )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
