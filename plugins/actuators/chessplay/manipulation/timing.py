"""The time law of a trajectory: when each waypoint of a path is reached, within the arm's limits.

Motions are open-loop timed trajectories (``cmd/trajectory``), so the timing
runs on the robot's clock whatever the simulation's speed. :func:`time_legs`
keeps every joint within ``speed`` and its acceleration limits, and the
grasp point within the leg's speed and a gentle Cartesian acceleration near
the pieces (``cartesian_acceleration``): the simulated arm's motors are
torque-limited, and a joint that falls behind the others bends a straight
descent sideways. The path starts and ends at rest; where one leg turns into
the next the hand slows to ``corner_speed`` (through a straight continuation
it need not), which rounds the corner by a few millimetres at most.

Speeds are worked out in waypoint intervals per second: a forward pass
accelerates, a backward pass brakes, and where the waypoints are unevenly
spread in some joint (near a singular pose) the passes repeat with lower caps
until no joint accelerates harder than it may.
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from groundling.plugins.actuators.chessplay.manipulation.paths import Leg
from groundling.plugins.actuators.chessplay.manipulation.settings import ManipulationSettings
from groundling.robot.kinematics import ArmModel

__all__ = ["time_legs"]


@dataclasses.dataclass
class _Path:
    """The legs' waypoints in one sequence, with what each interval (ending at waypoint k) may do."""

    qs: list[np.ndarray]
    dq: np.ndarray  # the largest joint change per interval (rad)
    dp: np.ndarray  # the grasp point's travel per interval (m)
    cap: np.ndarray  # the most intervals per second each may run at (speed limits)
    acc: np.ndarray  # the most intervals per second squared (acceleration limits)
    joint: np.ndarray  # the interval belongs to a joint-space leg
    fast: np.ndarray  # ... or to a leg high above the pieces


def _joint_speeds(model: ArmModel, speed: float) -> np.ndarray:
    """``speed`` for the big joints; the wrist, rated faster, in proportion (both within 95 % of the rating)."""
    rated = np.asarray(model.max_velocity, dtype=float)
    return np.minimum(speed * rated / float(rated.min()), 0.95 * rated)


def _path(model: ArmModel, st: ManipulationSettings, q0: np.ndarray, p0: np.ndarray, legs: typing.Sequence[Leg]) -> _Path:
    v_joint = _joint_speeds(model, st.speed)
    qs = [q for leg in legs for q in leg.qs]
    ps = [p for leg in legs for p in leg.ps]
    speeds = np.array([v for leg in legs for v in leg.speeds])
    joint = np.array([leg.joint_space for leg in legs for _ in leg.qs])
    fast = np.array([leg.fast for leg in legs for _ in leg.qs]) | joint
    n = len(qs)
    before = [q0, *qs[:-1]]
    dq = np.array([np.max(np.abs(q - qp)) for q, qp in zip(qs, before)])
    dq_time = np.array([np.max(np.abs(q - qp) / v_joint) for q, qp in zip(qs, before)])
    dp = np.array([np.linalg.norm(p - pp) for p, pp in zip(ps, [p0, *ps[:-1]])])
    cap = 1.0 / np.maximum.reduce([dq_time, dp / speeds, np.full(n, 1e-4)])
    # Cartesian legs accelerate gently; joint-space legs run in free space
    a_joint = np.where(fast, st.joint_leg_acceleration, st.acceleration)
    a_cart = np.where(joint, np.inf, np.where(fast, st.travel_acceleration, st.cartesian_acceleration))
    acc = 1.0 / np.maximum.reduce([dq / a_joint, dp / a_cart, np.full(n, 1e-6)])
    return _Path(qs, dq, dp, cap, acc, joint, fast)


def _node_caps(path: _Path, p0: np.ndarray, legs: typing.Sequence[Leg], corner_speed: float) -> np.ndarray:
    """The most intervals per second at each waypoint: at rest at both ends, slow at corners between legs."""
    n = len(path.qs)
    vcap = np.zeros(n + 1)
    vcap[1:n] = np.minimum(path.cap[:-1], path.cap[1:])
    boundary = np.cumsum([len(leg.qs) for leg in legs])[:-1]
    points = [p0] + [p for leg in legs for p in leg.ps]
    for k in boundary:  # node k joins interval k-1 (ending at ps[k-1]) and interval k
        before, after = points[k] - points[k - 1], points[k + 1] - points[k]
        norms = np.linalg.norm(before) * np.linalg.norm(after)
        straight = norms > 1e-12 and float(before @ after) / norms > math.cos(math.radians(10))
        if path.joint[k - 1] or path.joint[k]:
            vcap[k] = 0.0  # into or out of a joint-space leg: stop, so no lag is carried into a straight line
        elif not straight:
            vcap[k] = min(float(vcap[k]), corner_speed / max(float(path.dp[k - 1]), float(path.dp[k]), 1e-4))
    return vcap


def _interval_times(vcap: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each interval's duration, and the speeds at the waypoints: accelerate forwards, brake backwards, within the caps."""
    n = len(acc)
    v = np.zeros(n + 1)
    for i in range(n):
        v[i + 1] = min(vcap[i + 1], math.sqrt(v[i] ** 2 + 2 * acc[i]))
    for i in range(n - 1, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * acc[i]))
    mean = (v[:-1] + v[1:]) / 2
    return np.where(mean > 1e-9, 1.0 / np.maximum(mean, 1e-9), 2.0 / np.sqrt(acc)), v


def time_legs(model: ArmModel, settings: ManipulationSettings, q0: np.ndarray, p0: np.ndarray, legs: typing.Sequence[Leg]) -> tuple[np.ndarray, np.ndarray]:
    """Times (s from the start) and joints of the waypoints of ``legs``, from joints ``q0`` with the grasp point at ``p0``."""
    st = settings
    path = _path(model, st, q0, p0, legs)
    vcap = _node_caps(path, p0, legs, st.corner_speed)
    steps = np.diff(np.vstack([q0, *path.qs]), axis=0)  # (n, dof) joint change per interval
    dt = np.zeros(len(path.qs))
    for _ in range(12):
        dt, v = _interval_times(vcap, path.acc)
        # where the waypoints are unevenly spread in some joint (near a singular pose), its speed jumps from
        # one interval to the next: slow down there until no joint accelerates harder than it may
        velocity = steps / dt[:, None]
        jump = np.abs(np.diff(velocity, axis=0)) / ((dt[:-1] + dt[1:]) / 2)[:, None]
        limit = np.where(path.fast[1:, None] & path.fast[:-1, None], st.joint_leg_acceleration, st.acceleration) * 1.5
        over = np.max(jump / limit, axis=1)
        bad = np.flatnonzero(over > 1.0)
        if len(bad) == 0:
            break
        for k in bad:  # node k + 1 joins intervals k and k + 1
            vcap[k + 1] = min(vcap[k + 1], v[k + 1] / math.sqrt(over[k]))
    return np.cumsum(dt), np.array(path.qs)
