"""Forward and inverse kinematics of the Franka Emika Panda, in plain numpy.

Why numpy, on the learner's side: the learner never reads the simulator. It
plans a grasp from what it perceived and asks the arm for joint targets; if it
called pybullet's ``calculateInverseKinematics`` it would be reaching into the
world it is supposed to only observe, and the same code could not drive a real
robot, whose client has no pybullet at all -- only a model of its arm. So this
module *is* that model: the kinematic chain copied from the URDF, and solvers
that need nothing else. The simulator loads the same URDF, and the tests check
that the two agree.

Frames follow REP-103 and SI units: the base frame is the URDF root link
``panda_link0`` (x forward, y left, z up, at the robot's foot); the tool frame is
``panda_grasptarget``, the point midway between the fingertips, 0.105 m along
the hand's z axis. Its z axis points out of the hand, its y axis is the one the
fingers close along. Orientations are quaternions ``(x, y, z, w)``.

Holds :class:`ArmModel` and :data:`PANDA`; :func:`link_frames`, :func:`forward`
and :func:`jacobian`; :func:`inverse` (damped least squares with joint-limit
clamping, a null-space pull toward the seed, and seeded restarts) with
:class:`IKError`; and :func:`top_down`, the orientation of a grasp from above.

    >>> q = inverse(PANDA, [0.5, 0.0, 0.2], top_down(0.0))
    >>> np.allclose(forward(PANDA, q)[:3, 3], [0.5, 0.0, 0.2], atol=1e-4)
    True
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from groundling.robot.transforms import (
    homogeneous,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_vector,
    rpy_to_matrix,
)

__all__ = ["PANDA", "ArmModel", "IKError", "forward", "inverse", "jacobian", "link_frames", "top_down"]


class IKError(ValueError):
    """No joint configuration reaches the target; the message is one line saying why."""


def _origin(xyz: npt.ArrayLike, rpy: npt.ArrayLike) -> np.ndarray:
    """The transform of a URDF ``<origin xyz rpy>``: parent link frame -> joint frame."""
    return homogeneous(rpy_to_matrix(rpy), xyz)


def _frozen(value: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    """A read-only float copy of ``value``, so a shared model cannot be changed by a caller by accident."""
    array = np.array(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite")
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True)
class ArmModel:
    """A serial arm of revolute joints: its chain, its limits and its tool frame.

    Joint ``i`` sits at ``origins[i]`` in the frame of the link before it (the
    URDF joint ``<origin>``) and turns about ``axes[i]`` of its own frame; that
    frame is also the frame of the link after it. ``tool`` places the tool frame
    in the last link's frame (the product of the fixed joints that follow).
    Limits are SI: rad, rad/s, N·m. ``rest`` is where the null-space pull of
    :func:`inverse` draws the arm when no seed is given.
    """

    name: str
    base_link: str
    tool_link: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_effort: np.ndarray
    origins: np.ndarray
    axes: np.ndarray
    tool: np.ndarray
    rest: np.ndarray
    # I, K and K² of every axis (K its cross-product matrix): a joint turn is I + sin·K + (1 - cos)·K².
    _turn_basis: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        set_ = object.__setattr__  # the dataclass is frozen; this is construction
        set_(self, "joint_names", tuple(self.joint_names))
        for field in ("lower", "upper", "max_velocity", "max_effort", "rest"):
            set_(self, field, _frozen(getattr(self, field), (n,), field))
        set_(self, "origins", _frozen(self.origins, (n, 4, 4), "origins"))
        set_(self, "tool", _frozen(self.tool, (4, 4), "tool"))
        axes = _frozen(self.axes, (n, 3), "axes")
        norms = np.linalg.norm(axes, axis=-1, keepdims=True)
        if np.any(norms < 1e-9):
            raise ValueError("every joint axis must be a non-zero 3-vector")
        set_(self, "axes", _frozen(axes / norms, (n, 3), "axes"))
        skew = np.zeros((n, 3, 3))
        x, y, z = self.axes.T
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -z, y, -x
        skew -= np.swapaxes(skew, -1, -2)
        basis = np.stack([np.broadcast_to(np.eye(3), skew.shape), skew, skew @ skew])
        set_(self, "_turn_basis", _frozen(basis, (3, n, 3, 3), "turn basis"))
        if np.any(self.lower >= self.upper):
            raise ValueError("every lower joint limit must be below its upper limit")
        if not self.within_limits(self.rest):
            raise ValueError("the rest configuration must lie within the joint limits")

    # Arrays make the generated __eq__ ambiguous and the generated __hash__ fail.
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArmModel):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self) if f.compare)

    def __hash__(self) -> int:
        return hash((self.name, self.joint_names, self.origins.tobytes(), self.tool.tobytes()))

    def __repr__(self) -> str:
        return f"ArmModel(name={self.name!r}, dof={self.dof}, base_link={self.base_link!r}, tool_link={self.tool_link!r})"

    @property
    def dof(self) -> int:
        """The number of joints."""
        return len(self.joint_names)

    @property
    def mid_range(self) -> np.ndarray:
        """The middle of every joint's range, the configuration farthest from all limits."""
        return (self.lower + self.upper) / 2.0

    @property
    def shoulder(self) -> np.ndarray:
        """The origin of the first joint in the base frame; no joint motion moves it."""
        return self.origins[0, :3, 3].copy()

    @property
    def reach(self) -> float:
        """An upper bound (m) on the tool's distance from :attr:`shoulder`: the links' lengths laid end to end."""
        return float(np.linalg.norm(self.origins[1:, :3, 3], axis=-1).sum() + np.linalg.norm(self.tool[:3, 3]))

    def within_limits(self, q: npt.ArrayLike, tol: float = 1e-9) -> bool:
        """Whether every joint of ``q`` is within its limits (with ``tol`` rad of slack)."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def clip(self, q: npt.ArrayLike) -> np.ndarray:
        """``q`` with every joint clamped into its limits."""
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)


# -- the Panda, as pybullet_data's franka_panda/panda.urdf describes it -----------
#
# Copied from pybullet_data 3.2.7, franka_panda/panda.urdf (the file the simulator
# loads), joints panda_joint1..7. These are the URDF's limits, which are what the
# simulated arm has; a real Panda's datasheet limits are a little tighter (e.g.
# joint 4 stops at -0.0698, not 0.0). The rpy values are the file's literal digits.
_HALF_PI_URDF = 1.57079632679
_PANDA_JOINT_XYZ = np.array(
    [
        [0.0, 0.0, 0.333],  # panda_joint1: panda_link0 -> panda_link1
        [0.0, 0.0, 0.0],  # panda_joint2
        [0.0, -0.316, 0.0],  # panda_joint3
        [0.0825, 0.0, 0.0],  # panda_joint4
        [-0.0825, 0.384, 0.0],  # panda_joint5
        [0.0, 0.0, 0.0],  # panda_joint6
        [0.088, 0.0, 0.0],  # panda_joint7: panda_link6 -> panda_link7
    ]
)
_PANDA_JOINT_RPY = np.array(
    [
        [0.0, 0.0, 0.0],
        [-_HALF_PI_URDF, 0.0, 0.0],
        [_HALF_PI_URDF, 0.0, 0.0],
        [_HALF_PI_URDF, 0.0, 0.0],
        [-_HALF_PI_URDF, 0.0, 0.0],
        [_HALF_PI_URDF, 0.0, 0.0],
        [_HALF_PI_URDF, 0.0, 0.0],
    ]
)
_PANDA_JOINT_AXES = np.tile([0.0, 0.0, 1.0], (7, 1))  # every <axis xyz="0 0 1">
_PANDA_LOWER = np.array([-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671])
_PANDA_UPPER = np.array([2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671])
_PANDA_VELOCITY = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
_PANDA_EFFORT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
# The fixed joints after panda_link7: panda_joint8 (xyz 0 0 0.107, to the flange
# panda_link8), panda_hand_joint (rpy 0 0 -0.785398163397, to panda_hand) and
# panda_grasptarget_hand (xyz 0 0 0.105, to panda_grasptarget between the fingertips).
_PANDA_TOOL = _origin([0.0, 0.0, 0.107], [0.0, 0.0, 0.0]) @ _origin([0.0, 0.0, 0.0], [0.0, 0.0, -0.785398163397]) @ _origin([0.0, 0.0, 0.105], [0.0, 0.0, 0.0])
# Franka's "ready" pose: elbow up, hand pointing straight down, fingers across y.
_PANDA_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

PANDA = ArmModel(
    name="panda",
    base_link="panda_link0",
    tool_link="panda_grasptarget",
    joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
    lower=_PANDA_LOWER,
    upper=_PANDA_UPPER,
    max_velocity=_PANDA_VELOCITY,
    max_effort=_PANDA_EFFORT,
    origins=_origin(_PANDA_JOINT_XYZ, _PANDA_JOINT_RPY),
    axes=_PANDA_JOINT_AXES,
    tool=_PANDA_TOOL,
    rest=_PANDA_READY,
)


# -- forward kinematics ------------------------------------------------------------


def _joints(model: ArmModel, q: npt.ArrayLike) -> np.ndarray:
    """``q`` as a float array of shape ``(..., dof)``, or a ``ValueError`` that says what is wrong."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (model.dof,):
        raise ValueError(f"{model.name} has {model.dof} joints; got q of shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("joint positions must be finite")
    return q


def _frames(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """:func:`link_frames` without the argument checks, for the solver's inner loop."""
    eye, skew, skew2 = model._turn_basis
    turn = eye + np.sin(q)[..., None, None] * skew + (1.0 - np.cos(q))[..., None, None] * skew2
    local = np.empty((*q.shape, 4, 4))
    local[..., :3, :3] = model.origins[:, :3, :3] @ turn  # a joint turns its frame about its own origin
    local[..., :3, 3] = model.origins[:, :3, 3]
    local[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
    frames = local  # the running product overwrites each local transform once it is used
    for i in range(1, model.dof):  # a serial chain is a product in order; only the batch vectorises
        frames[..., i, :, :] = frames[..., i - 1, :, :] @ local[..., i, :, :]
    return frames


def link_frames(model: ArmModel, q: npt.ArrayLike) -> np.ndarray:
    """The frames of every joint (= the link after it) in the base frame, shape ``(..., dof, 4, 4)``.

    ``q`` (rad) has shape ``(..., dof)``; a batch of configurations is one call.
    """
    return _frames(model, _joints(model, q))


def forward(model: ArmModel, q: npt.ArrayLike) -> np.ndarray:
    """The 4x4 pose of the tool frame in the base frame at joint positions ``q`` (rad), shape ``(..., 4, 4)``."""
    return link_frames(model, q)[..., -1, :, :] @ model.tool


def _jacobian_from_frames(model: ArmModel, frames: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """The geometric Jacobian from already computed joint frames and tool pose."""
    J = np.empty((*frames.shape[:-3], 6, model.dof))
    axes = (frames[..., :3, :3] @ model.axes[:, :, None])[..., 0]  # (..., dof, 3): joint axes in the base frame
    lever = tool[..., None, :3, 3] - frames[..., :3, 3]  # from each joint to the tool point
    for row, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):  # linear velocity = axis × lever
        J[..., row, :] = axes[..., a] * lever[..., b] - axes[..., b] * lever[..., a]
    J[..., 3:, :] = np.swapaxes(axes, -1, -2)
    return J


def jacobian(model: ArmModel, q: npt.ArrayLike) -> np.ndarray:
    """The geometric Jacobian of the tool frame, shape ``(..., 6, dof)``, in the base frame.

    Rows 0-2 map joint rates (rad/s) to the tool point's linear velocity (m/s),
    rows 3-5 to its angular velocity (rad/s), both expressed in the base frame.
    """
    frames = link_frames(model, q)
    return _jacobian_from_frames(model, frames, frames[..., -1, :, :] @ model.tool)


# -- inverse kinematics ------------------------------------------------------------


def top_down(yaw: float) -> np.ndarray:
    """The tool orientation ``(x, y, z, w)`` of a grasp from straight above, turned by ``yaw`` (rad) about vertical.

    The tool's z axis points down (-z of the base) and its x axis points along
    ``(cos yaw, sin yaw, 0)``; the fingers close along the tool's y axis, i.e.
    across that heading. ``top_down(0)`` is the Panda's ready-pose orientation.
    A parallel gripper grasps the same at ``yaw`` and ``yaw + pi``.
    """
    # Rz(yaw) @ Rx(pi) as a quaternion: (cos(yaw/2), sin(yaw/2), 0, 0).
    return np.array([np.cos(yaw / 2.0), np.sin(yaw / 2.0), 0.0, 0.0])


# Solver settings, tuned on random reachable poses of the Panda (median 14 iterations for a 6-D target).
_DAMPING = 0.1  # the task damping is this times the squared error (plus _DAMPING_FLOOR)
_DAMPING_FLOOR = 1e-6
_NULL_GAIN = 0.1  # the share of the distance to the preferred configuration one step closes
_MAX_STEP = 0.5  # rad per joint per iteration, so a linearisation is never trusted far
_STALL_ITERATIONS = 15  # a descent that has not cut its error by 0.1 % in this many steps gives up


@dataclasses.dataclass(frozen=True)
class _Descent:
    """A batch of descents: for each, the converged or else the best configuration, and its errors."""

    q: np.ndarray  # (B, dof)
    position_error: np.ndarray  # (B,) m
    orientation_error: np.ndarray  # (B,) rad
    converged: np.ndarray  # (B,) bool


def _task(model: ArmModel, position: np.ndarray, rotation: np.ndarray | None, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For a batch ``q``: the task error (position, then rotation vector), its two norms, and its Jacobian."""
    frames = _frames(model, q)
    tool = frames[..., -1, :, :] @ model.tool
    J = _jacobian_from_frames(model, frames, tool)
    e_p = position - tool[..., :3, 3]
    if rotation is None:
        return e_p, np.linalg.norm(e_p, axis=-1), np.zeros(len(q)), J[..., :3, :]
    e_w = rotation_vector(rotation @ np.swapaxes(tool[..., :3, :3], -1, -2))
    e = np.concatenate([e_p, e_w], axis=-1)
    return e, np.linalg.norm(e_p, axis=-1), np.linalg.norm(e_w, axis=-1), J


def _step(J: np.ndarray, e: np.ndarray, free: np.ndarray, pull: np.ndarray) -> np.ndarray:
    """One damped least-squares step toward ``e`` moving only the ``free`` joints, plus ``pull`` in the null space.

    The task damping scales with the squared error (Sugihara's rule for
    Levenberg-Marquardt): far from the target it keeps steps short and stable
    near singularities; close to it, it vanishes and the step is Gauss-Newton's.
    The null-space projector gets its own, tiny damping: were it damped like the
    task, the pull would leak into the task and hold the error above tolerance.
    """
    J = J * free[..., None, :]
    Jt = np.swapaxes(J, -1, -2)
    JJt = J @ Jt
    eye = np.eye(e.shape[-1])
    damping = _DAMPING * np.einsum("...i,...i->...", e, e) + _DAMPING_FLOOR
    dq = (Jt @ np.linalg.solve(JJt + damping[..., None, None] * eye, e[..., None]))[..., 0]
    pull = free * pull
    return dq + pull - (Jt @ np.linalg.solve(JJt + 1e-9 * eye, J @ pull[..., None]))[..., 0]


def _descend(
    model: ArmModel,
    position: np.ndarray,
    rotation: np.ndarray | None,
    starts: np.ndarray,
    preferred: np.ndarray,
    tol_m: float,
    tol_rad: float,
    max_iter: int,
) -> _Descent:
    """Damped least squares from every row of ``starts`` at once, until one converges or all stall.

    Every step is clamped into the joint limits; a joint already at a limit
    whose step points outward is taken out of that step, and the others re-solve
    without it, so the arm slides along the limit instead of sticking to it.
    The redundancy (one spare joint for a 6-D target, four for a 3-D one) pulls
    toward ``preferred``, so the arm neither wanders nor folds up.
    """
    q = starts.copy()
    best_cost = np.full(len(q), np.inf)
    best_q, best_pos, best_rot = q.copy(), np.full(len(q), np.inf), np.full(len(q), np.inf)
    since_best = np.zeros(len(q), dtype=int)
    for _ in range(max_iter):
        e, pos_err, rot_err, J = _task(model, position, rotation, q)
        converged = (pos_err <= tol_m) & (rot_err <= tol_rad)
        if converged.any():
            return _Descent(q, pos_err, rot_err, converged)
        cost = np.einsum("...i,...i->...", e, e)
        improved = cost < best_cost * (1.0 - 1e-3)
        best_cost[improved], best_q[improved] = cost[improved], q[improved]
        best_pos[improved], best_rot[improved] = pos_err[improved], rot_err[improved]
        since_best = np.where(improved, 0, since_best + 1)
        running = since_best < _STALL_ITERATIONS
        if not running.any():
            break
        free = np.ones(q.shape, dtype=bool)
        pull = _NULL_GAIN * (preferred - q)
        for _ in range(model.dof):
            dq = _step(J, e, free, pull)
            pinned = free & (((q <= model.lower) & (dq < 0)) | ((q >= model.upper) & (dq > 0)))
            if not pinned.any():
                break
            free &= ~pinned
        dq *= np.minimum(1.0, _MAX_STEP / np.maximum(np.abs(dq).max(axis=-1), 1e-12))[..., None]
        q = np.where(running[..., None], np.minimum(np.maximum(q + dq, model.lower), model.upper), q)
    return _Descent(best_q, best_pos, best_rot, np.zeros(len(q), dtype=bool))


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def inverse(
    model: ArmModel,
    position: npt.ArrayLike,
    orientation: npt.ArrayLike | None = None,
    q_seed: npt.ArrayLike | None = None,
    *,
    tol_m: float = 1e-4,
    tol_rad: float = 1e-3,
    max_iter: int = 100,
    restarts: int = 16,
    rng_seed: int = 0,
) -> np.ndarray:
    """Joint positions (rad, within limits) that put the tool frame at ``position`` (m, base frame).

    ``orientation`` is the tool frame's quaternion ``(x, y, z, w)``, or ``None``
    to place only the tool point. The first descent starts at ``q_seed`` (give
    the arm's current joints, and the answer is a nearby one) or else at
    ``model.rest``, and the spare joint pulls toward that same configuration.
    If it fails, ``restarts`` more descents start together, vectorised, from
    random configurations drawn with ``rng_seed`` -- so the same call always
    gives the same answer -- and the converged one nearest the seed wins.

    Raises :class:`IKError` when the target is out of reach or no configuration
    within the joint limits meets ``tol_m`` and ``tol_rad``; ``ValueError`` for
    malformed arguments.
    """
    target = np.asarray(position, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"position must be a finite (x, y, z) in metres, got {position!r}")
    rotation = None if orientation is None else quaternion_to_matrix(orientation)
    if rotation is not None and rotation.shape != (3, 3):
        raise ValueError("orientation must be one quaternion (x, y, z, w)")
    preferred = model.rest if q_seed is None else model.clip(_joints(model, q_seed))
    if preferred.shape != (model.dof,):
        raise ValueError(f"q_seed must be one configuration of {model.dof} joints")
    distance = float(np.linalg.norm(target - model.shoulder))
    if distance > model.reach:
        raise IKError(f"target {_fmt(target)} is out of reach: {distance:.3f} m from the shoulder, the {model.name} reaches at most {model.reach:.3f} m")
    descents = [_descend(model, target, rotation, preferred[None], preferred, tol_m, tol_rad, max_iter)]
    if not descents[0].converged.any() and restarts > 0:
        starts = np.random.default_rng(rng_seed).uniform(model.lower, model.upper, (restarts, model.dof))
        descents.append(_descend(model, target, rotation, starts, preferred, tol_m, tol_rad, max_iter))
    last = descents[-1]
    if last.converged.any():
        distance_to_seed = np.where(last.converged, np.linalg.norm(last.q - preferred, axis=-1), np.inf)
        return last.q[int(np.argmin(distance_to_seed))].copy()
    pos_err = np.concatenate([d.position_error for d in descents])
    rot_err = np.concatenate([d.orientation_error for d in descents])
    best = int(np.lexsort((rot_err, pos_err))[0])
    if rotation is None or pos_err[best] > 10 * tol_m:
        raise IKError(f"target {_fmt(target)} is out of reach within the joint limits: the closest attempt misses it by {pos_err[best] * 1000:.1f} mm")
    raise IKError(
        f"no solution within joint limits for target {_fmt(target)} with orientation "
        f"{_fmt(matrix_to_quaternion(rotation))}: the closest attempt misses it by "
        f"{pos_err[best] * 1000:.1f} mm and {rot_err[best]:.3f} rad"
    )
