"""Pinhole camera geometry shared by everything that reads camera frames.

Conventions, written down once:

* Camera frames are ROS optical frames (REP-103/104): x right, y down, z forward.
  A pose ``T_base_camera`` is the 4x4 row-major transform taking points in the
  optical frame to the robot base frame.
* Pixels follow OpenCV: ``u`` to the right, ``v`` down, and integer coordinates
  are pixel *centres*, so the image spans ``[-0.5, width - 0.5]``. A centred
  principal point is therefore ``cx = (width - 1) / 2``.
* Depth images hold z-depth along the optical axis in metres, NaN where there is
  no measurement (REP-118).

It lives in the core because the learner's perception and the simulator's
renderer must agree on it to the sub-pixel, and perception may not import the
simulator.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera without distortion: image size in pixels, focal lengths and principal point in pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        """The 3x3 camera matrix, as in sensor_msgs/CameraInfo."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> Intrinsics:
        """Square pixels and a centred principal point, from the horizontal field of view.

        The field of view spans the outer edges of the outer pixels (``width``
        pixels wide), which is how data sheets quote it: a PrimeSense is 58 deg
        horizontal, giving fx = 577.3 px at 640 x 480.
        """
        if width <= 0 or height <= 0 or not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"need a positive image size and 0 < hfov < 180 deg, got {width}x{height}, {hfov_deg} deg")
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera resampled to ``width`` x ``height`` (same field of view, same rays through pixel edges).

        Focal lengths scale with the image; the principal point scales about the
        image's outer corner (-0.5, -0.5) because integer coordinates are pixel centres.
        """
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)


def inverse_rigid(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform, exactly (transpose of the rotation), rather than a general inverse."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"a pose is a 4x4 transform, got shape {T.shape}")
    R, t = T[:3, :3], T[:3, 3]
    inverse = np.eye(4)
    inverse[:3, :3] = R.T
    inverse[:3, 3] = -R.T @ t
    return inverse


def back_project(depth: np.ndarray, intr: Intrinsics, T_base_camera: np.ndarray, stride: int = 1) -> np.ndarray:
    """The (N, 3) base-frame points of every ``stride``-th pixel in both directions that holds a finite depth.

    Rows come out in image order (row-major over the subsampled grid), so a
    caller can recover which pixel each point came from.
    """
    z = np.asarray(depth, dtype=np.float64)
    if z.shape != (intr.height, intr.width):
        raise ValueError(f"depth image is {z.shape}, intrinsics say {(intr.height, intr.width)}")
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    v, u = np.mgrid[0 : intr.height : stride, 0 : intr.width : stride]
    z = z[::stride, ::stride]
    valid = np.isfinite(z) & (z > 0.0)
    u, v, z = u[valid], v[valid], z[valid]
    optical = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    T = np.asarray(T_base_camera, dtype=float)
    return optical @ T[:3, :3].T + T[:3, 3]


def project(points_base: np.ndarray, intr: Intrinsics, T_base_camera: np.ndarray) -> np.ndarray:
    """(N, 2) pixel coordinates (u right, v down) of base-frame points; NaN for points not in front of the camera."""
    points = np.atleast_2d(np.asarray(points_base, dtype=float))
    T_camera_base = inverse_rigid(T_base_camera)
    optical = points @ T_camera_base[:3, :3].T + T_camera_base[:3, 3]
    z = optical[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([intr.fx * optical[:, 0] / z + intr.cx, intr.fy * optical[:, 1] / z + intr.cy], axis=1)
    uv[z <= 0.0] = np.nan
    return uv
