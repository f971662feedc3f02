"""Sensor messages: what a robot reports about itself and what its cameras see.

Conventions follow ROS: SI units, the robot base frame with x forward, y left,
z up (REP-103), and camera optical frames with x right, y down, z forward
(REP-104). Every message carries a stamp (the robot's clock, seconds) and the
name of its frame. Missing depth is NaN (REP-118).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.bus.codec import message
from groundling.camera import Intrinsics, back_project


@message("joint_state", schema=1)
@dataclasses.dataclass
class JointState:
    """Positions (rad), velocities (rad/s) and efforts (N·m) of the arm joints, plus the gripper.

    ``gripper_width`` is the opening between the jaws in metres; ``holding`` is
    True when the jaws are closed on something rather than on each other.
    ``mode`` is the driver's control mode: idle, streaming (closed loop),
    trajectory (open loop) or holding (dead-man engaged).
    """

    stamp: float
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    gripper_width: float
    holding: bool
    mode: str = "idle"
    frame_id: str = "base"

    def __post_init__(self) -> None:
        n = len(self.names)
        for field in ("position", "velocity", "effort"):
            value = getattr(self, field)
            if not isinstance(value, np.ndarray) or value.shape != (n,):
                raise ValueError(f"{field} must be an array of {n} values, one per joint")


@message("rgbd_frame", schema=1)
@dataclasses.dataclass
class RGBDFrame:
    """One camera frame: header (stamp, size, intrinsics, pose) plus RGB and metric depth.

    ``pose`` is T_base_camera, the optical frame in the robot base frame, as 16
    row-major floats. ``depth`` is float32 metres along the optical axis, NaN
    where the sensor gave no reading; cameras without depth send ``None``.
    """

    stamp: float
    camera: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    pose: list[float]
    rgb: np.ndarray
    depth: np.ndarray | None = None
    seq: int = 0
    frame_id: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.rgb, np.ndarray) or self.rgb.shape != (self.height, self.width, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be a uint8 array of shape ({self.height}, {self.width}, 3)")
        if self.depth is not None and (not isinstance(self.depth, np.ndarray) or self.depth.shape != (self.height, self.width)):
            raise ValueError(f"depth must be an array of shape ({self.height}, {self.width})")
        if len(self.pose) != 16:
            raise ValueError("pose must be 16 floats (a row-major 4x4 transform)")

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def T_base_camera(self) -> np.ndarray:
        """The camera's pose in the base frame as a 4x4 matrix."""
        return np.asarray(self.pose, dtype=float).reshape(4, 4)

    @property
    def intrinsics(self) -> Intrinsics:
        """The pinhole model of this frame (see :mod:`groundling.camera` for the conventions)."""
        return Intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    def point_cloud(self, stride: int = 1) -> np.ndarray:
        """Back-project valid depth pixels to an (N, 3) cloud in the robot base frame."""
        if self.depth is None:
            raise ValueError(f"camera {self.camera!r} has no depth")
        return back_project(self.depth, self.intrinsics, self.T_base_camera, stride)

    def points_and_pixels(self, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The base-frame cloud and, for each point, its (row, col) pixel, so colours can be looked up."""
        if self.depth is None:
            raise ValueError(f"camera {self.camera!r} has no depth")
        rows, cols = np.mgrid[0:self.height:stride, 0:self.width:stride]
        z = self.depth[::stride, ::stride]
        valid = np.isfinite(z) & (z > 0)
        return back_project(self.depth, self.intrinsics, self.T_base_camera, stride), np.stack([rows[valid], cols[valid]], axis=1)
