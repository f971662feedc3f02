"""Sensor messages: what a robot reports about itself and what its cameras see.

Conventions follow ROS: SI units, the robot base frame with x forward, y left,
z up (REP-103), and camera optical frames with x right, y down, z forward
(REP-104). Every message carries a stamp (the robot's clock, seconds) and the
name of its frame. Missing depth is NaN (REP-118).

Each field declares its type and limits (:mod:`groundling.bus.fields`), which
the codec checks on decode: frames by dtype and shape only (never pixel by
pixel, so a 640x480 frame costs microseconds), small values in full.
Construction checks only what ties fields together (one value per joint, image
sizes that match ``width`` and ``height``), so the driver's hot loop stays cheap.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.bus.codec import message
from groundling.bus.fields import FieldError, limits
from groundling.camera import Intrinsics, back_project

MAX_JOINTS = 32  # joints reported in one state
MAX_IMAGE_WIDTH = 4096  # pixels: any camera we render or read
MAX_IMAGE_HEIGHT = 4096
MAX_NAME = 64  # a joint, camera, mode or frame name

_NAME = limits(max_len=MAX_NAME)
_JOINT_ARRAY = limits(dtypes=("float64", "float32"), shape=((0, MAX_JOINTS),))
_FOCAL = limits(min=0.0, min_open=True)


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
    names: list[str] = dataclasses.field(metadata=limits(max_len=MAX_JOINTS))
    position: np.ndarray = dataclasses.field(metadata=_JOINT_ARRAY)
    velocity: np.ndarray = dataclasses.field(metadata=_JOINT_ARRAY)
    effort: np.ndarray = dataclasses.field(metadata=_JOINT_ARRAY)
    gripper_width: float  # finite; a hair below 0 when the jaws press on each other
    holding: bool
    mode: str = dataclasses.field(default="idle", metadata=_NAME)
    frame_id: str = dataclasses.field(default="base", metadata=_NAME)

    def __post_init__(self) -> None:
        n = len(self.names)
        for field in ("position", "velocity", "effort"):
            value = getattr(self, field)
            if not isinstance(value, np.ndarray) or value.shape != (n,):
                raise FieldError(field, f"must be an array of {n} values, one per joint")


@message("rgbd_frame", schema=1)
@dataclasses.dataclass
class RGBDFrame:
    """One camera frame: header (stamp, size, intrinsics, pose) plus RGB and metric depth.

    ``pose`` is T_base_camera, the optical frame in the robot base frame, as 16
    row-major floats. ``depth`` is float32 metres along the optical axis, NaN
    where the sensor gave no reading; cameras without depth send ``None``.
    """

    stamp: float
    camera: str = dataclasses.field(metadata=_NAME)
    width: int = dataclasses.field(metadata=limits(min=1, max=MAX_IMAGE_WIDTH))
    height: int = dataclasses.field(metadata=limits(min=1, max=MAX_IMAGE_HEIGHT))
    fx: float = dataclasses.field(metadata=_FOCAL)
    fy: float = dataclasses.field(metadata=_FOCAL)
    cx: float
    cy: float
    pose: list[float] = dataclasses.field(metadata=limits(min_len=16, max_len=16))
    rgb: np.ndarray = dataclasses.field(metadata=limits(dtypes=("uint8",), shape=(None, None, 3)))
    depth: np.ndarray | None = dataclasses.field(default=None, metadata=limits(dtypes=("float32",), ndim=2))
    seq: int = dataclasses.field(default=0, metadata=limits(min=0))
    frame_id: str = dataclasses.field(default="", metadata=_NAME)

    def __post_init__(self) -> None:
        if not isinstance(self.rgb, np.ndarray) or self.rgb.shape != (self.height, self.width, 3) or self.rgb.dtype != np.uint8:
            raise FieldError("rgb", f"must be a uint8 array of shape ({self.height}, {self.width}, 3)")
        if self.depth is not None and (not isinstance(self.depth, np.ndarray) or self.depth.shape != (self.height, self.width)):
            raise FieldError("depth", f"must be an array of shape ({self.height}, {self.width})")
        if len(self.pose) != 16:
            raise FieldError("pose", "must be 16 floats (a row-major 4x4 transform)")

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
        rows, cols = np.mgrid[0 : self.height : stride, 0 : self.width : stride]
        z = self.depth[::stride, ::stride]
        valid = np.isfinite(z) & (z > 0)
        return back_project(self.depth, self.intrinsics, self.T_base_camera, stride), np.stack([rows[valid], cols[valid]], axis=1)
