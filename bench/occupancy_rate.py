"""How fast chess perception runs on shoulder frames (board locator, occupancy and colours, without rendering), and how right it is.

Frames: for each set in ``--set`` (comma-separated shipped names or
``variant-<seed>`` for :func:`~groundling.plugins.actuators.simarm.chess_sets.variant`;
default ``staunton``), the set is spawned with
:func:`~groundling.plugins.actuators.simarm.chess_sets.spawn_set` in a real
``groundling arm`` subprocess (:class:`~groundling.plugins.actuators.simarm.session.SimSession`),
the arm tucked out of view, and one 640x480 shoulder frame is requested per
position: the initial position, ``--positions`` seeded random legal positions
and the initial position with the simulated hand over e4. The first set's
board lies at the default pose, the others at seeded random poses
(:func:`~groundling.plugins.actuators.simarm.chess_sets.random_pose`). Frames are
recorded once and cached as ``.npz`` (RGB, depth, intrinsics, camera pose,
FEN, set) in ``$TMPDIR/groundling-occupancy-rate/``; later runs reuse them
(``--fresh`` records again). Only the recording needs the simulator; the
timing loop reads arrays.

Per set, a :class:`ChessPerceiver` is started on the initial position (board
search, colour model fitted), then timed, over every frame of the set
``--repeats`` times, in this process:

* **update**: :meth:`ChessPerceiver.update` — the game loop's whole step: the
  board tracked from the previous pose, occupancy, hand check, colours.
  ``hz`` is one over its mean time; ``p95_ms`` its 95th percentile.
* ``locator_ms``: the tracking locate alone (``BoardLocator.locate(frame, previous)``);
  ``search_ms``: a full search without a previous pose (what the first frame,
  or a frame after the board was lost, costs); ``occupancy_ms``: occupancy and
  colours given the pose.
* **baseline**: a plain OpenCV pass over the same frames — grey conversion, a
  Gaussian blur and the three second-derivative Sobel filters at full size,
  the least any Hessian corner detector must do. ``baseline_ratio`` is
  update time over baseline time.

Accuracy on the recorded frames is reported too, per set (``per_set``) and
averaged: ``occupancy_accuracy`` (all 64 squares) and ``color_accuracy``
(occupied squares) over the initial and random positions, ``paused`` for the
hand frames, and the worst board pose error against the pose the world side
set up (``pose_error_mm`` between centres, ``yaw_error_deg``; the truth is
recorded with the frames for scoring and never shown to perception); so a
fast but wrong build shows.

Run from the repository root as ``python bench/occupancy_rate.py``. Progress
goes to stderr; the last line of stdout is one JSON object with ``hz``,
``locator_ms``, ``search_ms``, ``occupancy_ms``, ``update_ms``, ``p95_ms``,
``baseline_ms``, ``baseline_ratio``, ``frames``, ``sets``,
``occupancy_accuracy``, ``color_accuracy``, ``paused``, ``pose_error_mm``,
``yaw_error_deg``, ``per_set`` and
``targets_met`` (hz >= 30, both accuracies 1.0, every hand frame paused, the
board within 3 mm and 0.5 deg).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import random
import sys
import tempfile
import time
import typing
from pathlib import Path

import chess
import cv2
import numpy as np

from groundling.array_files import write_npz
from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.board import BoardLocator
from groundling.plugins.perception.chess.occupancy import PAUSED, ChessPerceiver, OccupancyDetector

HZ_TARGET = 30.0
POSE_TARGET_MM = 3.0
YAW_TARGET_DEG = 0.5
CACHE = Path(tempfile.gettempdir()) / "groundling-occupancy-rate"


def log(message: str) -> None:
    print(f"occupancy_rate: {message}", file=sys.stderr, flush=True)


def random_position(seed: int) -> str:
    """A legal position reached by 10-80 random moves from the start."""
    rng = random.Random(seed)
    board = chess.Board()
    for _ in range(rng.randint(10, 80)):
        moves = list(board.legal_moves)
        if not moves:
            break
        board.push(rng.choice(moves))
    return board.board_fen()


def load_spec(name: str):
    """A shipped set by name, or ``variant-<seed>`` for a seeded set nothing was tuned on."""
    from groundling.plugins.actuators.simarm import chess_sets

    if name.startswith("variant-"):
        return chess_sets.variant(int(name.split("-", 1)[1]))
    return chess_sets.load_set(name)


def record(sets: list[str], positions: int, seed: int, path: Path) -> None:
    """Spawn each position in a `groundling arm` subprocess and save one shoulder frame of it."""
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession

    arrays: dict[str, np.ndarray] = {}
    count = 0
    log(f"recording {len(sets) * (positions + 2)} frames of {', '.join(sets)} from the simulator into {path}")
    with SimSession(seed=seed) as sim:
        if not sim.arm.tuck(timeout=60):
            raise RuntimeError("the arm did not tuck out of the camera's view")
        for index, name in enumerate(sets):
            spec = load_spec(name)
            pose = chess_sets.BoardPose() if index == 0 else chess_sets.random_pose(spec, seed + index)
            fens = [chess.STARTING_BOARD_FEN] + [random_position(seed + 100 * index + k) for k in range(positions)]
            shots = [(fen, False) for fen in fens] + [(chess.STARTING_BOARD_FEN, True)]
            for fen, hand in shots:
                chess_sets.spawn_set(sim.world, spec, fen, pose)
                hand_ids = [o["id"] for o in sim.world.list() if o["id"].startswith("hand_")]
                if hand_ids:
                    sim.world.remove(*hand_ids)
                if hand:
                    sim.world.spawn(*chess_sets.hand_objects(spec, pose, "e4"))
                time.sleep(0.3)  # let the pieces settle
                frame = sim.arm.request_frame("shoulder", timeout=30)
                arrays[f"rgb_{count}"] = frame.rgb
                arrays[f"depth_{count}"] = frame.depth
                arrays[f"camera_{count}"] = np.array([frame.fx, frame.fy, frame.cx, frame.cy, *frame.pose])
                arrays[f"fen_{count}"] = np.array(fen)
                arrays[f"hand_{count}"] = np.array(hand)
                arrays[f"set_{count}"] = np.array(name)
                arrays[f"truth_{count}"] = pose.matrix()  # the world side's board pose, for scoring only
                count += 1
            log(f"recorded {name} ({spec.pieces.style} pieces, scale {spec.pieces.scale}, {spec.board.square_m * 1000:.0f} mm squares)")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_npz(path, {"count": np.array(count), **arrays}, compressed=True)  # atomic: an interrupted run leaves no half file


class Shot(typing.NamedTuple):
    frame: RGBDFrame
    fen: str
    hand: bool
    set: str
    truth: np.ndarray  # T_base_board as the world side set it up


def load(path: Path) -> list[Shot]:
    data = np.load(path, allow_pickle=False)
    out = []
    for k in range(int(data["count"])):
        rgb, depth, camera = data[f"rgb_{k}"], data[f"depth_{k}"], data[f"camera_{k}"]
        frame = RGBDFrame(float(k), "shoulder", rgb.shape[1], rgb.shape[0], *map(float, camera[:4]), [float(v) for v in camera[4:]], rgb, depth, seq=k)
        out.append(Shot(frame, str(data[f"fen_{k}"]), bool(data[f"hand_{k}"]), str(data[f"set_{k}"]), data[f"truth_{k}"]))
    return out


def pose_error(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """(centre distance in m, yaw difference in deg, tilt between the normals in deg) of an estimated board pose."""
    centre = float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))
    yaw = math.degrees(abs(math.atan2(np.cross(truth[:3, 0], estimate[:3, 0])[2], float(truth[:3, 0] @ estimate[:3, 0]))))
    tilt = math.degrees(math.acos(min(1.0, float(estimate[:3, 2] @ truth[:3, 2]))))
    return centre, yaw, tilt


def baseline_pass(frame: RGBDFrame) -> float:
    grey = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    g = cv2.GaussianBlur(grey, (0, 0), 1.5)
    total = 0.0
    for dx, dy in ((2, 0), (0, 2), (1, 1)):
        total += float(cv2.Sobel(g, cv2.CV_32F, dx, dy, ksize=3)[0, 0])
    return total


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", default="staunton", help="comma-separated shipped set names or variant-<seed> (default staunton)")
    parser.add_argument("--positions", type=int, default=4, help="random positions per set besides the initial one (default 4)")
    parser.add_argument("--repeats", type=int, default=20, help="timed passes over the frames (default 20)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--fresh", action="store_true", help="record the frames again")
    args = parser.parse_args()
    sets = [name.strip() for name in args.set.split(",") if name.strip()]

    key = hashlib.sha1(f"{sets}:{args.positions}:{args.seed}:v3".encode()).hexdigest()[:12]
    path = CACHE / f"{sets[0]}{'+' + str(len(sets) - 1) if len(sets) > 1 else ''}-{key}.npz"
    if args.fresh or not path.exists():
        record(sets, args.positions, args.seed, path)
    else:
        log(f"using cached frames {path}")
    shots = load(path)

    update_times, locate_times, search_times, occupancy_times, baseline_times = [], [], [], [], []
    per_set: dict[str, dict[str, typing.Any]] = {}
    for name in sets:
        mine = [shot for shot in shots if shot.set == name]
        frames = [shot.frame for shot in mine]
        perceiver = ChessPerceiver()
        first = perceiver.start(frames[0])
        if not first.ok:
            log(f"{name}: the initial position was not perceived: {first}")
            per_set[name] = {"occupancy_accuracy": 0.0, "color_accuracy": 0.0, "paused": False, "start": first.status}
            continue
        # accuracy, once, in recording order (the hand frame last)
        accuracies, paused = [first.compare(mine[0].fen)], False
        errors = [pose_error(first.estimate.T_base_board, mine[0].truth)]
        for shot in mine[1:]:
            state = perceiver.update(shot.frame)
            if shot.hand:
                paused = state.status == PAUSED
            else:
                accuracies.append(state.compare(shot.fen))
                errors.append(pose_error(state.estimate.T_base_board, shot.truth) if state.ok else (np.inf, np.inf, np.inf))
        worst = np.max(np.array(errors), axis=0)
        per_set[name] = {
            "occupancy_accuracy": float(np.mean([a["occupancy_accuracy"] for a in accuracies])),
            "color_accuracy": float(np.mean([a["color_accuracy"] for a in accuracies])),
            "positions": len(accuracies),
            "paused": paused,
            "pose_error_mm": round(float(worst[0]) * 1000, 2),
            "yaw_error_deg": round(float(worst[1]), 3),
            "tilt_deg": round(float(worst[2]), 3),
        }
        log(f"{name}: {per_set[name]}")
        perceiver.update(frames[0])

        locator, detector = BoardLocator(), OccupancyDetector()
        estimate = first.estimate
        for _ in range(args.repeats):
            for frame in frames:
                t0 = time.perf_counter()
                perceiver.update(frame)
                t1 = time.perf_counter()
                tracked = locator.locate(frame, estimate)
                t2 = time.perf_counter()
                occupancy = detector.measure(frame, tracked if tracked.found else estimate)
                if occupancy.ok:
                    perceiver.colours.predict(frame, occupancy)
                t3 = time.perf_counter()
                baseline_pass(frame)
                t4 = time.perf_counter()
                update_times.append(t1 - t0)
                locate_times.append(t2 - t1)
                occupancy_times.append(t3 - t2)
                baseline_times.append(t4 - t3)
            t0 = time.perf_counter()
            locator.locate(frames[0])
            search_times.append(time.perf_counter() - t0)

    if not update_times:
        print(json.dumps({"error": "no set was perceived", "per_set": per_set}))
        return 1

    def ms(values: list[float]) -> float:
        return round(1000.0 * float(np.mean(values)), 2)

    update_ms = ms(update_times)
    occupancy = float(np.mean([r["occupancy_accuracy"] for r in per_set.values()]))
    colour = float(np.mean([r["color_accuracy"] for r in per_set.values()]))
    paused = all(r["paused"] for r in per_set.values())
    pose_mm = max(r.get("pose_error_mm", np.inf) for r in per_set.values())
    yaw_deg = max(r.get("yaw_error_deg", np.inf) for r in per_set.values())
    result = {
        "hz": round(1000.0 / update_ms, 1),
        "locator_ms": ms(locate_times),
        "search_ms": ms(search_times),
        "occupancy_ms": ms(occupancy_times),
        "update_ms": update_ms,
        "p95_ms": round(1000.0 * float(np.percentile(update_times, 95)), 2),
        "baseline_ms": ms(baseline_times),
        "baseline_ratio": round(update_ms / ms(baseline_times), 2),
        "frames": len(shots),
        "sets": sets,
        "occupancy_accuracy": occupancy,
        "color_accuracy": colour,
        "paused": paused,
        "pose_error_mm": pose_mm,
        "yaw_error_deg": yaw_deg,
        "per_set": per_set,
    }
    result["targets_met"] = bool(
        result["hz"] >= HZ_TARGET and occupancy == 1.0 and colour == 1.0 and paused and pose_mm <= POSE_TARGET_MM and yaw_deg <= YAW_TARGET_DEG
    )
    log(
        f"{result['hz']} Hz per update ({update_ms} ms: locate {result['locator_ms']} ms tracking, "
        f"{result['search_ms']} ms searching; occupancy + colours {result['occupancy_ms']} ms); "
        f"plain cv2 pass {result['baseline_ms']} ms"
    )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
