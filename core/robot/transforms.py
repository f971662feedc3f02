"""Rotations and rigid transforms as plain numpy arrays.

A rotation is a 3x3 matrix or a unit quaternion ordered ``(x, y, z, w)`` -- the
order of ROS ``geometry_msgs/Quaternion`` and of pybullet, so a pose read off the
bus needs no reshuffling. A pose is a 4x4 homogeneous transform ``T`` that maps
points of a child frame into its parent: ``p_parent = T @ [p_child, 1]``.

Every function broadcasts over leading axes, so a batch of configurations is
handled by one call instead of a Python loop.

Holds :func:`homogeneous`, :func:`rpy_to_matrix` (the URDF ``<origin rpy>``
convention), :func:`axis_angle_to_matrix`, :func:`quaternion_to_matrix`,
:func:`matrix_to_quaternion`, :func:`rotation_vector` (the inverse of
axis-angle, used as the orientation error in inverse kinematics) and
:func:`rotation_angle`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike


def homogeneous(rotation: ArrayLike, translation: ArrayLike) -> np.ndarray:
    """The 4x4 transform ``[[R, t], [0, 1]]``; broadcasts ``(..., 3, 3)`` with ``(..., 3)``."""
    rotation = np.asarray(rotation, dtype=float)
    translation = np.asarray(translation, dtype=float)
    batch = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = np.zeros((*batch, 4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def rpy_to_matrix(rpy: ArrayLike) -> np.ndarray:
    """The rotation of a URDF ``<origin rpy="r p y">``: fixed-axis roll about x, then pitch about y, then yaw about z.

    That is ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``; ``rpy`` has shape ``(..., 3)`` in radians.
    """
    rpy = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def axis_angle_to_matrix(axis: ArrayLike, angle: ArrayLike) -> np.ndarray:
    """Rodrigues' formula: the rotation by ``angle`` (rad, ``(...)``) about the unit ``axis`` (``(..., 3)``)."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    skew = np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)],
        axis=-2,
    )
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * skew + (1.0 - c) * (skew @ skew)


def quaternion_to_matrix(quaternion: ArrayLike) -> np.ndarray:
    """The rotation matrix of quaternion ``(x, y, z, w)``; the quaternion is normalised first.

    Raises ``ValueError`` for a zero (or non-finite) quaternion, which names no rotation.
    """
    q = np.asarray(quaternion, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"a quaternion is (x, y, z, w), got shape {q.shape}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm < 1e-12):
        raise ValueError("a quaternion must be finite and non-zero")
    x, y, z, w = np.moveaxis(q / norm, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def matrix_to_quaternion(rotation: ArrayLike) -> np.ndarray:
    """The unit quaternion ``(x, y, z, w)`` of a rotation matrix, with ``w >= 0``.

    Shepperd's method: it pivots on the largest of ``|x|, |y|, |z|, |w|``, so it
    stays accurate near 180 degrees, where the trace formula divides by ~0.
    Choosing ``w >= 0`` makes the answer unique, which keeps messages comparable.
    """
    m = np.asarray(rotation, dtype=float)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    four_squared = np.stack(  # 4x², 4y², 4z², 4w²
        [1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + m00 + m11 + m22], axis=-1
    )
    s = 2.0 * np.sqrt(np.maximum(four_squared, 1e-300))  # 4|component| for each choice of pivot
    sx, sy, sz, sw = np.moveaxis(s, -1, 0)
    candidates = np.stack(
        [
            np.stack([sx / 4, (m01 + m10) / sx, (m02 + m20) / sx, (m21 - m12) / sx], -1),
            np.stack([(m01 + m10) / sy, sy / 4, (m12 + m21) / sy, (m02 - m20) / sy], -1),
            np.stack([(m02 + m20) / sz, (m12 + m21) / sz, sz / 4, (m10 - m01) / sz], -1),
            np.stack([(m21 - m12) / sw, (m02 - m20) / sw, (m10 - m01) / sw, sw / 4], -1),
        ],
        axis=-2,
    )
    pivot = np.argmax(four_squared, axis=-1)[..., None, None]
    q = np.take_along_axis(candidates, pivot, axis=-2)[..., 0, :]
    q = np.where(q[..., 3:] < 0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotation_vector(rotation: ArrayLike) -> np.ndarray:
    """The axis times angle (rad, in ``[0, pi]``) of a rotation matrix: the logarithm map.

    Up to 90 degrees it is read off the skew part of the matrix (``sin`` times
    the axis) with ``atan2``, which is exact near zero where ``arccos`` of the
    trace loses half the digits; beyond 90 degrees, where the skew part shrinks
    toward nothing, it goes through the quaternion instead.
    """
    m = np.asarray(rotation, dtype=float)
    v = np.empty(m.shape[:-1])
    v[..., 0] = m[..., 2, 1] - m[..., 1, 2]
    v[..., 1] = m[..., 0, 2] - m[..., 2, 0]
    v[..., 2] = m[..., 1, 0] - m[..., 0, 1]
    v *= 0.5  # sin(angle) * axis
    cos = 0.5 * (m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2] - 1.0)
    sin = np.linalg.norm(v, axis=-1)
    angle = np.arctan2(sin, cos)
    v *= np.where(sin > 1e-12, angle / np.maximum(sin, 1e-300), 1.0)[..., None]  # angle / sin -> 1 at 0
    wide = cos < 0.0
    if np.any(wide):
        v[wide] = _rotation_vector_via_quaternion(m[wide])
    return v


def _rotation_vector_via_quaternion(rotation: np.ndarray) -> np.ndarray:
    """The logarithm map through the quaternion, accurate up to and at 180 degrees."""
    q = matrix_to_quaternion(rotation)
    v, w = q[..., :3], q[..., 3]
    sin_half = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(sin_half, w)
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2.0)  # -> 2 at 0
    return v * scale[..., None]


def rotation_angle(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The angle (rad, in ``[0, pi]``) of the rotation that takes matrix ``a`` to matrix ``b``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.linalg.norm(rotation_vector(np.swapaxes(a, -1, -2) @ b), axis=-1)
