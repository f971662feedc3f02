"""Worst-case grasping trials with and without visual servoing, as Gambit's evaluation did (77.5 % with, 17.5 % without).

This is a *scenario*: like a person setting pieces down carelessly, it puts a
piece in the extreme corner of its square through the world side
(:mod:`groundling.plugins.actuators.simarm.chess_sets`), and the world's
ground truth is used for the setup and the scoring only. The robot's part --
:class:`~.servoing.VisualServo` and the pick -- sees only the palm camera and
its joint states, and is told what a robot that knows the game and its set
knows: where the board is (the true pose with a little noise, 2 mm and 0.5 deg
rms, as an estimate from the shoulder camera has), which piece it is after and
which squares around it are occupied by what, and the set's table of piece
shapes (:func:`grasp_table`: heights, grasp heights, jaw openings, radii).

**A trial** (all of it seeded: the same trials with and without servoing):

* the board at a fresh pose near the default one (shifted up to 4 cm, turned
  up to 15 deg); the target square one of the 36 whose eight neighbours are
  on the board;
* the target, a random piece type and colour, turned at random about its
  axis, set ``±(square/2 - foot radius - margin)`` off its square's centre in
  *both* axes (a random corner; ``margin`` :data:`MARGIN_M`, 1.5 mm), so its
  foot comes within 1.5 mm of two edges of its square (its centre 6.6 mm,
  king, to 13.7 mm, pawn, from the square's centre for the Staunton set);
* distractors: a random piece on each of the four squares beside it and,
  with probability one half, on each of the four diagonal ones, random
  colours (often the target's own) and types, turned at random, up to 2 mm
  off centre. A piece the physics will not let stand where it was put is
  taken away (counted in ``unstable``);
* the pick, a plain one (not the manipulator's): the grasp point is the
  square's estimated centre without servoing, and where the servo says the
  piece is with it; the gripper's yaw is the servo's for an elongated piece,
  else the first of the board-aligned, diagonal and 15-degree steps whose open
  hand clears the neighbours by 4 mm (:func:`choose_yaw`, from the occupied
  squares' centres and the table); open to the table's width, go to 8 cm
  above the grasp point, straight down to it, close, lift 10 cm along the
  gripper's axis; then set the piece back down where it was taken and let go.

**Scoring** (ground truth from the world). ``grasp_offset`` is the horizontal
distance between the piece's axis, at the grasp height, and the grasp point
when the jaws are about to close (where the pick put the jaws relative to the
piece, after anything the descent pushed); ``tilt`` is the angle between the
piece's axis and the vertical.

* **success**: the piece is lifted with the gripper: after the lift its foot
  is more than 5 cm above the board and the gripper holds it;
* **quality**, 0-4:

  - 0 *missed*: not lifted, and the piece neither moved more than 3 mm nor tilted more than 6 deg
    (also when the servo found no piece and the robot did not go down);
  - 1 *touched / knocked over*: not lifted, and the piece moved more than 3 mm or tilted more than 6 deg;
  - 2 *grasped but slipped or tilted*: lifted, but tilted more than 10 deg in the grasp, or it did not
    stand (tilt <= 6 deg, foot within 3 mm of the board) after being set back down;
  - 3 *grasped off-centre*: lifted, upright, set back standing, but ``grasp_offset`` > :data:`CENTRED_MM` (4 mm);
  - 4 *clean*: lifted, upright, ``grasp_offset`` <= 4 mm, and set back down standing.

Each trial's record also has the servo's error (its xy against the piece's
foot), how far the descent pushed the piece, and ``held_offset`` (the offset
once the jaws have closed: the jaws push a piece a few millimetres as they
close, whatever the pick did).

:func:`evaluate_servoing` runs the trials in a private simulated arm
(:class:`~groundling.plugins.actuators.simarm.session.SimSession`) unless one
is passed in; ``python -m groundling.plugins.actuators.chessplay.evaluation.servoing``
runs both conditions on the same trials in one arm and prints one JSON object.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
import typing

import chess
import numpy as np

from groundling.plugins.actuators.chessplay.servoing import VisualServo
from groundling.plugins.perception.chess.palm_views import BoardGeometry, PalmCamera
from groundling.progress import Progress
from groundling.robot.kinematics import IKError, top_down

if typing.TYPE_CHECKING:
    from groundling.plugins.actuators.simarm.chess_sets import BoardPose, ChessSetSpec
    from groundling.plugins.actuators.simarm.scene import ObjectSpec
    from groundling.plugins.actuators.simarm.world import WorldClient
    from groundling.robot.client import Arm

__all__ = [
    "CENTRED_MM",
    "GraspPlan",
    "StagingError",
    "Trial",
    "choose_yaw",
    "evaluate_servoing",
    "grasp_table",
    "hand_clearance",
    "main",
    "make_trials",
    "stage_trial",
]

CENTRED_MM = 4.0  # quality 4 needs the grasp within this of the piece's axis
MARGIN_M = 0.0015  # the target's foot comes this close to two edges of its square
LIFT_M = 0.10
APPROACH_M = 0.08  # the jaws come straight down this far onto the grasp point
FINGER_CLEARANCE_M = 0.008  # each jaw opens this far beyond the widest part it passes on the way down
_TYPES = ("king", "queen", "rook", "bishop", "knight", "pawn")


# -- the robot's table of its set ------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class GraspPlan:
    """Where to hold a piece: ``grasp_height_m`` above the board, jaws open ``open_width_m``; ``height_m`` is the piece's height.

    ``profile`` is its radius (m) in 1 mm slices from the foot up.
    """

    height_m: float
    grasp_height_m: float
    open_width_m: float
    profile: np.ndarray

    def radius_above(self, z: float) -> float:
        """How far the piece reaches from its axis anywhere above ``z`` metres (0 if it is lower)."""
        start = max(0, math.floor(z * 1000))
        return float(self.profile[start:].max()) if start < len(self.profile) else 0.0


def _profile(style: str, name: str, scale: float) -> np.ndarray:
    """The piece's radius (m) in 1 mm slices from its foot up: the farthest its surface reaches from its axis at each height."""
    from groundling.plugins.actuators.simarm import chess_meshes

    mesh = chess_meshes.piece_mesh(style, name)
    V, F = mesh.vertices * scale, mesh.faces
    g = np.linspace(0.0, 1.0, 13)
    u, w = (a.ravel() for a in np.meshgrid(g, g))
    keep = u + w <= 1.0
    u, w = u[keep], w[keep]
    points = (V[F[:, 0]][:, None] * (1 - u - w)[None, :, None] + V[F[:, 1]][:, None] * u[None, :, None] + V[F[:, 2]][:, None] * w[None, :, None]).reshape(-1, 3)
    bins = np.clip(np.floor(points[:, 2] * 1000).astype(int), 0, None)
    radius = np.zeros(bins.max() + 1)
    np.maximum.at(radius, bins, np.hypot(points[:, 0], points[:, 1]))
    return radius


def grasp_table(spec: ChessSetSpec) -> dict[str, GraspPlan]:
    """The set's piece heights and grasp plans, as a robot that knows its set has them in a table.

    Grasp at the widest part of the piece's upper half (a pawn's or bishop's
    head, a rook's battlements, a knight's head: where the jaws meet the most
    material and nothing tapers away from them); open the jaws to the widest
    part of the piece from 5 mm below that upwards, plus
    :data:`FINGER_CLEARANCE_M` each side (at most the gripper's 80 mm).
    """
    table = {}
    for name in _TYPES:
        radius = _profile(spec.pieces.style, name, spec.pieces.scale)
        half = len(radius) // 2
        grasp_mm = half + int(np.argmax(radius[half:]))
        widest = float(radius[max(0, grasp_mm - 5) :].max())
        table[name] = GraspPlan(len(radius) / 1000.0, grasp_mm / 1000.0, min(0.08, 2 * (widest + FINGER_CLEARANCE_M)), radius)
    return table


# -- trials ------------------------------------------------------------------------------------


class StagingError(RuntimeError):
    """The world would not hold a trial's set-up (the target will not stand where it was put); the trial is skipped."""


@dataclasses.dataclass(frozen=True)
class Trial:
    """One set-up: board pose, the target (square, FEN letter, offset in the board frame, turn) and the distractors."""

    index: int
    pose: tuple[float, float, float]
    square: int
    symbol: str
    offset: tuple[float, float]
    turn: float
    neighbours: tuple[tuple[int, str, tuple[float, float], float], ...]

    @property
    def piece_type(self) -> str:
        return chess.piece_name(chess.Piece.from_symbol(self.symbol).piece_type)


def make_trials(spec: ChessSetSpec, n: int, seed: int = 0) -> list[Trial]:
    """``n`` seeded worst-case trials (see the module docstring)."""
    from groundling.plugins.actuators.simarm import chess_meshes, chess_sets

    rng = np.random.default_rng(seed)
    s = spec.board.square_m
    trials = []
    for index in range(n):
        pose = chess_sets.random_pose(spec, seed * 10_007 + index, max_shift_m=0.04, max_yaw=math.radians(15))
        square = chess.square(int(rng.integers(1, 7)), int(rng.integers(1, 7)))
        name = _TYPES[int(rng.integers(len(_TYPES)))]
        white = bool(rng.integers(2))
        symbol = chess.Piece(chess.PIECE_NAMES.index(name), white).symbol()
        foot = chess_meshes.footprint_radius(spec.pieces.style, name) * spec.pieces.scale
        reach = max(0.0, 0.5 * s - foot - MARGIN_M)
        signs = rng.choice([-1.0, 1.0], size=2)
        offset = (float(signs[0] * reach), float(signs[1] * reach))
        turn = float(rng.uniform(0, 2 * math.pi))
        neighbours = []
        for df in (-1, 0, 1):
            for dr in (-1, 0, 1):
                if (df, dr) == (0, 0):
                    continue
                diagonal = df != 0 and dr != 0
                wanted = rng.uniform() < 0.5 if diagonal else True
                other_name = _TYPES[int(rng.integers(len(_TYPES)))]
                other = chess.Piece(chess.PIECE_NAMES.index(other_name), bool(rng.integers(2))).symbol()
                jitter = rng.uniform(-0.002, 0.002, 2)
                other_turn = float(rng.uniform(0, 2 * math.pi))
                if wanted:
                    target = chess.square(chess.square_file(square) + df, chess.square_rank(square) + dr)
                    neighbours.append((target, other, (float(jitter[0]), float(jitter[1])), other_turn))
        trials.append(Trial(index, (pose.x, pose.y, pose.yaw), square, symbol, offset, turn, tuple(neighbours)))
    return trials


def _tilt(orientation: typing.Sequence[float]) -> float:
    qx, qy, _, _ = orientation
    return 2 * math.asin(min(1.0, math.hypot(qx, qy)))


def _sim_sleep(arm: Arm, seconds: float, timeout: float = 30.0) -> None:
    start = arm.state().stamp
    deadline = time.monotonic() + timeout
    while arm.state().stamp - start < seconds and time.monotonic() < deadline:
        time.sleep(0.02)


def stage_trial(world: WorldClient, arm: Arm, spec: ChessSetSpec, trial: Trial, *, settle_s: float = 0.4) -> tuple[BoardPose, ObjectSpec, int]:
    """Put the trial into the world; returns the board pose, the target's spec and how many distractors would not stand (taken away).

    Raises :class:`StagingError` when the target itself will not stand where it was put.
    """
    from groundling.plugins.actuators.simarm import chess_sets

    pose = chess_sets.BoardPose(*trial.pose)
    chess_sets.spawn_set(world, spec, "8/8/8/8/8/8/8/8", pose)
    target = chess_sets.piece_spec(spec, pose, trial.square, trial.symbol, offset_board=trial.offset, turn=trial.turn)
    others = [chess_sets.piece_spec(spec, pose, sq, sym, offset_board=off, turn=turn) for sq, sym, off, turn in trial.neighbours]
    world.spawn(target, *others)
    wanted = {o.id: o for o in (target, *others)}
    removed = 0
    for _attempt in range(3):
        _sim_sleep(arm, settle_s)
        now = {o["id"]: o for o in world.list() if o["id"] in wanted}
        bad = [
            oid
            for oid, want in wanted.items()
            if oid in now and (_tilt(now[oid]["orientation"]) > math.radians(4) or math.dist(now[oid]["position"][:2], want.position[:2]) > 0.001)
        ]
        if not bad:
            return pose, target, removed
        if target.id in bad:  # put everything back, and take away the distractors that moved
            from groundling.plugins.actuators.simarm.world import WorldRequest

            world.request(WorldRequest("move", objects=[{"id": target.id, "position": target.position, "orientation": target.orientation}]))
        gone = [oid for oid in bad if oid != target.id]
        if gone:
            world.remove(*gone)
            removed += len(gone)
            for oid in gone:
                wanted.pop(oid)
    raise StagingError(f"trial {trial.index}: the {trial.piece_type} on {chess.square_name(trial.square)} will not stand where it was put")


def _noisy_geometry(spec: ChessSetSpec, pose: BoardPose, rng: np.random.Generator, noise_m: float, noise_deg: float) -> BoardGeometry:
    """The board as the robot is told it: the true pose, shifted and turned a little (an estimate's error)."""
    from groundling.plugins.actuators.simarm.chess_sets import BOARD_TOP_Z

    dx, dy = rng.normal(0.0, noise_m, 2) if noise_m > 0 else (0.0, 0.0)
    dyaw = math.radians(float(rng.normal(0.0, noise_deg))) if noise_deg > 0 else 0.0
    return BoardGeometry.from_xy_yaw(pose.x + dx, pose.y + dy, pose.yaw + dyaw, spec.board.square_m, BOARD_TOP_Z)


# -- the pick -------------------------------------------------------------------------------------


# The Panda hand around its grasp point (from its URDF collision meshes): the palm, +-104 mm along the closing axis and
# +-31.6 mm across it, from 39 mm above the grasp point up; each finger 21 mm across, 25 mm thick outwards from its
# inner face, its tip 7 mm below the grasp point.
_PALM = (0.104, 0.0316, 0.039)
_FINGER = (0.0105, 0.025, -0.007)
_YAW_ORDER_DEG = (0.0, 90.0, 45.0, 135.0, 30.0, 60.0, 120.0, 150.0, 15.0, 75.0, 105.0, 165.0)


def _box_gap(du: float, dv: float, u0: float, u1: float, half_v: float) -> float:
    """Distance from the point (du, dv) to the rectangle [u0, u1] x [-half_v, half_v]."""
    eu = max(u0 - du, 0.0, du - u1)
    ev = max(abs(dv) - half_v, 0.0)
    return math.hypot(eu, ev)


def hand_clearance(
    neighbours: typing.Sequence[tuple[np.ndarray, GraspPlan]], grasp: np.ndarray, closing_yaw: float, opening: float, grasp_height: float
) -> float:
    """The least horizontal gap (m) between the open hand at ``grasp`` (base xy) and the neighbouring pieces that reach up to it.

    ``neighbours`` are (base xy of the square, the piece's plan); the hand
    closes along ``closing_yaw``; a neighbour passes under a box it is lower
    than (2 mm margin). Infinite when nothing is in the way.
    """
    c, s = math.cos(closing_yaw), math.sin(closing_yaw)
    best = math.inf
    for xy, plan in neighbours:
        dx, dy = xy[0] - grasp[0], xy[1] - grasp[1]
        du, dv = c * dx + s * dy, -s * dx + c * dy
        palm_bottom = grasp_height + _PALM[2]
        if plan.height_m > palm_bottom - 0.002:
            best = min(best, _box_gap(du, dv, -_PALM[0], _PALM[0], _PALM[1]) - plan.radius_above(palm_bottom - 0.002))
        tip = grasp_height + _FINGER[2]
        reach = plan.radius_above(max(0.0, tip - 0.002))
        for sign in (1.0, -1.0):
            a, b = sign * opening / 2, sign * (opening / 2 + _FINGER[1])
            best = min(best, _box_gap(du, dv, min(a, b), max(a, b), _FINGER[0]) - reach)
    return best


def choose_yaw(
    neighbours: typing.Sequence[tuple[np.ndarray, GraspPlan]],
    grasp: np.ndarray,
    plan: GraspPlan,
    board_yaw: float,
    preferred: float | None = None,
    margin: float = 0.004,
) -> float:
    """The gripper yaw (``top_down(yaw)``: tool x) whose open hand clears the neighbours: ``preferred`` first if given,
    then closing along or across the files, the diagonals, and every 15 degrees; the first with ``margin`` to spare, else the roomiest."""
    candidates = [] if preferred is None else [preferred]
    candidates += [board_yaw + math.radians(d) for d in _YAW_ORDER_DEG]
    scored = []
    for yaw in candidates:
        gap = hand_clearance(neighbours, grasp, yaw + math.pi / 2, plan.open_width_m, plan.grasp_height_m)  # tool y closes
        if gap >= margin:
            return (yaw + math.pi / 2) % math.pi - math.pi / 2
        scored.append((gap, yaw))
    return (max(scored)[1] + math.pi / 2) % math.pi - math.pi / 2


def _put_back(arm: Arm, point: np.ndarray, yaw: float, plan: GraspPlan) -> None:
    """Set the held piece down where it was taken (2 mm higher: it drops the rest), let go and back away."""
    arm.start_linear(np.asarray(point) + [0.0, 0.0, 0.002], top_down(yaw)).wait()
    arm.start_gripper("width", plan.open_width_m).wait()
    arm.retreat(LIFT_M)


# -- evaluation -------------------------------------------------------------------------------------


def _piece(world: WorldClient, oid: str) -> dict:
    return next(o for o in world.list() if o["id"] == oid)


def _moved_mm(state: dict, before: dict) -> float:
    return round(1000 * math.dist(state["position"][:2], before["position"][:2]), 1)


def _offset_mm(state: dict, plan: GraspPlan, tool: np.ndarray) -> float:
    """Horizontal distance (in the tool's xy plane) from the grasp point to the piece's axis at the grasp height, mm."""
    d = _axis_point(state, plan.grasp_height_m) - tool[:3, 3]
    d -= (d @ tool[:3, 2]) * tool[:3, 2]
    return round(1000 * float(np.linalg.norm(d)), 1)


def _run_trial(
    sim: typing.Any,
    spec: ChessSetSpec,
    table: dict[str, GraspPlan],
    trial: Trial,
    servo: VisualServo | None,
    geometry_rng: np.random.Generator,
    noise_m: float,
    noise_deg: float,
) -> dict[str, typing.Any]:
    """Stage one trial, (servo,) pick, lift, score, set the piece back down; the trial's record (see the module docstring)."""
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.chess_sets import BOARD_TOP_Z

    arm, world = sim.arm, sim.world
    pose, target, removed = stage_trial(world, arm, spec, trial)
    geometry = _noisy_geometry(spec, pose, geometry_rng, noise_m, noise_deg)
    plan = table[trial.piece_type]
    nominal = geometry.square_centre(trial.square)
    truth = np.asarray(target.position)
    record: dict[str, typing.Any] = {
        "trial": trial.index,
        "piece": trial.symbol,
        "square": chess.square_name(trial.square),
        "nominal_error_mm": round(1000 * math.hypot(*(truth[:2] - nominal[:2])), 1),
        "unstable": removed,
    }
    xy, preferred = nominal[:2], None
    if servo is not None:
        started = arm.state().stamp
        servo.board = geometry
        try:
            found = servo(arm, nominal[:2], trial.piece_type)
        except RuntimeError as exc:  # the camera could not be put above the square
            record.update(quality=0, success=False, servo_lost=True, error=str(exc))
            return record
        record["servo_sim_s"] = round(arm.state().stamp - started, 2)
        record["looks"] = len(servo.last)
        if found is None:
            record.update(quality=0, success=False, servo_lost=True)
            return record
        xy, preferred = found
        record["servo_error_mm"] = round(1000 * math.hypot(*(np.asarray(xy) - truth[:2])), 1)
    present = {o["id"] for o in world.list()}
    neighbours = [
        (geometry.square_centre(sq)[:2], table[chess.piece_name(chess.Piece.from_symbol(sym).piece_type)])
        for sq, sym, _, _ in trial.neighbours
        if chess_sets.piece_id(sq, sym) in present
    ]
    board_yaw = math.atan2(geometry.T_base_board[1, 0], geometry.T_base_board[0, 0])
    yaw = choose_yaw(neighbours, np.asarray(xy), plan, board_yaw, preferred)
    record["yaw_deg"] = round(math.degrees(yaw), 1)
    grasp = np.array([xy[0], xy[1], nominal[2] + plan.grasp_height_m])
    before = _piece(world, target.id)

    if not arm.start_gripper("width", plan.open_width_m).wait():
        raise RuntimeError("the gripper did not open")
    try:
        arm.move_pose(grasp + [0.0, 0.0, APPROACH_M], top_down(yaw), timeout=30)
        record["pushed_above_mm"] = _moved_mm(_piece(world, target.id), before)
        arm.start_linear(grasp, top_down(yaw)).wait()
    except IKError as exc:
        record.update(quality=0, success=False, error=f"unreachable: {exc}")
        return record
    down = _piece(world, target.id)
    record["pushed_down_mm"] = _moved_mm(down, before)
    record["grasp_offset_mm"] = _offset_mm(down, plan, arm.pose())
    held = bool(arm.close_gripper() or arm.state().holding)
    record["held_offset_mm"] = _offset_mm(_piece(world, target.id), plan, arm.pose())
    arm.retreat(LIFT_M)
    _sim_sleep(arm, 0.2)
    up = _piece(world, target.id)
    holding = arm.state().holding
    rise = up["position"][2] - before["position"][2]
    lifted = bool(holding and up["position"][2] > BOARD_TOP_Z + 0.05)
    tilt_held = math.degrees(_tilt(up["orientation"]))
    record.update(
        success=lifted,
        held=bool(held),
        holding_lifted=bool(holding),
        rise_mm=round(1000 * rise, 1),
        width_mm=round(1000 * arm.state().gripper_width, 1),
        tilt_held_deg=round(tilt_held, 1),
    )
    if lifted:
        _put_back(arm, grasp, yaw, plan)
        _sim_sleep(arm, 0.3)
        after = _piece(world, target.id)
        standing = math.degrees(_tilt(after["orientation"])) <= 6 and abs(after["position"][2] - before["position"][2]) < 0.003
        record["standing_after"] = bool(standing)
        if tilt_held > 10 or not standing:
            quality = 2
        elif record["grasp_offset_mm"] > CENTRED_MM:
            quality = 3
        else:
            quality = 4
    else:
        arm.start_gripper("width", plan.open_width_m).wait()
        arm.retreat(0.03)
        after = _piece(world, target.id)
        moved = math.dist(after["position"][:2], before["position"][:2]) > 0.003
        knocked = math.degrees(_tilt(after["orientation"])) > 6
        quality = 1 if moved or knocked else 0
    record["quality"] = quality
    return record


def _axis_point(state: dict, height: float) -> np.ndarray:
    """The point on a piece's axis ``height`` above its foot, from its world pose."""
    qx, qy, qz, qw = state["orientation"]
    axis = np.array([2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy)])
    return np.asarray(state["position"], dtype=float) + axis * height


def evaluate_servoing(
    n_trials: int = 40,
    servo: bool = True,
    set_name: str | ChessSetSpec = "staunton",
    seed: int = 0,
    *,
    sim: typing.Any = None,
    realtime: bool = False,
    board_noise_m: float = 0.002,
    board_noise_deg: float = 0.5,
    details: bool = False,
    servo_options: typing.Mapping[str, typing.Any] | None = None,
) -> dict[str, typing.Any]:
    """Run ``n_trials`` worst-case trials (see the module docstring) with or without servoing.

    Returns ``trials``, ``successes``, ``success_rate``, ``mean_quality``,
    ``quality_counts`` (list, index = quality 0-4), and ``servo_lost``,
    ``unstable`` (distractors taken away), ``skipped`` (trials the world would
    not hold, left out of the counts), ``servo_error_mm`` (median and
    max over the trials, servoing only), ``sim_seconds_per_servo``,
    ``wall_seconds``; ``records`` (one dict per trial) with ``details``.
    Without ``sim`` a private arm is started (``realtime``: paced to the wall
    clock, as a real arm is, which makes ``sim_seconds_per_servo`` the time a
    real arm would take; otherwise the simulation runs as fast as it can and
    sim time also counts the learner's own waits).
    """
    from groundling.plugins.actuators.simarm import chess_sets

    spec = chess_sets.load_set(set_name) if isinstance(set_name, str) else set_name
    if sim is None:
        from groundling.plugins.actuators.simarm.session import SimSession

        with SimSession(seed=seed, settings={"realtime": realtime}, world_timeout=20.0) as own:
            return evaluate_servoing(
                n_trials, servo, spec, seed, sim=own, board_noise_m=board_noise_m, board_noise_deg=board_noise_deg, details=details, servo_options=servo_options
            )
    trials = make_trials(spec, n_trials, seed)
    table = grasp_table(spec)
    started = time.monotonic()
    visual = None
    if servo:
        palm = PalmCamera(sim.arm, width=320, height=240)
        options = {"height_of": lambda t: table[chess_sets.piece_type_name(t)].height_m, "default_yaw": None, **(servo_options or {})}
        visual = VisualServo(sim.arm, palm, **options)
    sim.arm.open_gripper()
    records: list[dict[str, typing.Any]] = []
    skipped: list[dict[str, typing.Any]] = []
    with Progress(len(trials), "servoing" if servo else "no servoing") as bar:
        for trial in trials:
            try:
                record = _run_trial(sim, spec, table, trial, visual, np.random.default_rng([seed, trial.index]), board_noise_m, board_noise_deg)
            except StagingError as exc:  # not a trial: the world would not hold the set-up
                skipped.append({"trial": trial.index, "reason": str(exc)})
            else:
                records.append(record)
            bar.advance(note=f"{sum(r['success'] for r in records)}/{len(records)} lifted")
    counts = [sum(r["quality"] == q for r in records) for q in range(5)]
    successes = sum(bool(r["success"]) for r in records)
    servo_times = [r["servo_sim_s"] for r in records if "servo_sim_s" in r]
    errors = [r["servo_error_mm"] for r in records if "servo_error_mm" in r]
    result: dict[str, typing.Any] = {
        "trials": len(records),
        "successes": successes,
        "success_rate": successes / len(records) if records else 0.0,
        "mean_quality": float(np.mean([r["quality"] for r in records])) if records else 0.0,
        "quality_counts": counts,
        "servo": bool(servo),
        "set": spec.name,
        "seed": seed,
        "servo_lost": sum(bool(r.get("servo_lost")) for r in records),
        "unstable": sum(r["unstable"] for r in records),
        "skipped": skipped,
        "servo_error_mm": {"median": float(np.median(errors)), "max": float(np.max(errors))} if errors else None,
        "sim_seconds_per_servo": round(float(np.mean(servo_times)), 2) if servo_times else 0.0,
        "wall_seconds": round(time.monotonic() - started, 1),
    }
    if details:
        result["records"] = records
    return result


def main(argv: typing.Sequence[str] | None = None) -> int:
    """``python -m groundling.plugins.actuators.chessplay.evaluation.servoing [--trials N] [--set SPEC] [--seed S] [--only servo|none]``.

    Both conditions on the same trials in one simulated arm; one JSON object
    (``with_servo``, ``without_servo``) as the last line of standard output.
    """
    import argparse

    parser = argparse.ArgumentParser(prog="servo_eval", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--set", default="staunton", metavar="SPEC", help="a chess-set spec file or a shipped set's name")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=["servo", "none"], help="run one condition only")
    parser.add_argument("--realtime", action="store_true", help="pace the simulation to the wall clock (sim time as a real arm's)")
    parser.add_argument("--details", action="store_true", help="include every trial's record")
    options = parser.parse_args(argv)
    from groundling.plugins.actuators.simarm import chess_sets
    from groundling.plugins.actuators.simarm.session import SimSession

    try:
        spec = chess_sets.load_set(options.set)
    except ValueError as exc:
        print(f"servo_eval: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    if options.trials < 1:
        print("servo_eval: --trials must be at least 1", file=sys.stderr)
        return 2
    out: dict[str, typing.Any] = {}
    started = time.monotonic()
    with SimSession(seed=options.seed, settings={"realtime": options.realtime}, world_timeout=20.0) as sim:
        for name, flag in (("with_servo", True), ("without_servo", False)):
            if options.only and options.only != ("servo" if flag else "none"):
                continue
            out[name] = evaluate_servoing(options.trials, flag, spec, options.seed, sim=sim, details=options.details)
    out["wall_seconds"] = round(time.monotonic() - started, 1)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
