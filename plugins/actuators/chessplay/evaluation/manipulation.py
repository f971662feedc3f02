"""Measuring pick-and-place: random transfers of chess pieces in simulation, scored against the world's ground truth.

A scenario sets a board up as a game would leave it: a random legal
position (a random game of 0-30 plies from the start, so the crowded initial
position comes up too), the spare queen, rook, bishop and knight of each
colour on their off-board slots. The robot then sees it as it would in a
game: it parks, takes one shoulder frame, locates the board, measures the
pieces' heights from depth on the known position and keeps the depth view
for choosing its grasps. Then it makes ``n`` random transfers through
:class:`~.manipulation.Manipulator`: a random piece to a random empty
square (most of them), a piece from the board to the next graveyard slot,
or a spare piece onto the board. Between transfers it parks and looks again
every one or two transfers, as it does once per move in a game.

Only this module (the harness) reads the world: to set the scene up, and to
score each transfer by where the piece really ended up. A transfer
*succeeds* when the manipulator reported success, the piece stands (tilted
less than 10 degrees) within 10 mm of the target's true centre (a captured
piece within 10 mm plus 0.45 squares of its graveyard slot: the manipulator
may put it down beside the slot where its hand fits), and no other piece was
knocked over or pushed more than 3 mm. A piece that did not end
where it should is put there by hand (the world side), as a person would, so
later transfers start from the position the robot believes in.

Holds :func:`evaluate_transfers`.
"""

from __future__ import annotations

import dataclasses
import math
import random
import time
import typing

import chess
import numpy as np

__all__ = ["evaluate_transfers"]

SETTLE_S = 0.3
TILT_LIMIT_DEG = 10.0
PUSH_LIMIT_M = 0.003
ERROR_LIMIT_M = 0.010
GRAVEYARD_FREEDOM_SQUARES = 0.45  # a captured piece may be put down this far from its slot, where the hand fits


def _tilt_deg(quaternion: typing.Sequence[float]) -> float:
    x, y, _, _ = quaternion
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def _wait_sim(sim: typing.Any, seconds: float) -> None:
    state = sim.arm.state()
    until = state.stamp + seconds
    while state.stamp < until:
        state = sim.arm.state(newer_than=time.monotonic())


def _random_position(rng: random.Random, max_plies: int = 30) -> chess.Board:
    board = chess.Board()
    for _ in range(rng.randint(0, max_plies)):
        moves = list(board.legal_moves)
        if not moves:
            break
        board.push(rng.choice(moves))
    return board


@dataclasses.dataclass
class _Where:
    kind: str  # square | graveyard | spare
    index: int  # square, slot, or spare order


def evaluate_transfers(
    set_name: str = "staunton",
    n: int = 60,
    seed: int = 0,
    *,
    sim: typing.Any = None,
    random_board_pose: bool = False,
    graveyard_share: float = 0.15,
    spare_share: float = 0.1,
    settings: typing.Any = None,
    servo: bool = False,
    progress: typing.Callable[[str], None] | None = None,
) -> dict[str, typing.Any]:
    """Make ``n`` random transfers with the set ``set_name`` and score them; a JSON-ready report.

    ``random_board_pose`` puts the board at a seeded pose within 8 cm and 25
    degrees of the default one. ``servo`` looks at each piece with the palm
    camera before grasping it (:class:`~.servoing.VisualServo`), as games do. Keys: ``success_rate`` (the strict test
    above), ``reported_ok_rate`` (what the manipulator said), ``causes``,
    ``placement_error_mm`` (median, p90, max over transfers the manipulator
    reported done onto squares and spare slots), ``graveyard_offset_mm``
    (how far from their slots captured pieces were put: up to 0.45 squares
    is allowed), ``sim_seconds_per_transfer`` and ``park_sim_seconds``
    (median, mean, max), ``knocked_over`` and ``pushed`` (other pieces),
    ``not_standing``, and the first ``failures``.
    """
    from groundling.plugins.actuators.chessplay.manipulation import (
        Manipulator,
        OffBoardSlots,
        graveyard_in_board,
        spare_in_board,
    )
    from groundling.plugins.actuators.simarm import chess_sets, scene
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.chess.board import locate, orient_by_position
    from groundling.plugins.perception.chess.heights import HeightTable, measure_heights

    if sim is None:
        with SimSession(seed=seed) as own:
            return evaluate_transfers(
                set_name,
                n,
                seed,
                sim=own,
                random_board_pose=random_board_pose,
                graveyard_share=graveyard_share,
                spare_share=spare_share,
                settings=settings,
                servo=servo,
                progress=progress,
            )
    say = progress or (lambda _text: None)
    rng = random.Random(seed)
    spec = chess_sets.load_set(set_name)
    pose = chess_sets.random_pose(spec, seed) if random_board_pose else chess_sets.BoardPose()
    s = spec.board.square_m
    position = _random_position(rng)
    spawned = chess_sets.spawn_set(sim.world, spec, position, pose)
    where: dict[str, _Where] = {}  # piece id -> where the robot believes it stands
    types: dict[str, int] = {}
    for o in spawned:
        if o.id.startswith("piece_"):
            square, letter = chess_sets.parse_piece_id(o.id)
            where[o.id] = _Where("square", chess.parse_square(square))
            types[o.id] = chess.Piece.from_symbol(letter).piece_type
    spare_types = (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT)
    spares = []
    for colour in (chess.WHITE, chess.BLACK):
        for k, piece_type in enumerate(spare_types):
            symbol = chess.Piece(piece_type, colour).symbol()
            oid = f"spare_{'w' if colour else 'b'}{symbol}"
            piece = chess_sets.piece_spec(spec, pose, 0, symbol, oid=oid)
            x, y = spare_in_board(colour, piece_type, s)
            base = pose.to_base(np.array([[x, y, 0.0]]))[0]
            spares.append(dataclasses.replace(piece, position=[float(base[0]), float(base[1]), scene.TABLE_TOP_Z]))
            where[oid] = _Where("spare", (0 if colour else 4) + k)
            types[oid] = piece_type
    sim.world.spawn(*spares)

    def true_target(w: _Where) -> np.ndarray:
        if w.kind == "square":
            return chess_sets.square_centre(spec, pose, w.index)
        if w.kind == "graveyard":
            x, y = graveyard_in_board(slots.layout_index(w.index), s)
        else:
            x, y = spare_in_board(chess.WHITE if w.index < 4 else chess.BLACK, spare_types[w.index % 4], s)
        base = pose.to_base(np.array([[x, y, 0.0]]))[0]
        return np.array([base[0], base[1], scene.TABLE_TOP_Z])

    def listing() -> dict[str, dict[str, typing.Any]]:
        return {o["id"]: o for o in sim.world.list() if o["id"].startswith(("piece_", "spare_"))}

    manipulator = Manipulator(sim.arm, HeightTable.defaults(s), settings)  # the heights are measured after the first look
    manipulator.park()
    _wait_sim(sim, SETTLE_S)
    frame = sim.arm.request_frame("shoulder")
    estimate = locate(frame)
    if estimate.found and position.board_fen() == chess.STARTING_BOARD_FEN:
        estimate = orient_by_position(frame, estimate)
    if not estimate.found:
        return {"set": set_name, "status": estimate.status, "reason": estimate.reason, "n": 0}
    manipulator.heights = measure_heights(frame, estimate, position)
    manipulator.set_board(estimate)
    if servo:
        from groundling.plugins.actuators.chessplay.servoing import VisualServo

        manipulator.servo = VisualServo(sim.arm, board=estimate, height_of=manipulator.heights.height)
    manipulator.observe(frame)
    slots = OffBoardSlots.from_frame(frame, estimate)
    slots.reorder(manipulator.reaches)
    say(f"{set_name}: board {estimate}, heights {manipulator.heights}")

    def learner_point(w: _Where) -> np.ndarray:
        if w.kind == "square":
            return estimate.square_centre(w.index)
        if w.kind == "graveyard":
            return slots.graveyard(w.index)
        return slots.spare(chess.WHITE if w.index < 4 else chess.BLACK, spare_types[w.index % 4])

    records: list[dict[str, typing.Any]] = []
    parks: list[float] = []
    graveyard_next = 0
    since_look = 0
    for i in range(n):
        on_board = [oid for oid, w in where.items() if w.kind == "square"]
        empty = [sq for sq in chess.SQUARES if all(not (w.kind == "square" and w.index == sq) for w in where.values())]
        spare_left = [oid for oid, w in where.items() if w.kind == "spare"]
        roll = rng.random()
        if roll < graveyard_share and graveyard_next < 30 and on_board:
            oid, dst = rng.choice(on_board), _Where("graveyard", graveyard_next)
            graveyard_next += 1
        elif roll < graveyard_share + spare_share and spare_left and empty:
            oid, dst = rng.choice(spare_left), _Where("square", rng.choice(empty))
        else:
            oid, dst = rng.choice(on_board), _Where("square", rng.choice(empty))
        src = where[oid]
        before = listing()
        aim = float(np.linalg.norm(np.asarray(before[oid]["position"][:2]) - learner_point(src)[:2]))
        manipulator.trace_.clear()
        outcome = manipulator.transfer(learner_point(src), learner_point(dst), types[oid])
        _wait_sim(sim, SETTLE_S)
        after = listing()
        target = true_target(dst)
        p = np.asarray(after[oid]["position"], dtype=float)
        error = float(np.linalg.norm(p[:2] - target[:2]))
        standing = _tilt_deg(after[oid]["orientation"]) < TILT_LIMIT_DEG
        knocked = [
            k for k in after if k != oid and _tilt_deg(after[k]["orientation"]) >= TILT_LIMIT_DEG and _tilt_deg(before[k]["orientation"]) < TILT_LIMIT_DEG
        ]
        pushed = [
            k
            for k in after
            if k != oid and k not in knocked and np.linalg.norm(np.asarray(after[k]["position"][:2]) - np.asarray(before[k]["position"][:2])) > PUSH_LIMIT_M
        ]
        limit = ERROR_LIMIT_M + (GRAVEYARD_FREEDOM_SQUARES * s if dst.kind == "graveyard" else 0.0)
        success = outcome.ok and standing and error < limit and not knocked and not pushed
        record = {
            "i": i,
            "piece": oid,
            "type": chess.piece_name(types[oid]),
            "from": f"{src.kind} {src.index}",
            "to": f"{dst.kind} {dst.index}",
            "ok": outcome.ok,
            "cause": outcome.cause,
            "detail": outcome.detail,
            "success": success,
            "error_mm": round(error * 1000, 1),
            "aim_mm": round(aim * 1000, 1),
            "standing": standing,
            "knocked": knocked,
            "pushed": pushed,
            "sim_seconds": round(outcome.sim_seconds, 3),
            "width_mm": round(outcome.width_m * 1000, 1),
        }
        if not success and outcome.cause == "arm":
            from groundling.robot.kinematics import forward as _fk

            hand = _fk(sim.arm.model, sim.arm.joints())
            src_true = true_target(src)
            record["near"] = {
                k: [round(float(c) * 1000) for c in np.asarray(after[k]["position"]) - src_true] + [round(_tilt_deg(after[k]["orientation"]))]
                for k in after
                if np.linalg.norm(np.asarray(after[k]["position"][:2]) - src_true[:2]) < 0.12
            }
            record["hand"] = {
                "xyz_mm": [round(float(c) * 1000) for c in hand[:3, 3] - src_true],
                "yaw_deg": round(math.degrees(math.atan2(hand[1, 0], hand[0, 0]))),
            }
        if not success:
            t_first = manipulator.trace_[0][0] if manipulator.trace_ else 0.0
            record["trace"] = [f"{t - t_first:.2f} {what}" for t, what in manipulator.trace_]
        records.append(record)
        say(
            f"{i + 1}/{n} {oid} {record['from']} -> {record['to']}: {'ok' if success else 'FAILED'} "
            f"{outcome.cause} {outcome.detail} err {record['error_mm']} mm (aim {record['aim_mm']} mm), {record['sim_seconds']} s"
            + (f", knocked {knocked}" if knocked else "")
            + (f", pushed {pushed}" if pushed else "")
        )
        # a person puts right what did not end where the robot believes it is
        believed = dict(where)
        if outcome.ok:
            believed[oid] = dst
        elif dst.kind == "graveyard":
            graveyard_next -= 1
        fixes = []
        for piece_id, w in believed.items():
            want = true_target(w)
            got = after[piece_id]
            if np.linalg.norm(np.asarray(got["position"][:2]) - want[:2]) > PUSH_LIMIT_M or _tilt_deg(got["orientation"]) >= TILT_LIMIT_DEG:
                fixes.append(piece_id)
        if fixes:
            manipulator.park()
            for piece_id in fixes:
                want = true_target(believed[piece_id])
                facing = pose.yaw + (0.0 if (piece_id.split("_")[-1].isupper() or piece_id.startswith("spare_w")) else math.pi)
                sim.world.move(piece_id, [float(want[0]), float(want[1]), float(want[2])], [0.0, 0.0, math.sin(facing / 2), math.cos(facing / 2)])
        where = believed
        since_look += 1
        if fixes or since_look >= rng.choice((1, 2)):
            t0 = sim.arm.state().stamp
            manipulator.park()
            parks.append(sim.arm.state().stamp - t0)
            _wait_sim(sim, SETTLE_S if not fixes else 1.0)
            manipulator.observe(sim.arm.request_frame("shoulder"))
            since_look = 0

    def summary(values: list[float]) -> dict[str, float]:
        if not values:
            return {"median": math.nan, "mean": math.nan, "max": math.nan}
        return {"median": round(float(np.median(values)), 3), "mean": round(float(np.mean(values)), 3), "max": round(float(np.max(values)), 3)}

    done = [r for r in records if r["ok"]]
    errors = [r["error_mm"] for r in done if not r["to"].startswith("graveyard")]
    graveyard = [r["error_mm"] for r in done if r["to"].startswith("graveyard")]
    causes: dict[str, int] = {}
    for r in records:
        if not r["success"]:
            key = r["cause"] or ("knocked" if r["knocked"] else "pushed" if r["pushed"] else "not standing" if not r["standing"] else "off target")
            causes[key] = causes.get(key, 0) + 1
    return {
        "set": set_name,
        "seed": seed,
        "n": len(records),
        "board_pose": dataclasses.asdict(pose),
        "servo": servo,
        "successes": sum(r["success"] for r in records),
        "success_rate": round(sum(r["success"] for r in records) / max(1, len(records)), 4),
        "reported_ok_rate": round(len(done) / max(1, len(records)), 4),
        "causes": causes,
        "placement_error_mm": {
            "median": round(float(np.median(errors)), 2) if errors else math.nan,
            "p90": round(float(np.percentile(errors, 90)), 2) if errors else math.nan,
            "max": round(float(np.max(errors)), 2) if errors else math.nan,
        },
        "graveyard_offset_mm": summary(graveyard),
        "sim_seconds_per_transfer": summary([r["sim_seconds"] for r in done]),
        "park_sim_seconds": summary(parks),
        "knocked_over": sum(len(r["knocked"]) for r in records),
        "pushed": sum(len(r["pushed"]) for r in records),
        "not_standing": sum(not r["standing"] for r in done),
        "heights_mm": {chess.piece_name(t): round(h * 1000, 1) for t, h in sorted(manipulator.heights.heights.items())},
        "failures": [r for r in records if not r["success"]][:12],
    }
